#!/usr/bin/env python3
"""Where the test TAC of a reward model on a variable-length task is lost: for
each seed and loss, one single-member training (`r4.train`, the given λ, one
thread, so the run is the experiment's run of that seed to the last digit),
then on the test set its TAC, the tau-b against the true return inside each
rating class, and the tau-b of its predicted return against episode length.

    python docs/idp_modes.py TRAIN.npz TEST.npz --seeds 0 11 --losses rmse-bt bt --l2 0.1

Prints a Markdown table. Needs the `r4` Python package (python/)."""

import argparse

import numpy as np
import r4


def tau(a, b) -> float:
    return r4.metrics.tau_b(np.asarray(a, float), np.asarray(b, float))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("train")
    ap.add_argument("test")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--losses", nargs="+", default=["rmse-bt", "bt"])
    ap.add_argument("--l2", type=float, default=0.1)
    a = ap.parse_args()
    train = r4.Dataset.load(a.train)
    test = r4.Dataset.load(a.test)
    arrays = test.to_arrays()
    y = np.asarray(test.true_return)
    c = np.asarray(test.ratings)
    lengths = np.asarray(test.lengths)
    classes = range(test.num_classes)
    print(f"test set: {len(y)} trajectories, class counts {np.bincount(c).tolist()}, "
          f"tau-b of length against true return {tau(lengths, y):.4f}\n")
    head = " | ".join(f"class {k}" for k in classes)
    print(f"| seed | loss | TAC | {head} | tau-b against length |")
    print("|---|---|---|" + "---|" * test.num_classes + "---|")
    for seed in a.seeds:
        for loss in a.losses:
            m = r4.train(train, loss=loss, l2=a.l2, ensemble=1, threads=1, seed=seed,
                         progress=False)
            p = np.asarray(m.model.returns(arrays["obs"], arrays["act"], arrays["lengths"]))
            inside = " | ".join(f"{tau(p[c == k], y[c == k]):.3f}" for k in classes)
            print(f"| {seed} | {loss} | {tau(p, y):.4f} | {inside} | {tau(p, lengths):.3f} |",
                  flush=True)


if __name__ == "__main__":
    main()
