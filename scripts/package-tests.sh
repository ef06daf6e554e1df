#!/usr/bin/env bash
# The packaging, as a user consumes it:
#  1. scripts/install.sh --prebuilt into a temporary prefix (no cargo): SONAME,
#     versioned symlinks, relocatable pkg-config and CMake files;
#  2. examples/cpp_controller built against it by pkg-config (shared, and
#     --static into a fully static binary) and by CMake with a version
#     requirement (and a requirement it does not meet, which must fail);
#  3. the prefix moved elsewhere: the installed binary still runs, and
#     pkg-config and CMake still build against the moved tree;
#  4. the root CMakeLists.txt (the ROS 2 package's build, here with plain
#     CMake) builds and installs the same tree;
#  5. scripts/package.sh's tarball holds the libraries, headers, CMake and
#     pkg-config files and a working r4 binary.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cmake >/dev/null; then
  echo "installing cmake"
  (apt-get update -qq && apt-get install -y -qq cmake) >/dev/null
fi

cargo build -q --release -p r4-ffi
target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
model="$PWD/r4-infer/tests/data/golden.r4"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)
passed=0
ok() { echo "package-tests: $1: ok"; passed=$((passed + 1)); }
fail() { echo "package-tests: $1" >&2; exit 1; }

# The manifests agree with Cargo.toml.
grep -q "<version>$version</version>" package.xml || fail "package.xml's version is not $version"
grep -q "set(PACKAGE_VERSION \"$version\")" cmake/r4ConfigVersion.cmake || fail "cmake/r4ConfigVersion.cmake's version is not $version"
ok "package.xml and r4ConfigVersion.cmake say version $version"

# --help prints the usage and builds nothing; an unknown option is refused at once.
bash scripts/install.sh --help | grep -q "scripts/install.sh --prebuilt DIR" || fail "install.sh --help prints no usage"
for bad in --prefix -x; do
  if bash scripts/install.sh "$bad" >/dev/null 2>&1; then fail "install.sh $bad was accepted"; fi
done
[ ! -e "$PWD/--help" ] && [ ! -e "$PWD/--prefix" ] || fail "install.sh took an option for the prefix"
ok "install.sh --help and unknown options"

# 1. Install without cargo.
p="$tmp/a/prefix"
PATH_NO_CARGO=$(echo "$PATH" | tr ':' '\n' | grep -v cargo | paste -sd:)
env PATH="$PATH_NO_CARGO" bash scripts/install.sh --prebuilt "$target_dir/release" "$p" >/dev/null
[ -L "$p/lib/libr4.so" ] && [ "$(readlink "$p/lib/libr4.so")" = libr4.so.0 ] || fail "libr4.so -> libr4.so.0 missing"
[ -L "$p/lib/libr4.so.0" ] && [ "$(readlink "$p/lib/libr4.so.0")" = "libr4.so.$version" ] || fail "libr4.so.0 -> libr4.so.$version missing"
readelf -d "$p/lib/libr4.so.$version" | grep -q 'SONAME.*\[libr4.so.0\]' || fail "SONAME is not libr4.so.0"
if grep -rq "$p" "$p/lib/pkgconfig" "$p/lib/cmake"; then fail "the installed files record the prefix"; fi
ok "install.sh --prebuilt (SONAME, symlinks, nothing records the prefix)"

# 2. pkg-config, shared, with a relocatable run path; then static.
pc() { PKG_CONFIG_PATH="$1/lib/pkgconfig" pkg-config "${@:2}"; }
[ "$(pc "$p" --modversion r4)" = "$version" ] || fail "pkg-config --modversion"
install -d "$p/bin"
c++ -std=c++17 -Wall -Wextra -Werror examples/cpp_controller/main.cpp $(pc "$p" --cflags --libs r4) \
  -Wl,-rpath,'$ORIGIN/../lib' -o "$p/bin/controller_shared"
readelf -d "$p/bin/controller_shared" | grep -q 'NEEDED.*\[libr4.so.0\]' || fail "the program does not record libr4.so.0"
"$p/bin/controller_shared" "$model" 20 >/dev/null
ok "pkg-config shared build (NEEDED libr4.so.0, RUNPATH \$ORIGIN/../lib)"
c++ -std=c++17 -Wall -Wextra -Werror examples/cpp_controller/main.cpp $(pc "$p" --static --cflags --libs r4) \
  -static -o "$tmp/controller_static" 2>"$tmp/static.log" || { cat "$tmp/static.log" >&2; fail "static link"; }
file "$tmp/controller_static" | grep -q "statically linked" || fail "not statically linked"
"$tmp/controller_static" "$model" 20 >/dev/null
ok "pkg-config --static build (fully static binary)"

