#!/usr/bin/env python3
"""How much of a gap between two methods is noise: for every task that both
methods ran on, their mean test TAC, the difference, and the two-sided p-value
of an exact permutation test of the difference in means (every way of dealing
the pooled runs into two groups of the original sizes; with 5 runs a side the
smallest possible p is 2/252 = 0.008).

    python docs/compare.py A B docs/img/NAME_runs.csv [more_runs.csv ...]

A and B are method names as in the `method` column, or shell patterns
(`'r4-bt-l2=*'` matches the fixed-λ runs of every task). Prints a Markdown
table, tasks in the order they first appear."""

import csv
import fnmatch
import itertools
import math
import sys
from collections import OrderedDict


def permutation_p(a: list, b: list) -> float:
    """Two-sided exact permutation p-value of mean(a) - mean(b)."""
    pooled = a + b
    n, total = len(a), sum(a) + sum(b)
    observed = abs(sum(a) / n - sum(b) / len(b))
    hits = 0
    for idx in itertools.combinations(range(len(pooled)), n):
        sa = sum(pooled[i] for i in idx)
        hits += abs(sa / n - (total - sa) / len(b)) >= observed - 1e-12
    return hits / math.comb(len(pooled), n)


def main(a_pat: str, b_pat: str, paths: list) -> None:
    runs = OrderedDict()
    for path in paths:
        with open(path) as f:
            for r in csv.DictReader(f):
                for k, pat in (("a", a_pat), ("b", b_pat)):
                    if fnmatch.fnmatchcase(r["method"], pat):
                        runs.setdefault(r["task"], {"a": [], "b": []})[k].append(float(r["tac"]))
    print(f"| task | {a_pat} | {b_pat} | difference | p |")
    print("|---|---|---|---|---|")
    for task, s in runs.items():
        a, b = s["a"], s["b"]
        if len(a) < 2 or len(b) < 2:
            continue
        ma, mb = sum(a) / len(a), sum(b) / len(b)
        print(f"| {task} | {ma:.4f} ({len(a)}) | {mb:.4f} ({len(b)}) | {ma - mb:+.4f} "
              f"| {permutation_p(a, b):.2g} |")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
