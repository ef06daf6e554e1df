#!/usr/bin/env python3
"""The Bradley–Terry weight of `rmse-bt` as a knob chosen on validation only.

For every training file NAME_train.npz in --data (test files are never read),
every weight w of WEIGHTS and every seed, `r4 train --loss rmse-bt
--pair-weight w` runs the default's λ search ({0.01, 0.1}, two validation
splits of half-length single-member trainings, linear output), and so does
`--loss bt` (Bradley–Terry given the same search). A configuration's score on
a (task, seed) is the validation accuracy of the λ its search chose (mean over
the splits): what the search itself compares. The question is whether some
weight puts an R4-family learner ahead of Bradley–Terry on validation.

    python docs/pair_weight.py run    --r4 target/release/r4 --data examples/policy/results/domains --out docs/img/pair_weight
    python docs/pair_weight.py report --out docs/img/pair_weight

`run` resumes: a (task, method, seed) whose JSON exists under OUT/runs/ is
kept. `report` writes OUT/summary.csv and OUT/summary.md and prints the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WEIGHTS = [0.0, 0.25, 1.0, 4.0]
SEEDS = [0]
SEARCH = ["--l2-choose", "0.01,0.1", "--output-activation", "linear", "--ensemble", "1", "--threads", "1"]


def methods():
    """(name, r4 train options) of every configuration."""
    out = [(f"rmse-bt-w{w:g}", ["--loss", "rmse-bt", "--pair-weight", str(w)]) for w in WEIGHTS]
    return out + [("bt", ["--loss", "bt"])]


def tasks(data: Path):
    names = sorted(p.name[: -len("_train.npz")] for p in data.glob("*_train.npz"))
    if not names:
        sys.exit(f"no NAME_train.npz in {data}")
    return names


def run(args):
    runs = args.out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    todo = [(t, m, o, s) for t in tasks(args.data) for s in SEEDS for m, o in methods()]
    for i, (task, name, opts, seed) in enumerate(todo, 1):
        path = runs / f"{task}__{name}__seed{seed}.json"
        if path.exists():
            continue
        t0 = time.time()
        with tempfile.TemporaryDirectory() as tmp:
            model = Path(tmp) / "m.r4"
            cmd = [str(args.r4), "train", "--data", str(args.data / f"{task}_train.npz"), "--out", str(model),
                   "--seed", str(seed), "--quiet", *SEARCH, *opts]
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"{' '.join(cmd)} failed:\n{p.stderr}")
            report = json.loads((Path(tmp) / "m.r4.report.json").read_text())
        c = report["l2_choice"]
        by_l2 = c["validation_accuracy_by_split"][0]  # one output (linear): [λ][split]
        chosen = c["grid"].index(c["chosen"])
        rec = {"task": task, "method": name, "seed": seed, "grid": c["grid"], "chosen_l2": c["chosen"],
               "validation_by_split": by_l2, "score": sum(by_l2[chosen]) / len(by_l2[chosen]),
               "seconds": round(time.time() - t0, 1)}
        tmp_path = path.with_suffix(".tmp")
        tmp_path.write_text(json.dumps(rec, indent=1))
        tmp_path.replace(path)
        print(f"[{i}/{len(todo)}] {task} {name} seed {seed}: validation {rec['score']:.4f} "
              f"(λ {c['chosen']}, {rec['seconds']} s)", flush=True)


def report(args):
    recs = [json.loads(p.read_text()) for p in sorted((args.out / "runs").glob("*.json"))]
    if not recs:
        sys.exit(f"no runs under {args.out / 'runs'}")
    score = {(r["task"], r["method"], r["seed"]): r["score"] for r in recs}
    task_names = sorted({r["task"] for r in recs})
    names = [m for m, _ in methods()]
    rows, lines = [], []
    header = ["task"] + names + ["best w", "best w − bt", "seeds"]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "---|" * len(header))
    for t in task_names:
        seeds = [s for s in SEEDS if all((t, m, s) in score for m in names)]
        if not seeds:
            continue
        mean = {m: sum(score[(t, m, s)] for s in seeds) / len(seeds) for m in names}
        best = max(names[:-1], key=lambda m: mean[m])
        diffs = [score[(t, best, s)] - score[(t, "bt", s)] for s in seeds]
        d = sum(diffs) / len(diffs)
        rows.append({"task": t, **{m: round(mean[m], 5) for m in names}, "best": best,
                     "best_minus_bt": round(d, 5), "seeds": len(seeds)})
        lines.append("| " + " | ".join([t] + [f"{mean[m]:.4f}" for m in names]
                                       + [best.replace("rmse-bt-w", ""), f"{d:+.4f}", str(len(seeds))]) + " |")
    with open(args.out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    secs = sum(r["seconds"] for r in recs)
    text = "\n".join(lines) + f"\n\n{len(recs)} runs, {secs / 60:.0f} min of training at one thread.\n"
    (args.out / "summary.md").write_text(text)
    print(text)
    if any(math.isnan(r["score"]) for r in recs):
        sys.exit("a score is NaN")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--r4", type=Path, required=True)
    r.add_argument("--data", type=Path, required=True)
    r.add_argument("--out", type=Path, required=True)
    s = sub.add_parser("report")
    s.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    run(args) if args.cmd == "run" else report(args)


if __name__ == "__main__":
    main()
