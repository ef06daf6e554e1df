#!/usr/bin/env python3
"""How much evidence was behind each per-task choice: from the search CSVs that
`r4 experiment` writes (`NAME_search.csv`, one line per candidate scored on one
seed's validation split), per task and method, every candidate's mean
validation accuracy, the choice (the best mean, the first candidate of the grid
on a tie, as `r4` chooses), by how much it won, and on how many splits the candidates tied
or every candidate scored a perfect 1.

    python docs/search.py docs/img/NAME_search.csv [more_search.csv ...]

A `-joint` method's candidates are (output, λ) pairs (the `output` column),
written `softplus 0.1`. Prints a Markdown table. A margin of a few misordered pairs on one split, with
most splits tied, means the validation data could not tell the candidates
apart."""

import csv
import sys
from collections import OrderedDict


def load(paths: list, method: str = None) -> OrderedDict:
    """(task, method, x) -> seed -> {candidate: accuracy}, in order of
    appearance; a later file's score of the same candidate replaces an earlier
    one's. A candidate is the value, or (output, value) where the line names
    an output (a `-joint` method's search)."""
    searches = OrderedDict()
    for path in paths:
        with open(path) as f:
            for r in csv.DictReader(f):
                if method is not None and r["method"] != method:
                    continue
                key = (r["task"], r["method"], r["x"])
                split = searches.setdefault(key, OrderedDict()).setdefault(r["seed"], OrderedDict())
                value = float(r["value"])
                cand = (r["output"], value) if r.get("output") else value
                split[cand] = float(r["accuracy"])
    return searches


def label(cand) -> str:
    """A candidate as the table writes it: `0.1`, or `softplus 0.1`."""
    return f"{cand[0]} {cand[1]:g}" if isinstance(cand, tuple) else f"{cand:g}"


def choose(splits: OrderedDict):
    """The choice over the seeds whose splits scored every candidate, as `r4`
    makes it: the best mean, the first of the grid (in the order scored) on a
    tie. Returns (grid, means, chosen index, margin, seeds)."""
    grid = list(next(iter(splits.values())))
    seeds = [s for s, sc in splits.items() if all(v in sc for v in grid)]
    means = [sum(splits[s][v] for s in seeds) / len(seeds) for v in grid] if seeds else []
    best = max(range(len(grid)), key=lambda i: (means[i], -i)) if seeds else None
    rest = [m for i, m in enumerate(means) if i != best]
    margin = means[best] - max(rest) if rest else float("nan")
    return grid, means, best, margin, seeds


def main(paths: list) -> None:
    print("| task | method | candidates: mean validation accuracy | chosen | margin | splits | tied | all 1 |")
    print("|---|---|---|---|---|---|---|---|")
    for (task, method, x), splits in load(paths).items():
        grid, means, best, margin, seeds = choose(splits)
        if not seeds:
            continue
        complete = [splits[s] for s in seeds]
        tied = sum(len({s[v] for v in grid}) == 1 for s in complete)
        perfect = sum(all(s[v] == 1.0 for v in grid) for s in complete)
        cands = ", ".join(f"{label(v)}: {m:.4f}" for v, m in zip(grid, means))
        name = method if x in ("0", "0.0") else f"{method} x={x}"
        print(f"| {task} | {name} | {cands} | {label(grid[best])} | {margin:.4f} "
              f"| {len(complete)} | {tied} | {perfect} |")

if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
