#!/usr/bin/env python3
"""The R4 paper's offline domains as rated train/test pairs: Reacher-v5,
InvertedDoublePendulum-v5 and HalfCheetah-v5, each with equal and with
imbalanced class bins.

Each task's pool of rollouts comes from `collect.py`'s recipe: SAC trained on
the task's reward, its policy at evenly spaced stages (the first untrained)
rolled out with several sizes of Gaussian action noise. The pool's returns
are cut into `--classes` classes at its quantiles. Then, disjointly:

* `NAME_test.npz`: `--test-per-class` trajectories from every class;
* `NAME_train.npz` (equal bins): `--train / classes` from every class;
* `NAME-imbalanced_train.npz`: the IRLL/R4 `read_bin_data` "imbalanced"
  distribution: a share `--imbalanced-factor` of `--train` in the worst class,
  the rest split evenly over the others (the paper's code defaults to 0.95,
  which leaves 6 or 7 trajectories per upper class at 400; 0.85 leaves 20).
  Its test file is a copy of `NAME_test.npz`, so that `r4 experiment --dir`
  finds the pair; with `--own-tests` it is drawn on its own, disjoint from
  every other set, so that the two tasks are judged on different
  trajectories (what docs/confirmation-protocol.md asks of fresh data).

    python examples/policy/domains.py --out examples/policy/results/domains

Runs every task one after the other on one thread (about 15 min here); a
task whose files exist is kept.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np

from collect import sac_pool, save_npz
from common import one_thread

#: name, Gymnasium id, SAC steps, rollout horizon (None: the task's own).
TASKS = [
    ("reacher", "Reacher-v5", 15000, None),
    ("idp", "InvertedDoublePendulum-v5", 10000, 250),
    ("halfcheetah", "HalfCheetah-v5", 15000, 100),
    ("hopper", "Hopper-v5", 15000, 200),
]


def split(ratings: np.ndarray, classes: int, test_per_class: int, train_counts, rng):
    """Disjoint test and train index sets drawn per class."""
    test, train = [], []
    for c in range(classes):
        idx = rng.permutation(np.flatnonzero(ratings == c))
        need = test_per_class + train_counts[c]
        if len(idx) < need:
            raise SystemExit(f"class {c} has {len(idx)} trajectories, {need} needed")
        test += list(idx[:test_per_class])
        train += list(idx[test_per_class:need])
    return np.array(sorted(test)), np.array(sorted(train))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--tasks", default=",".join(t[0] for t in TASKS))
    ap.add_argument("--classes", type=int, default=4)
    ap.add_argument("--train", type=int, default=400)
    ap.add_argument("--test-per-class", type=int, default=75)
    ap.add_argument("--imbalanced-factor", type=float, default=0.85)
    ap.add_argument("--snapshots", type=int, default=6)
    ap.add_argument("--noise", default="0,0.2,0.5,1.0", help="action noise std, as fractions of the half range")
    ap.add_argument("--episodes", type=int, default=80, help="per snapshot and noise level")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--own-tests", action="store_true",
                    help="draw the imbalanced task's test set on its own (disjoint) instead of copying")
    a = ap.parse_args()
    one_thread()
    want = a.tasks.split(",")
    k = a.classes
    equal = [a.train // k + (1 if c >= k - a.train % k else 0) for c in range(k)]
    worst = int(a.train * a.imbalanced_factor)
    rest = a.train - worst
    imbalanced = [worst] + [rest // (k - 1) + (1 if c >= k - 1 - rest % (k - 1) else 0) for c in range(k - 1)]
    noises = [float(x) for x in a.noise.split(",")]
    # Each class holds about a k-th of the pool (its quantiles): refuse before
    # any SAC run when the largest need of a class cannot fit.
    per_class = a.snapshots * len(noises) * a.episodes // k
    need = max(a.test_per_class * (2 if a.own_tests else 1) + equal[c] + imbalanced[c] for c in range(k))
    if per_class < need:
        enough = -(-need * k // (a.snapshots * len(noises)))
        raise SystemExit(f"a pool of {a.snapshots * len(noises) * a.episodes} rollouts holds about {per_class} "
                         f"per class, {need} needed: raise --episodes to at least {enough}")
    for name, env, sac_steps, horizon in TASKS:
        if name not in want:
            continue
        files = [a.out / f"{name}_train.npz", a.out / f"{name}_test.npz",
                 a.out / f"{name}-imbalanced_train.npz", a.out / f"{name}-imbalanced_test.npz"]
        if all(f.exists() for f in files):
            print(f"{name}: kept")
            continue
        t0 = time.time()
        rng = np.random.default_rng(a.seed)
        pool = sac_pool(env, sac_steps, a.snapshots, noises, a.episodes, horizon, a.seed, rng)
        returns = np.array([g for _, _, g in pool])
        thresholds = np.quantile(returns, np.arange(1, k) / k)
        ratings = np.searchsorted(thresholds, returns, side="right")
        test, train = split(ratings, k, a.test_per_class, equal, rng)
        # The imbalanced set is drawn from what the test set left, like the equal one.
        left = np.setdiff1d(np.arange(len(pool)), test)
        imb = []
        for c in range(k):
            idx = left[ratings[left] == c]
            imb += list(rng.choice(idx, imbalanced[c], replace=False))
        imb = np.array(sorted(imb))
        own = None
        if a.own_tests:
            # From what neither test set nor either training set took.
            rest = np.setdiff1d(left, np.union1d(train, imb))
            own = []
            for c in range(k):
                idx = rest[ratings[rest] == c]
                if len(idx) < a.test_per_class:
                    raise SystemExit(f"{name}: class {c} has {len(idx)} trajectories left for the "
                                     f"imbalanced test set, {a.test_per_class} needed (raise --episodes)")
                own += list(rng.choice(idx, a.test_per_class, replace=False))
        # Every set drawn: only now write, so that a refusal leaves no files.
        save_npz(files[0], pool, train, ratings, thresholds)
        save_npz(files[1], pool, test, ratings, thresholds)
        save_npz(files[2], pool, imb, ratings, thresholds)
        if own is not None:
            save_npz(files[3], pool, np.array(sorted(own)), ratings, thresholds)
        else:
            shutil.copyfile(files[1], files[3])
        print(f"{name} ({env}): pool {len(pool)}, thresholds {np.round(thresholds, 2).tolist()}, "
              f"train {np.bincount(ratings[train], minlength=k).tolist()}, "
              f"imbalanced {np.bincount(ratings[imb], minlength=k).tolist()}, "
              f"test {np.bincount(ratings[test], minlength=k).tolist()}, {time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
