#!/usr/bin/env bash
# Installs the r4 C/C++ library: scripts/install.sh [PREFIX]   (default /usr/local)
#   PREFIX/include/r4.h, r4.hpp
#   PREFIX/lib/libr4.a, libr4.so
#   PREFIX/lib/pkgconfig/r4.pc           (pkg-config --cflags --libs r4)
#   PREFIX/lib/cmake/r4/r4Config.cmake   (find_package(r4 CONFIG) -> r4::r4)
set -euo pipefail
cd "$(dirname "$0")/.."
prefix="${1:-/usr/local}"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
cargo build --release -p r4-ffi
# Honour CARGO_TARGET_DIR (relative paths are relative to the workspace).
target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
install -d "$prefix/include" "$prefix/lib/pkgconfig" "$prefix/lib/cmake/r4"
install -m 644 include/r4.h include/r4.hpp "$prefix/include/"
install -m 644 "$target_dir/release/libr4.a" "$prefix/lib/"
install -m 755 "$target_dir/release/libr4.so" "$prefix/lib/"
sed -e "s|@PREFIX@|$prefix|" -e "s|@VERSION@|$version|" cmake/r4.pc.in > "$prefix/lib/pkgconfig/r4.pc"
install -m 644 cmake/r4Config.cmake "$prefix/lib/cmake/r4/"
echo "installed r4 $version into $prefix"
