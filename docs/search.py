#!/usr/bin/env python3
"""How much evidence was behind each per-task choice: from the search CSVs that
`r4 experiment` writes (`NAME_search.csv`, one line per candidate scored on one
seed's validation split), per task and method, every candidate's mean
validation accuracy, the choice (the best mean, the first candidate on a tie, as
`r4` chooses), by how much it won, and on how many splits the candidates tied
or every candidate scored a perfect 1.

    python docs/search.py docs/img/NAME_search.csv [more_search.csv ...]

Prints a Markdown table. A margin of a few misordered pairs on one split, with
most splits tied, means the validation data could not tell the candidates
apart."""

import csv
import sys
from collections import OrderedDict


def main(paths: list) -> None:
    # (task, method, x) -> seed -> {value: accuracy}, in order of appearance.
    searches = OrderedDict()
    for path in paths:
        with open(path) as f:
            for r in csv.DictReader(f):
                key = (r["task"], r["method"], r["x"])
                split = searches.setdefault(key, OrderedDict()).setdefault(r["seed"], {})
                split[float(r["value"])] = float(r["accuracy"])
    print("| task | method | candidates: mean validation accuracy | chosen | margin | splits | tied | all 1 |")
    print("|---|---|---|---|---|---|---|---|")
    for (task, method, x), splits in searches.items():
        values = sorted({v for s in splits.values() for v in s})
        complete = [s for s in splits.values() if all(v in s for v in values)]
        if not complete:
            continue
        means = [sum(s[v] for s in complete) / len(complete) for v in values]
        best = max(range(len(values)), key=lambda i: (means[i], -i))
        rest = [m for i, m in enumerate(means) if i != best]
        margin = means[best] - max(rest) if rest else float("nan")
        tied = sum(len({s[v] for v in values}) == 1 for s in complete)
        perfect = sum(all(s[v] == 1.0 for v in values) for s in complete)
        cands = ", ".join(f"{v:g}: {m:.4f}" for v, m in zip(values, means))
        name = method if x in ("0", "0.0") else f"{method} x={x}"
        print(f"| {task} | {name} | {cands} | {values[best]:g} | {margin:.4f} "
              f"| {len(complete)} | {tied} | {perfect} |")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
