#!/usr/bin/env bash
# The whole r4 test suite:
#  1. unit, integration and doc tests of every crate (debug), including the C
#     and C++ programs of tests/c against the static and shared libraries;
#  2. the long statistical checks (release; marked #[ignore] in debug runs);
#  3. the C and C++ programs under valgrind, and the packaging (install.sh,
#     pkg-config shared and static, CMake, a moved prefix, the tarball);
#  4. the Python package (python/): wheel, pytest, doctests, in a fresh venv;
#  5. the rating studio in headless Chromium over WebDriver.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --workspace
cargo test --workspace --release --tests -- --ignored
bash scripts/c-tests.sh
bash scripts/package-tests.sh
bash scripts/python-tests.sh
bash scripts/browser-tests.sh
