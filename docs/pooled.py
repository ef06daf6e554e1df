#!/usr/bin/env python3
"""One pooled choice over the validation splits of several runs of a search,
and the runs it gives: for a `-l2-pooled` method, per task, the λ with the best
mean validation accuracy over every seed in the search CSVs (the first
candidate on a tie, as `r4` chooses), then, for each of those seeds, the run of
the same family at that λ taken from the runs CSVs, whichever command made it:
the pooled method itself when it chose the same λ (`l2` column), or a fixed-λ
run (`FAMILY-l2=λ`). Such runs are the same training (a fixed λ, the seed's own
initialisation and batches), so where one seed has several they must agree to
the last digit; a disagreement is an error.

    python docs/pooled.py METHOD --search S.csv [S2.csv ..] --runs R.csv [R2.csv ..] [--name NAME]

Writes the runs, in runs-CSV form under the method NAME (default: METHOD with
the number of seeds pooled, e.g. r4-bt-l2-pooled10), to stdout, ready for
docs/summarize.py and docs/compare.py; prints each task's choice to stderr and
lists every (task, seed) that has no run at the chosen λ, with status 1."""

import argparse
import csv
import sys
from collections import OrderedDict

import search  # docs/search.py, beside this script

FIELDS = ["experiment", "task", "method", "x", "seed", "tac", "eps", "l2", "seconds", "cpu_seconds"]


def choices(method: str, paths: list) -> OrderedDict:
    """(task, x) -> (chosen λ, seeds, margin), from the search CSVs."""
    out = OrderedDict()
    for (task, _, x), splits in search.load(paths, method).items():
        grid, _, best, margin, seeds = search.choose(splits)
        if seeds:
            out[(task, x)] = (grid[best], seeds, margin)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("method")
    ap.add_argument("--search", nargs="+", required=True)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--name")
    a = ap.parse_args()
    if not a.method.endswith("-l2-pooled"):
        sys.exit(f"{a.method}: not an -l2-pooled method")
    family = a.method[: -len("-l2-pooled")]
    chosen = choices(a.method, a.search)
    if not chosen:
        sys.exit(f"no search lines of {a.method} in {a.search}")
    runs = {}
    for path in a.runs:
        with open(path) as f:
            for r in csv.DictReader(f):
                m = r["method"]
                if m == a.method and r["l2"]:
                    lam = float(r["l2"])
                elif m.startswith(family + "-l2=") and m.count("=") == 1:
                    lam = float(m.split("=", 1)[1])
                else:
                    continue
                key = (r["task"], r["x"], r["seed"], lam)
                if key in runs and runs[key]["tac"] != r["tac"]:
                    sys.exit(f"{key}: two runs of one training disagree: {runs[key]['tac']} ({runs[key]['_from']}) "
                             f"and {r['tac']} ({path})")
                runs.setdefault(key, dict(r, _from=path))
    name = a.name or f"{a.method}{max(len(s) for _, s, _ in chosen.values())}"
    w = csv.DictWriter(sys.stdout, FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    missing = []
    for (task, x), (lam, seeds, margin) in chosen.items():
        print(f"{task} x={x}: λ = {lam:g} over {len(seeds)} seeds' splits (margin {margin:.4f})",
              file=sys.stderr)
        for s in seeds:
            r = runs.get((task, x, s, lam))
            if r is None:
                missing.append((task, s, lam))
                continue
            w.writerow(dict(r, method=name, l2=f"{lam:g}"))
    for task, s, lam in missing:
        print(f"missing: {task} seed {s} at λ = {lam:g}", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
