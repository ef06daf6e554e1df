#!/usr/bin/env bash
# Installs the r4 C/C++ library (and, when built, the r4 command):
#
#   scripts/install.sh [PREFIX]                  build with cargo, then install (default /usr/local)
#   scripts/install.sh --prebuilt DIR [PREFIX]   install what DIR already holds (libr4.a, libr4.so,
#                                                optionally r4); no cargo needed
#
#   PREFIX/include/r4.h, r4.hpp
#   PREFIX/lib/libr4.a
#   PREFIX/lib/libr4.so.X.Y.Z, libr4.so.0 -> it, libr4.so -> libr4.so.0   (SONAME libr4.so.0)
#   PREFIX/lib/pkgconfig/r4.pc                   (pkg-config [--static] --cflags --libs r4; relocatable)
#   PREFIX/lib/cmake/r4/r4Config.cmake, r4ConfigVersion.cmake
#                                                (find_package(r4 0.1 CONFIG) -> r4::r4, r4::r4_shared)
#   PREFIX/bin/r4                                (when DIR holds it)
#   PREFIX/share/r4/package.xml                  (the ROS 2 manifest)
#
# Nothing in the tree records PREFIX: it can be moved or unpacked anywhere.
set -euo pipefail
cd "$(dirname "$0")/.."
usage() { echo "usage: scripts/install.sh [--prebuilt DIR] [PREFIX]" >&2; exit 2; }
case "${1:-}" in
  -h|--help)
    # The header above, without the shell syntax.
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'
    exit 0 ;;
  -*)
    [ "$1" = "--prebuilt" ] || { echo "install.sh: unknown option $1" >&2; usage; } ;;
esac
prebuilt=""
if [ "${1:-}" = "--prebuilt" ]; then
  [ $# -ge 2 ] || usage
  prebuilt="$2"
  shift 2
fi
[ $# -le 1 ] || usage
case "${1:-}" in -*) echo "install.sh: unknown option $1" >&2; usage ;; esac
prefix="${1:-/usr/local}"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
major="${version%%.*}"
if [ -z "$prebuilt" ]; then
  cargo build --release -p r4-ffi
  # Honour CARGO_TARGET_DIR (relative paths are relative to the workspace).
  target_dir="${CARGO_TARGET_DIR:-target}"
  case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
  prebuilt="$target_dir/release"
fi
for f in libr4.a libr4.so; do
  if [ ! -f "$prebuilt/$f" ]; then
    echo "install.sh: $prebuilt/$f not found (build it with: cargo build --release -p r4-ffi)" >&2
    exit 1
  fi
done
install -d "$prefix/include" "$prefix/lib/pkgconfig" "$prefix/lib/cmake/r4" "$prefix/share/r4"
install -m 644 include/r4.h include/r4.hpp "$prefix/include/"
install -m 644 "$prebuilt/libr4.a" "$prefix/lib/"
install -m 755 "$prebuilt/libr4.so" "$prefix/lib/libr4.so.$version"
ln -sfn "libr4.so.$version" "$prefix/lib/libr4.so.$major"
ln -sfn "libr4.so.$major" "$prefix/lib/libr4.so"
sed -e "s|@VERSION@|$version|" cmake/r4.pc.in > "$prefix/lib/pkgconfig/r4.pc"
install -m 644 cmake/r4Config.cmake "$prefix/lib/cmake/r4/"
install -m 644 cmake/r4ConfigVersion.cmake "$prefix/lib/cmake/r4/"
install -m 644 package.xml "$prefix/share/r4/"
if [ -f "$prebuilt/r4" ]; then
  install -d "$prefix/bin"
  install -m 755 "$prebuilt/r4" "$prefix/bin/"
fi
echo "installed r4 $version into $prefix"
