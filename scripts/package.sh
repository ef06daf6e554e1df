#!/usr/bin/env bash
# Builds the release tarball: scripts/package.sh [OUT_DIR]   (default target/package)
#   OUT_DIR/r4-VERSION-ARCH-OS.tar.gz holding r4-VERSION/{bin/r4, include/, lib/ (libr4.a, libr4.so*,
#   pkgconfig/r4.pc, cmake/r4/), share/r4/package.xml}, laid out as scripts/install.sh installs it;
#   unpack it anywhere and point pkg-config (PKG_CONFIG_PATH=.../lib/pkgconfig) or CMake
#   (CMAKE_PREFIX_PATH=...) at it.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-target/package}"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
arch=$(uname -m)
os=$(uname -s | tr '[:upper:]' '[:lower:]')
name="r4-$version-$arch-$os"
cargo build --release -p r4-ffi -p r4-train --bin r4
target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
mkdir -p "$out"
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
bash scripts/install.sh --prebuilt "$target_dir/release" "$stage/$name" >/dev/null
install -m 644 README.md "$stage/$name/share/r4/"
tar -C "$stage" -czf "$out/$name.tar.gz" "$name"
echo "$out/$name.tar.gz"
