#!/usr/bin/env bash
# The rating studio in a real browser: headless Chromium (Debian's
# `chromium` and `chromium-driver`, installed when missing) driven over
# WebDriver by Python selenium (tests/browser/studio_browser.py). Rates 20
# trajectories with the keyboard, kills the server with SIGKILL, restarts it
# and finds every rating, trains from the page, rates as a second rater,
# exports, and saves a screenshot of each view.
#
#   R4_STUDIO_SCREENSHOTS=dir  keep the screenshots there (docs/img/studio
#                              holds the committed ones)
set -euo pipefail
cd "$(dirname "$0")/.."

target_dir="${CARGO_TARGET_DIR:-target}"
case "$target_dir" in /*) ;; *) target_dir="$PWD/$target_dir" ;; esac

bash scripts/need-chromium.sh

cargo build -q --release -p r4-train

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
venv="${R4_BROWSER_VENV:-$tmp/venv}"
if [ ! -x "$venv/bin/python" ]; then
  "${PYTHON:-python3}" -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check --no-cache-dir -r tests/browser/requirements.txt

R4_BIN="$target_dir/release/r4" \
  R4_STUDIO_SCREENSHOTS="${R4_STUDIO_SCREENSHOTS:-$tmp/screenshots}" \
  "$venv/bin/python" tests/browser/studio_browser.py
