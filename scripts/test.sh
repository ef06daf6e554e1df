#!/usr/bin/env bash
# The whole r4 test suite: unit, integration and doc tests of every crate (debug),
# then the long statistical checks (release, marked #[ignore] in debug runs).
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --workspace
cargo test --workspace --release -- --ignored
