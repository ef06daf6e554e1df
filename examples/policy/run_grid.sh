#!/usr/bin/env bash
# The policy grid of docs/policy-protocol.md, cell by cell (A, F, G, B, C, H, D, E),
# seed-major within a cell, JOBS runs at a time. Every finished run is a CSV
# under results/grid/ that a re-run keeps, so this resumes where it stopped.
#
#   PYTHON=venv/bin/python JOBS=2 bash examples/policy/run_grid.sh [CELL...]
#
# PYTHON must have the r4 wheel and examples/policy/requirements.txt
# installed. The commit the wheel was built from is written once to
# results/grid/BUILD (R4_BUILD_COMMIT, default: this checkout's HEAD).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py=${PYTHON:-python3}
jobs=${JOBS:-2}
grid="$here/results/grid"
mkdir -p "$grid"
if [ ! -f "$grid/BUILD" ]; then
  echo "${R4_BUILD_COMMIT:-$(git -C "$here" rev-parse HEAD)}" > "$grid/BUILD"
fi
models="$grid/models"
reacher="$here/results/data/reacher.npz"
reacher_f="$here/results/data/reacher_f.npz"
idp="$here/results/data/idp.npz"
# Cell F's own rating file (and G's), collected once.
reacher_f_data() {
  [ -f "$reacher_f" ] || "$py" "$here/collect.py" --env Reacher-v5 --seed 1 --start-seed 500000 --out "$reacher_f"
}
cells=("$@")
# F and G run after A, H after C (docs/policy-protocol.md, Deviations, 2026-12-25).
[ ${#cells[@]} -gt 0 ] || cells=(A F G B C H D E)
for cell in "${cells[@]}"; do
  echo "== cell $cell ($(date -u +%FT%TZ))"
  case "$cell" in
    A) "$py" "$here/offline.py" --env Reacher-v5 --data "$reacher" --steps 50000 --seeds 0-9 \
         --methods true,r4,default,bt,rbrl --models "$models/reacher" --out "$grid/reacher_offline" --jobs "$jobs" ;;
    B) "$py" "$here/offline.py" --env Reacher-v5 --data "$reacher" --steps 50000 --seeds 0-9 \
         --methods true,r4,default --arm authors --models "$models/reacher" \
         --out "$grid/reacher_offline_authors_loop" --jobs "$jobs" ;;
    C) "$py" "$here/offline.py" --env InvertedDoublePendulum-v5 --data "$idp" --steps 30000 --seeds 0-4 \
         --methods true,r4,default,bt,rbrl --models "$models/idp" --out "$grid/idp_offline" --jobs "$jobs" ;;
    H) # C's reward models, divided by their RMS on the rated steps (Deviations, 2026-12-25).
       "$py" "$here/offline.py" --env InvertedDoublePendulum-v5 --data "$idp" --steps 30000 --seeds 0-4 \
         --methods default --unit-rms --models "$models/idp" --out "$grid/idp_offline_unit_rms" --jobs "$jobs" ;;
    D) # online.py's teachers are pure Python newer than the protocol's wheel; grid_env.sh
       # copies them into the environment (docs/policy-protocol.md, Deviations, 2026-12-24).
       # Refuse before any run without them.
       if ! "$py" -c "import r4.online, r4.rollouts, r4.studio" 2>/dev/null; then
         echo "cell D needs r4.online, r4.rollouts and r4.studio in $py: build its environment with examples/policy/grid_env.sh" >&2
         exit 2
       fi
       "$py" "$here/online.py" --env Reacher-v5 --steps 20000 --seeds 0-9 --methods true,r4,default,rbrl \
         --out "$grid/reacher_online" --jobs "$jobs" ;;
    F) # The revised default's confirmation (docs/policy-protocol.md, Deviations, 2026-12-25):
       # its own rated file, then true and default on every seed before default-linear,
       # whose run is default's where their rewards are the same.
       reacher_f_data
       for methods in true,default default-linear; do
         "$py" "$here/offline.py" --env Reacher-v5 --data "$reacher_f" --steps 50000 --seeds 0-9 \
           --methods "$methods" --models "$models/reacher_f" --out "$grid/reacher_offline_f" --jobs "$jobs"
       done ;;
    G) # rMSE with the confirmation's search, linear output, on F's file (Deviations, 2026-12-25);
       # its true and default-linear runs are F's.
       reacher_f_data
       "$py" "$here/offline.py" --env Reacher-v5 --data "$reacher_f" --steps 50000 --seeds 0-9 \
         --methods rmse-linear --models "$models/reacher_f" --out "$grid/reacher_offline_f" --jobs "$jobs" ;;
    E) "$py" "$here/offline.py" --env Reacher-v5 --data "$reacher" --steps 50000 --seeds 0-4 \
         --methods r4,default --standardize --models "$models/reacher" \
         --out "$grid/reacher_offline_standardized" --jobs "$jobs" ;;
    *) echo "unknown cell $cell (cells: A B C D E F G H)" >&2; exit 2 ;;
  esac
done
