#!/usr/bin/env bash
# The Python package's tests: builds the r4 command and C library (release),
# creates a fresh virtual environment, installs python/requirements-test-lock.txt
# there from the package registry (every package pinned and installed with
# --no-deps and no pip cache, to keep disk use down), builds the wheel with
# maturin, installs it and runs pytest on python/tests plus the package's
# doctests; then the live loop (tests/browser/live_loop.py: SAC asking a live
# studio, headless Chromium rating), with Chromium and selenium installed
# for it.
#
#   R4_PY_VENV=dir  use (and keep) this virtual environment instead of a
#                   fresh temporary one
set -euo pipefail
cd "$(dirname "$0")/.."

python=${PYTHON:-python3}
target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac

cargo build -q --release -p r4-train -p r4-ffi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
venv="${R4_PY_VENV:-$tmp/venv}"
if [ ! -x "$venv/bin/python" ]; then
  "$python" -m venv "$venv"
fi
echo "python-tests: installing test requirements into $venv"
"$venv/bin/pip" install -q --disable-pip-version-check --no-cache-dir --no-deps \
  -r python/requirements-test-lock.txt

echo "python-tests: building the wheel"
"$venv/bin/maturin" build -q --release -m python/Cargo.toml -i "$venv/bin/python" -o "$tmp/wheels"
"$venv/bin/pip" install -q --disable-pip-version-check --force-reinstall --no-deps "$tmp"/wheels/r4-*.whl

export R4_BIN="$target_dir/release/r4" R4_LIB="$target_dir/release/libr4.so"
"$venv/bin/python" -m pytest -q python/tests
# The examples in the installed package's docstrings (run outside the source
# tree, so that `import r4` is the installed wheel).
(cd "$tmp" && "$venv/bin/python" -m pytest -q -p no:cacheprovider --doctest-modules --pyargs r4)

echo "python-tests: the live loop in headless Chromium"
bash scripts/need-chromium.sh
"$venv/bin/pip" install -q --disable-pip-version-check --no-cache-dir -r tests/browser/requirements.txt
R4_STUDIO_SCREENSHOTS="${R4_STUDIO_SCREENSHOTS:-$tmp/screenshots}" "$venv/bin/python" tests/browser/live_loop.py