# CMake with a version requirement, met and not met.
cmake_build() {  # prefix build-dir [extra args]
  cmake -S examples/cpp_controller -B "$2" -DCMAKE_PREFIX_PATH="$1" "${@:3}" >"$2.log" 2>&1 &&
    cmake --build "$2" >>"$2.log" 2>&1
}
cmake_build "$p" "$tmp/cm1" || { cat "$tmp/cm1.log" >&2; fail "CMake find_package(r4 0.1 CONFIG)"; }
"$tmp/cm1/cpp_controller" "$model" 20 >/dev/null
ok "CMake find_package(r4 0.1 CONFIG REQUIRED)"
sed 's/find_package(r4 0.1 CONFIG REQUIRED)/find_package(r4 9.0 CONFIG REQUIRED)/' examples/cpp_controller/CMakeLists.txt \
  > "$tmp/CMakeLists.txt"
mkdir -p "$tmp/v9" && cp "$tmp/CMakeLists.txt" examples/cpp_controller/main.cpp "$tmp/v9/"
if cmake -S "$tmp/v9" -B "$tmp/v9/build" -DCMAKE_PREFIX_PATH="$p" >"$tmp/v9.log" 2>&1; then
  fail "find_package(r4 9.0) accepted version $version"
fi
grep -q "$version" "$tmp/v9.log" || fail "the refusal does not name the version found"
ok "CMake refuses find_package(r4 9.0)"

# 3. Move the prefix: everything still works.
mv "$tmp/a" "$tmp/moved"
q="$tmp/moved/prefix"
"$q/bin/controller_shared" "$model" 20 >/dev/null || fail "the installed program does not run after the move"
c++ -std=c++17 examples/cpp_controller/main.cpp $(pc "$q" --cflags --libs r4) -Wl,-rpath,"$q/lib" -o "$tmp/c2"
"$tmp/c2" "$model" 5 >/dev/null
cmake_build "$q" "$tmp/cm2" || { cat "$tmp/cm2.log" >&2; fail "CMake after the move"; }
"$tmp/cm2/cpp_controller" "$model" 5 >/dev/null
ok "moved prefix: installed program, pkg-config and CMake"

# 4. The root CMakeLists.txt (ROS 2's ament_cmake build type, plain CMake here).
cmake -S . -B "$tmp/root" -DR4_CARGO_TARGET_DIR="$target_dir" >"$tmp/root.log" 2>&1 &&
  cmake --build "$tmp/root" >>"$tmp/root.log" 2>&1 &&
  cmake --install "$tmp/root" --prefix "$tmp/root-prefix" >>"$tmp/root.log" 2>&1 ||
  { cat "$tmp/root.log" >&2; fail "cmake build and install of the root CMakeLists.txt"; }
[ -f "$tmp/root-prefix/lib/cmake/r4/r4ConfigVersion.cmake" ] && [ -f "$tmp/root-prefix/share/r4/package.xml" ] ||
  fail "the CMake install is incomplete"
cmake_build "$tmp/root-prefix" "$tmp/cm3" || { cat "$tmp/cm3.log" >&2; fail "CMake against the CMake install"; }
"$tmp/cm3/cpp_controller" "$model" 5 >/dev/null
ok "root CMakeLists.txt: build, install, consume"

# The source checkout works as a CMake package too (r4_DIR=<checkout>/cmake).
cmake -S examples/cpp_controller -B "$tmp/cm4" -Dr4_DIR="$PWD/cmake" >"$tmp/cm4.log" 2>&1 &&
  cmake --build "$tmp/cm4" >>"$tmp/cm4.log" 2>&1 || { cat "$tmp/cm4.log" >&2; fail "CMake from the checkout"; }
"$tmp/cm4/cpp_controller" "$model" 5 >/dev/null
ok "CMake from the source checkout"

# 5. The release tarball.
bash scripts/package.sh "$tmp/dist" >/dev/null 2>"$tmp/package.log" || { cat "$tmp/package.log" >&2; fail "package.sh"; }
tarball=$(ls "$tmp"/dist/r4-"$version"-*.tar.gz)
mkdir "$tmp/unpacked" && tar -C "$tmp/unpacked" -xzf "$tarball"
u=$(ls -d "$tmp"/unpacked/r4-"$version"-*)
for f in bin/r4 include/r4.h include/r4.hpp lib/libr4.a lib/libr4.so lib/libr4.so.0 lib/pkgconfig/r4.pc \
         lib/cmake/r4/r4Config.cmake lib/cmake/r4/r4ConfigVersion.cmake share/r4/package.xml; do
  [ -e "$u/$f" ] || fail "the tarball lacks $f"
done
"$u/bin/r4" inspect "$model" >/dev/null || fail "the packaged r4 does not run"
c++ -std=c++17 examples/cpp_controller/main.cpp $(pc "$u" --cflags --libs r4) -Wl,-rpath,"$u/lib" -o "$tmp/c3"
"$tmp/c3" "$model" 5 >/dev/null
ok "package.sh tarball ($(basename "$tarball"))"

echo "package-tests: $passed passed, 0 failed"
