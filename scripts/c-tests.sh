#!/usr/bin/env bash
# Builds the C and C++ tests (tests/c) against the release static and shared
# libraries and runs them under valgrind:
#   valgrind --error-exitcode=1 --leak-check=full
# The same programs also run, without valgrind, in `cargo test` (tests/end_to_end.rs).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v valgrind >/dev/null; then
  echo "installing valgrind"
  (apt-get update -qq && apt-get install -y -qq valgrind) >/dev/null
fi

cargo build -q --release -p r4-ffi
# Honour CARGO_TARGET_DIR (relative paths are relative to the workspace).
target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac
lib="$target_dir/release"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
model=r4-infer/tests/data/golden.r4   # 2 obs + 1 act, 2 members
printf '0 0 0\n0.5 -1 2\n-3 1.5 0.25\n1e-3 7 -2\n' > "$tmp/inputs.txt"
libs="-lgcc_s -lutil -lrt -lpthread -lm -ldl"
flags="-Wall -Wextra -Werror -pedantic -O1 -g -Iinclude"

cc -std=c99 $flags tests/c/r4_test.c "$lib/libr4.a" $libs -o "$tmp/c_static"
cc -std=c99 $flags tests/c/r4_test.c -L"$lib" -lr4 -Wl,-rpath,"$lib" $libs -o "$tmp/c_shared"
c++ -std=c++17 $flags tests/c/r4_test.cpp "$lib/libr4.a" $libs -o "$tmp/cpp_static"
c++ -std=c++17 $flags tests/c/r4_test.cpp -L"$lib" -lr4 -Wl,-rpath,"$lib" $libs -o "$tmp/cpp_shared"

for exe in c_static c_shared cpp_static cpp_shared; do
  echo "valgrind $exe"
  # Every reward call also runs on a 16 KiB thread stack (the release build's
  # entry points take at most 10 KiB: ffi/tests/stack.rs).
  R4_SMALL_STACK=16384 valgrind -q --error-exitcode=1 --leak-check=full "$tmp/$exe" "$model" "$tmp/inputs.txt" > "$tmp/$exe.out"
  # every variant prints the same rewards
  cmp "$tmp/c_static.out" "$tmp/$exe.out"
done
# ... and they are the golden file's recorded rewards (r4-infer/tests/golden.rs,
# which also checks them against an f64 evaluation of the definition) at its
# three inputs, the first lines of inputs.txt.
want=$(sed -n 's/^const EXPECTED: \[u32; 3\] = \[\(.*\)\];$/\1/p' r4-infer/tests/golden.rs | tr -d ' ' | sed 's/0x//g' | tr ',' '\n')
got=$(head -n 3 "$tmp/c_static.out" | cut -d' ' -f1)
if [ "$(printf '%s\n' "$want" | wc -l)" -ne 3 ] || [ "$want" != "$got" ]; then
  echo "c-tests: rewards differ from the golden bits:" >&2
  paste <(printf '%s\n' "$want") <(printf '%s\n' "$got") >&2
  exit 1
fi
echo "golden rewards: ok ($(printf '%s\n' "$got" | tr '\n' ' '))"
passed=4
echo "C/C++ tests under valgrind: ok"

echo "c-tests: $passed passed, 0 failed"
