#!/usr/bin/env bash
# What the confirmation of docs/confirmation-protocol.md runs on, rebuilt from
# this repository alone: the frozen commit's `r4` (release) and the fresh
# rated data, checked against docs/img/confirm/DATA.sha256.
#
#   PYTHON=venv/bin/python bash docs/confirm_env.sh DIR [TASKS]
#
# DIR gets `r4` (the frozen binary), `data/` (the tasks' npz files),
# `src-COMMIT/` (the frozen tree) and `target/` (its build). TASKS is domains.py's comma-separated list (default:
# all four); files already under DIR/data are kept, so this resumes. PYTHON
# needs examples/policy/requirements.txt (the data come from SAC runs: about
# 10 minutes a task on one core). It stops, before any run, on a sum that
# differs: data or a binary that are not the frozen ones would not be this
# confirmation. Then, as the protocol's "Running" says:
#
#   python docs/confirm.py run --r4 DIR/r4 --data DIR/data --out docs/img/confirm
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: PYTHON=... bash docs/confirm_env.sh DIR [TASKS]" >&2; exit 2; }
repo="$(cd "$(dirname "$0")/.." && pwd)"
dir="$(mkdir -p "$1" && cd "$1" && pwd)"
tasks="${2:-reacher,idp,halfcheetah,hopper}"
py="${PYTHON:-python3}"
# The frozen commit is the one that added the protocol.
frozen="$(git -C "$repo" log --diff-filter=A --format=%H -- docs/confirmation-protocol.md | tail -n 1)"
[ -n "$frozen" ] || { echo "confirm_env: no commit adds docs/confirmation-protocol.md (a shallow clone?)" >&2; exit 1; }
echo "confirm_env: frozen commit $frozen"

# Its tree, exported (the repository itself is left as it is).
src="$dir/src-${frozen:0:12}"
if [ ! -f "$src/Cargo.toml" ]; then
  mkdir -p "$src"
  git -C "$repo" archive "$frozen" | tar -x -C "$src"
fi
target="${CARGO_TARGET_DIR:-$dir/target}"
CARGO_TARGET_DIR="$target" cargo build -q --release --manifest-path "$src/Cargo.toml" --bin r4
ln -sf "$target/release/r4" "$dir/r4"

OMP_NUM_THREADS=1 "$py" "$repo/examples/policy/domains.py" --out "$dir/data" --seed 7 --own-tests \
  --episodes 120 --tasks "$tasks"
# Every file of the requested tasks must match its recorded sum.
want=()
for t in ${tasks//,/ }; do
  want+=("${t}_train.npz" "${t}_test.npz" "${t}-imbalanced_train.npz" "${t}-imbalanced_test.npz")
done
sums="$repo/docs/img/confirm/DATA.sha256"
(cd "$dir/data" && for f in "${want[@]}"; do
   line="$(awk -v f="$f" '$2 == f' "$sums")"
   [ -n "$line" ] || { echo "confirm_env: no recorded sum for $f" >&2; exit 1; }
   echo "$line"
 done | sha256sum -c --quiet -) || { echo "confirm_env: the data differ from DATA.sha256" >&2; exit 1; }
echo "confirm_env: $dir/r4 ($frozen; $(sha256sum < "$dir/r4" | cut -c1-16)…, $(rustc --version)) and $dir/data (${#want[@]} files, sums match)"
