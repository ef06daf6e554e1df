#!/usr/bin/env python3
"""Markdown tables for docs/experiments.md from `r4 experiment`'s summary
CSVs: `python docs/tables.py docs/img/baselines_summary.csv` prints one row
per task and one column per method (mean ± sample std of test TAC, the best
mean of each row in bold); for a sweep (noise, classes) one row per task and
method and one column per swept value."""

import csv
import sys
from collections import OrderedDict


def main(path: str) -> None:
    rows = list(csv.DictReader(open(path)))
    tasks = list(OrderedDict.fromkeys(r["task"] for r in rows))
    methods = list(OrderedDict.fromkeys(r["method"] for r in rows))
    xs = list(OrderedDict.fromkeys(r["x"] for r in rows))
    cell = {(r["task"], r["method"], r["x"]): r for r in rows}
    fmt = lambda r: f"{float(r['mean']):.3f} ± {float(r['std']):.3f}"
    if len(xs) == 1:
        print("| task | " + " | ".join(methods) + " |")
        print("|---" * (len(methods) + 1) + "|")
        for t in tasks:
            got = {m: cell[(t, m, xs[0])] for m in methods if (t, m, xs[0]) in cell}
            best = max(float(r["mean"]) for r in got.values())
            out = []
            for m in methods:
                r = got.get(m)
                if r is None:
                    out.append("")
                elif float(r["mean"]) == best:
                    out.append(f"**{fmt(r)}**")
                else:
                    out.append(fmt(r))
            print(f"| {t} | " + " | ".join(out) + " |")
    else:
        print("| task | method | " + " | ".join(xs) + " |")
        print("|---" * (len(xs) + 2) + "|")
        for t in tasks:
            for m in methods:
                out = [fmt(cell[(t, m, x)]) if (t, m, x) in cell else "" for x in xs]
                print(f"| {t} | {m} | " + " | ".join(out) + " |")
    runs = {r["runs"] for r in rows}
    print(f"\n(runs per cell: {', '.join(sorted(runs))})")


if __name__ == "__main__":
    main(sys.argv[1])
