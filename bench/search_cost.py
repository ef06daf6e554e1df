#!/usr/bin/env python3
"""What the default search costs, and whether a cheaper one chooses as well.

For each rated training set, `r4 train` runs the full search (every
candidate on five validation splits at the training's whole budget: the
reference), which scores all four (output, λ) candidates split by split;
then each cheaper search variant runs on the same data, and its choice is
judged by the reference's five-split score of the candidate it chose (the
reference's own choice is the best of those by construction): the loss
against the reference choice, with the standard error of the paired
per-split differences.

Timing: the PyTorch recipe (bench/pytorch_recipe.py, 1500 steps, 1 thread)
and the default `r4 train` (search included, 4 members, 1 thread) on the
first data set, back to back.

    python3 bench/search_cost.py --r4 target/release/r4 --data ../shared/data/reacher_train.npz \\
        ../shared/data/hopper_train.npz --out bench/results/search_cost

Writes choices.csv (one row per data set and variant) and timing.json.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

VARIANTS = {
    # name: r4 train options (every search but the halving one trains all its
    # candidates to its budget: --l2-keep 0)
    "reference": ["--l2-splits", "5", "--l2-budget", "1", "--l2-margin", "0", "--l2-keep", "0"],
    "5 splits, full, margin 1": ["--l2-splits", "5", "--l2-budget", "1", "--l2-margin", "1", "--l2-keep", "0"],
    "2 splits, 1/2, margin 1": ["--l2-splits", "2", "--l2-budget", "0.5", "--l2-margin", "1", "--l2-keep", "0"],
    "2 splits, 1/4, margin 1": ["--l2-splits", "2", "--l2-budget", "0.25", "--l2-margin", "1", "--l2-keep", "0"],
    "2 splits, 1/4, best": ["--l2-splits", "2", "--l2-budget", "0.25", "--l2-margin", "0", "--l2-keep", "0"],
    "3 splits, 1/4, best": ["--l2-splits", "3", "--l2-budget", "0.25", "--l2-margin", "0", "--l2-keep", "0"],
    "2 splits, 1/2, best": ["--l2-splits", "2", "--l2-budget", "0.5", "--l2-margin", "0", "--l2-keep", "0"],
    "1 split, 1/4": ["--l2-splits", "1", "--l2-budget", "0.25", "--l2-margin", "0", "--l2-keep", "0"],
    # Successive halving: all four candidates to 1/4, the best two on to 1/2.
    "2 splits, 1/2, halving 2": ["--l2-splits", "2", "--l2-budget", "0.5", "--l2-margin", "0", "--l2-keep", "2"],
}


def search_steps(choice):
    """The single-member steps a search took in all: every training to its
    first rung, the kept ones on to the validation steps."""
    n = len(choice["grid"]) * len(choice.get("outputs", [1])) * choice["splits"]
    h = choice.get("halving")
    if not h:
        return n * (choice.get("validation_steps") or 0)
    first, full = h["rung_steps"]
    return n * first + len(h["kept"]) * choice["splits"] * (full - first)


def train(r4, data, out, extra, threads=1, ensemble="1"):
    report = out.with_suffix(".report.json")
    t0 = time.time()
    subprocess.run([r4, "train", "--data", str(data), "--out", str(out), "--report", str(report),
                    "--threads", str(threads), "--ensemble", ensemble, "--quiet", *extra],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads(report.read_text()), time.time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--r4", default="target/release/r4")
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--small", type=int, default=60,
                    help="also a subset of this many trajectories of the first data set (0: none)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--python", default=sys.executable)
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--variants", help="comma-separated variant names to run (default: all)")
    ap.add_argument("--csv-name", default="choices.csv")
    ap.add_argument("--timing-only", action="store_true", help="only the timing, on the first data set")
    ap.add_argument("--timing-threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--timing-variants", nargs="+", default=["default", "reference search"],
                    choices=["default", "reference search", "default without halving",
                             "default with the output choice"], help="the r4 trainings timed beside the recipe")
    ap.add_argument("--timing-file", default="timing.json", help="file name of the timing under --out")
    ap.add_argument("--small-only", action="store_true",
                    help="run on a --small subset of every data set instead of the sets themselves")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp())
    sets = [Path(d) for d in a.data]
    def subset(path: Path) -> Path:
        z = dict(np.load(path))
        rng = np.random.default_rng(0)
        n = len(z["rating"])
        idx = np.sort(rng.choice(n, size=min(a.small, n), replace=False))
        small = tmp / f"{path.stem}_{a.small}.npz"
        np.savez(small, **{k: (v[idx] if v.shape[:1] == (n,) else v) for k, v in z.items()})
        return small

    if a.small_only:
        sets = [subset(p) for p in sets]
    elif a.small:
        sets.append(subset(sets[0]))
    rows = []
    for d in ([] if a.timing_only else sets):
        ref, _ = train(a.r4, d, tmp / f"{d.stem}_ref.r4", VARIANTS["reference"])
        c = ref["l2_choice"]
        outputs, grid = c["outputs"], c["grid"]
        by = np.array(c["validation_accuracy_by_split"], dtype=float)  # [output][λ][split]
        means = by.mean(axis=2)
        ref_o, ref_l = outputs.index(c["chosen_output"]), grid.index(c["chosen"])
        for name, opts in VARIANTS.items():
            if a.variants and name != "reference" and name not in a.variants.split(";"):
                continue
            if name == "reference":
                rep, secs = ref, None
            else:
                rep, secs = train(a.r4, d, tmp / f"{d.stem}_{len(rows)}.r4", opts)
            v = rep["l2_choice"]
            o, l = outputs.index(v["chosen_output"]), grid.index(v["chosen"])
            diff = by[o, l] - by[ref_o, ref_l]
            se = diff.std(ddof=1) / np.sqrt(len(diff))
            rows.append({
                "data": d.stem, "trajectories": len(np.load(d)["rating"]), "variant": name,
                "chosen_output": v["chosen_output"], "chosen_l2": v["chosen"],
                "reference_score_of_choice": round(float(means[o, l]), 5),
                "reference_best": round(float(means[ref_o, ref_l]), 5),
                "loss": round(float(-diff.mean()), 5), "loss_se": round(float(se), 5),
                "search_seconds": round(rep.get("search_seconds") or 0.0, 2),
                "validation_trainings": len(v["grid"]) * len(v.get("outputs", [1])) * v["splits"],
                "validation_steps": v.get("validation_steps"),
                "search_steps": search_steps(v),
            })
            print(json.dumps(rows[-1]), flush=True)
    if rows:
        with open(a.out / a.csv_name, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    if a.no_timing:
        return
    # Timing, back to back at one and at two threads: the PyTorch recipe,
    # then the default r4 train (its search included, 4 members) and r4
    # train with the reference search.
    here = Path(__file__).resolve().parent
    d = Path(a.data[0])
    test = Path(str(d).replace("_train", "_test"))
    timing = {"data": str(d)}
    for threads in a.timing_threads:
        env = dict(os.environ, OMP_NUM_THREADS=str(threads))
        t0 = time.time()
        out = subprocess.run([a.python, str(here / "pytorch_recipe.py"), "--train", str(d), "--test", str(test),
                              "--threads", str(threads), "--json"], check=True, capture_output=True, text=True,
                             env=env)
        pytorch = {"wall_seconds": round(time.time() - t0, 2), **json.loads(out.stdout.strip().splitlines()[-1])}
        timing[f"pytorch recipe, {threads} thread(s)"] = pytorch
        timed = {"default": [], "reference search": VARIANTS["reference"],
                 "default without halving": ["--l2-keep", "0"],
                 # The output scored on any data: the default before it kept a
                 # linear output on trajectories of one length.
                 "default with the output choice": ["--output-choose", "linear,softplus"]}
        for name in a.timing_variants:
            opts = timed[name]
            rep, secs = train(a.r4, d, tmp / "timing.r4", opts, threads=threads, ensemble="4")
            timing[f"r4 train ({name}), {threads} thread(s)"] = {
                "wall_seconds": round(secs, 2), "search_seconds": rep.get("search_seconds"),
                "ratio_to_pytorch_recipe": round(secs / pytorch["seconds_total"], 2),
                "ratio_to_pytorch_recipe_wall": round(secs / pytorch["wall_seconds"], 2)}
    (a.out / a.timing_file).write_text(json.dumps(timing, indent=2))
    print(json.dumps(timing, indent=2))


if __name__ == "__main__":
    main()
