#!/usr/bin/env python3
"""The summary CSV of a runs CSV, in the format `r4 experiment` writes
(`task,method,x,runs,mean,std,min,max`; sample std, 4 decimals), for runs
CSVs joined from several processes or kept from an interrupted experiment
(its `NAME.partial.csv`):

    python docs/summarize.py docs/img/NAME_runs.csv [more_runs.csv ...] > docs/img/NAME_summary.csv

Rows keep the order in which each (task, method, x) first appears."""

import csv
import math
import sys
from collections import OrderedDict


def main(paths: list) -> None:
    cells = OrderedDict()
    for path in paths:
        with open(path) as f:
            for r in csv.DictReader(f):
                cells.setdefault((r["task"], r["method"], r["x"]), []).append(float(r["tac"]))
    out = csv.writer(sys.stdout, lineterminator="\n")
    out.writerow(["task", "method", "x", "runs", "mean", "std", "min", "max"])
    for (task, method, x), v in cells.items():
        n = len(v)
        mean = sum(v) / n
        std = math.sqrt(sum((a - mean) ** 2 for a in v) / (n - 1)) if n > 1 else 0.0
        out.writerow([task, method, x, n] + [f"{a:.4f}" for a in (mean, std, min(v), max(v))])


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
