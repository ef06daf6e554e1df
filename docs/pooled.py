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

    python docs/pooled.py METHOD [METHOD2 ..] --search S.csv [S2.csv ..] --runs R.csv [R2.csv ..] [--name NAME]

With several methods (say `r4-bt-l2-pooled r4-bt-softplus-l2-pooled`), the
choice is joint: per task, the best mean validation accuracy over every
(method, λ) pair, on the splits every method scored (the first method listed,
then the first λ, on a tie), and the runs are that method's at that λ, for
those seeds; NAME is then required.

A `-joint` method (one, alone) is pooled the same way over its (output, λ)
candidates (the search CSVs' `output` column), for a joint learner run in parts
(`--first-seed`): its runs are its own at the same pair (`l2` and `output`
columns) or fixed runs of its family (`FAMILY-l2=λ` for linear,
`FAMILY-OUTPUT-l2=λ` otherwise).

Writes the runs, in runs-CSV form under the method NAME (default: METHOD with
the number of seeds pooled, e.g. r4-bt-l2-pooled10), to stdout, ready for
docs/summarize.py and docs/compare.py; prints each task's choice to stderr and
lists every (task, seed) that has no run at the chosen λ, with status 1."""

import argparse
import csv
import sys
from collections import OrderedDict

import search  # docs/search.py, beside this script

FIELDS = ["experiment", "task", "method", "x", "seed", "tac", "eps", "l2", "seconds", "cpu_seconds", "output"]


def choices(method: str, paths: list) -> OrderedDict:
    """(task, x) -> (chosen λ, seeds, margin, means by λ), from the search CSVs."""
    out = OrderedDict()
    for (task, _, x), splits in search.load(paths, method).items():
        grid, means, best, margin, seeds = search.choose(splits)
        if seeds:
            out[(task, x)] = (grid[best], sorted(seeds, key=int), margin, dict(zip(grid, means)))
    return out


def joint(methods: list, paths: list) -> OrderedDict:
    """(task, x) -> (method, λ, seeds, margin): per task, the best mean
    validation accuracy over every (method, λ) candidate, on the seeds whose
    splits scored all of them (the first method listed, then the first λ, on a
    tie). A task some method has no complete split of is left out."""
    loaded = [OrderedDict(((t, x), sp) for (t, _, x), sp in search.load(paths, m).items()) for m in methods]
    out = OrderedDict()
    for key in loaded[0]:
        if not all(key in l for l in loaded):
            continue
        complete = [{s for s, sc in l[key].items() if all(v in sc for v in next(iter(l[key].values())))}
                    for l in loaded]
        seeds = sorted(set.intersection(*complete), key=int)
        if not seeds:
            continue
        cands = []
        for m, l in zip(methods, loaded):
            for lam in next(iter(l[key].values())):
                cands.append((m, lam, sum(l[key][s][lam] for s in seeds) / len(seeds)))
        best = max(range(len(cands)), key=lambda i: (cands[i][2], -i))
        rest = [c[2] for i, c in enumerate(cands) if i != best]
        margin = cands[best][2] - max(rest) if rest else float("nan")
        out[key] = (cands[best][0], cands[best][1], seeds, margin)
    return out


def candidate(method: str, r: dict):
    """The candidate a run of METHOD's family trained with: λ for an
    `-l2-pooled` method, (output, λ) for a `-joint` one; None for a run of
    another method."""
    m = r["method"]
    if method.endswith("-joint"):
        family = method[: -len("-joint")]
        if m == method and r["l2"] and r.get("output"):
            return (r["output"], float(r["l2"]))
        if m.count("=") == 1 and m.startswith(family + "-"):
            named, lam = m.split("=", 1)
            rest = named[len(family) + 1:]
            if rest == "l2":
                return ("linear", float(lam))
            if rest.endswith("-l2") and "-" not in rest[: -len("-l2")]:
                return (rest[: -len("-l2")], float(lam))
        return None
    family = method[: -len("-l2-pooled")]
    if m == method and r["l2"]:
        return float(r["l2"])
    if m.startswith(family + "-l2=") and m.count("=") == 1:
        return float(m.split("=", 1)[1])
    return None


def load_runs(method: str, paths: list) -> dict:
    """(task, x, seed, candidate) -> run of METHOD's family, from the runs
    CSVs: the pooled method's own runs (`l2` and `output` columns) and fixed
    runs (`FAMILY-l2=λ`, and `FAMILY-OUTPUT-l2=λ` for a `-joint` method)."""
    runs = {}
    for path in paths:
        with open(path) as f:
            for r in csv.DictReader(f):
                lam = candidate(method, r)
                if lam is None:
                    continue
                key = (r["task"], r["x"], r["seed"], lam)
                if key in runs and runs[key]["tac"] != r["tac"]:
                    sys.exit(f"{key}: two runs of one training disagree: {runs[key]['tac']} ({runs[key]['_from']}) "
                             f"and {r['tac']} ({path})")
                runs.setdefault(key, dict(r, _from=path))
    return runs


def said(cand) -> str:
    """A candidate in words: `λ = 0.1`, or `softplus output, λ = 0.1`."""
    return f"{cand[0]} output, λ = {cand[1]:g}" if isinstance(cand, tuple) else f"λ = {cand:g}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("method", nargs="+")
    ap.add_argument("--search", nargs="+", required=True)
    ap.add_argument("--runs", nargs="+", required=True)
    ap.add_argument("--name")
    a = ap.parse_args()
    for m in a.method:
        if not m.endswith("-l2-pooled") and not (m.endswith("-joint") and len(a.method) == 1):
            sys.exit(f"{m}: not an -l2-pooled method (or one -joint method alone)")
    if len(a.method) > 1 and not a.name:
        sys.exit("a joint choice over several methods needs --name")
    if len(a.method) == 1:
        chosen = OrderedDict((k, (a.method[0], lam, seeds, margin))
                             for k, (lam, seeds, margin, _) in choices(a.method[0], a.search).items())
    else:
        chosen = joint(a.method, a.search)
    if not chosen:
        sys.exit(f"no search lines of {', '.join(a.method)} in {a.search}")
    runs = {m: load_runs(m, a.runs) for m in a.method}
    name = a.name or f"{a.method[0]}{max(len(c[2]) for c in chosen.values())}"
    w = csv.DictWriter(sys.stdout, FIELDS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    missing = []
    for (task, x), (method, lam, seeds, margin) in chosen.items():
        which = f"{method}, " if len(a.method) > 1 else ""
        print(f"{task} x={x}: {which}{said(lam)} over {len(seeds)} seeds' splits (margin {margin:.4f})",
              file=sys.stderr)
        for s in seeds:
            r = runs[method].get((task, x, s, lam))
            if r is None:
                missing.append((task, s, method, lam))
                continue
            if isinstance(lam, tuple):
                w.writerow(dict(r, method=name, l2=f"{lam[1]:g}", output=lam[0]))
            else:
                w.writerow(dict(r, method=name, l2=f"{lam:g}"))
    for task, s, method, lam in missing:
        which = f"{method} " if len(a.method) > 1 else ""
        print(f"missing: {task} seed {s} {which}at {said(lam)}", file=sys.stderr)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
