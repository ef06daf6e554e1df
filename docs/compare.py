#!/usr/bin/env python3
"""How much of a gap between two methods is noise: for every task that both
methods ran on, their mean test TAC, the difference, and the two-sided p-value
of an exact permutation test of the difference in means (every way of dealing
the pooled runs into two groups of the original sizes; with 5 runs a side the
smallest possible p is 2/252 = 0.008). Where there are more than 2,000,000
ways (more than 12 runs a side), it deals 200,000 of them at random, seeded,
and reports (hits + 1) / (draws + 1), so the same runs give the same p.

    python docs/compare.py A B docs/img/NAME_runs.csv [more_runs.csv ...]

A and B are method names as in the `method` column, or shell patterns
(`'r4-bt-l2=*'` matches the fixed-λ runs of every task). Prints a Markdown
table, tasks in the order they first appear."""

import csv
import fnmatch
import itertools
import math
import random
import sys
from collections import OrderedDict


EXACT_MAX = 2_000_000
DRAWS = 200_000


def permutation_p(a: list, b: list, draws: int = DRAWS, seed: int = 0) -> float:
    """Two-sided permutation p-value of mean(a) - mean(b): exact over every
    dealing up to EXACT_MAX of them, else from `draws` random dealings."""
    pooled = a + b
    n, total = len(a), sum(a) + sum(b)
    observed = abs(sum(a) / n - sum(b) / len(b))

    def hit(sa: float) -> bool:
        return abs(sa / n - (total - sa) / len(b)) >= observed - 1e-12

    ways = math.comb(len(pooled), n)
    if ways <= EXACT_MAX:
        hits = sum(hit(sum(pooled[i] for i in idx))
                   for idx in itertools.combinations(range(len(pooled)), n))
        return hits / ways
    rng = random.Random(seed)
    hits = sum(hit(sum(rng.sample(pooled, n))) for _ in range(draws))
    return (hits + 1) / (draws + 1)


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
