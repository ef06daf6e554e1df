#!/usr/bin/env bash
# The Python environment the policy grid of docs/policy-protocol.md runs in,
# rebuilt from this repository alone: a virtual environment with
# requirements.txt and the r4 wheel built from the commit in
# results/grid/BUILD, plus this checkout's pure-Python teachers
# (python/r4/{online,rollouts,studio}.py; the protocol's Deviations,
# 2026-12-24), which cell D needs.
#
#   bash examples/policy/grid_env.sh VENV
#   PYTHON=VENV/bin/python JOBS=2 bash examples/policy/run_grid.sh
#
# A VENV that exists is reused (packages already there are kept). Prints the
# wheel's native module's SHA-256, so two machines can compare their builds.
set -euo pipefail
[ $# -eq 1 ] || { echo "usage: bash examples/policy/grid_env.sh VENV" >&2; exit 2; }
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="$1"
build="$(cat "$here/results/grid/BUILD")"
commit="$(git -C "$repo" rev-parse --verify "$build^{commit}")" \
  || { echo "grid_env: the grid's commit $build is not in this repository's history" >&2; exit 1; }
echo "grid_env: wheel from $commit"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q -r "$here/requirements.txt" maturin
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
git -C "$repo" archive "$commit" | tar -x -C "$work"
"$venv/bin/maturin" build -q --release -m "$work/python/Cargo.toml" -i "$venv/bin/python" -o "$work/wheels"
"$venv/bin/pip" install -q --no-deps --force-reinstall "$work"/wheels/r4-*.whl
pkg="$("$venv/bin/python" -c 'import os, r4; print(os.path.dirname(r4.__file__))')"
cp "$repo/python/r4/online.py" "$repo/python/r4/rollouts.py" "$repo/python/r4/studio.py" "$pkg/"
"$venv/bin/python" -c "import r4.online, r4.rollouts, r4.studio"
echo "grid_env: $venv ready; $(cd "$pkg" && sha256sum _r4*.so)"
