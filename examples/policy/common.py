"""Shared pieces of the policy experiments: environments, evaluation of the
true return, resumable CSV runs, Welch's t-test, plots."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Dict, Iterable, List, Optional, Sequence

import numpy as np

#: Evaluation episodes use seeds from here on, apart from every training seed.
EVAL_SEED = 1_000_000

#: Each reward learner's `r4.train` keywords (docs/policy-protocol.md); `true`
#: is SAC on the task's own reward. `default` is `r4.train` with no options;
#: `bt` and `rbrl` change only the loss, so they get the default's search.
METHODS = {
    "true": None,
    "r4": {"loss": "rmse", "l2": 0.0, "ensemble": 1},
    "default": {},
    "bt": {"loss": "bt"},
    "rbrl": {"loss": "rbrl"},
    # Cell F: on trajectories of one length, what the revised default trains
    # (docs/policy-protocol.md, Deviations, 2026-12-25).
    "default-linear": {"output_activation": "linear"},
    # Cell G: the paper's rMSE with the confirmation's search and a linear
    # output (docs/policy-protocol.md, Deviations, 2026-12-25).
    "rmse-linear": {"loss": "rmse", "l2_choose": [0.0, 0.001, 0.01, 0.1],
                    "output_activation": "linear"},
}

#: Learners whose run is another's where their rewards are the same (cell F):
#: learner -> the learner whose run it shares.
SHARES = {"default-linear": "default"}

#: The online loop's learners (`r4.OnlineLearner` keywords besides the loop's
#: own): the default has no data to search λ on, so it takes the default's
#: loss with λ = 0.01, the value the default trains with on data too small
#: for a validation split.
ONLINE_METHODS = {
    "true": None,
    "r4": {"loss": "rmse"},
    "default": {"loss": "rmse-bt", "l2": 0.01},
    "rbrl": {"loss": "rbrl"},
}


def run_csv(out: Path, method: str, seed: int) -> Path:
    """Where run (method, seed) keeps its true-return curve; it exists only
    once the run has finished."""
    return out / "runs" / f"{method}_seed{seed}.csv"


def pending_jobs(out: Path, methods: str, seeds: str, common: List[str],
                 known: Optional[Dict] = None) -> List[List[str]]:
    """The `--run METHOD SEED` argument lists (after `common`) of every run not
    yet finished, seed-major, so every method gets its first seeds before any
    gets more. A method name not in `known` (default `METHODS`) is refused."""
    known = METHODS if known is None else known
    names = parse_list(methods)
    for m in names:
        if m not in known:
            raise SystemExit(f"unknown method {m}; methods: {', '.join(known)}")
    return [[*common, "--run", m, str(s)] for s in parse_list(seeds, int) for m in names
            if not run_csv(out, m, s).exists()]


def parse_list(s: str, kind: Callable = str) -> List:
    """`"0,1,2"` or `"0-4"` (ints) as a list."""
    out = []
    for part in s.split(","):
        part = part.strip()
        if kind is int and "-" in part[1:]:
            a, b = part.split("-", 1)
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(kind(part))
    return out


def one_thread() -> None:
    """Each run on one core: two runs share the machine's two cores."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def evaluate(agent, env_name: str, episodes: int, seed: int) -> float:
    """Mean *true* return of the deterministic policy over `episodes` fresh
    episodes of the unwrapped task (episode k of training seed s starts from
    seed EVAL_SEED + 1000 s + k, never a training seed)."""
    import gymnasium as gym

    env = gym.make(env_name)
    total = 0.0
    for k in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + 1000 * seed + k)
        done = False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            done = term or trunc
    env.close()
    return total / episodes


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence]) -> None:
    """Writes a CSV atomically (a run's file exists only once it is whole)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    os.replace(tmp, path)


def read_runs(folder: Path) -> Dict[str, Dict[int, List[tuple]]]:
    """{method: {seed: [(step, true_return), ...]}} from a results folder."""
    out: Dict[str, Dict[int, List[tuple]]] = {}
    for p in sorted((folder / "runs").glob("*.csv")):
        with open(p) as f:
            for row in csv.DictReader(f):
                out.setdefault(row["method"], {}).setdefault(int(row["seed"]), []).append(
                    (int(row["step"]), float(row["true_return"]))
                )
    return out


def run_jobs(script: Path, jobs: List[List[str]], parallel: int) -> None:
    """Runs `python script <args>` for each job, `parallel` at a time; a
    failed job is reported and the others go on."""

    def one(args: List[str]) -> int:
        t = time.time()
        p = subprocess.run([sys.executable, str(script), *args])
        print(f"[{' '.join(args)}] exit {p.returncode} after {time.time() - t:.0f} s", flush=True)
        return p.returncode

    with ThreadPoolExecutor(max_workers=parallel) as ex:
        codes = list(ex.map(one, jobs))
    if any(codes):
        raise SystemExit(f"{sum(c != 0 for c in codes)} run(s) failed")


def welch(a: Sequence[float], b: Sequence[float]) -> Optional[Dict[str, float]]:
    """Welch's t-test (unequal variances), two-sided."""
    from scipy import stats

    if len(a) < 2 or len(b) < 2:
        return None
    t, p = stats.ttest_ind(a, b, equal_var=False)
    return {"t": float(t), "p": float(p)}


def ci95(x: np.ndarray) -> np.ndarray:
    """Half-width of the 95% t-interval of the mean over axis 0."""
    from scipy import stats

    n = x.shape[0]
    if n < 2:
        return np.zeros(x.shape[1:])
    return stats.t.ppf(0.975, n - 1) * x.std(axis=0, ddof=1) / np.sqrt(n)


def summarize(folder: Path, title: str, baseline: str = "true") -> str:
    """Plot (mean true return ± 95% CI against steps), and a Markdown table:
    final return and area under the learning curve per method, each against
    `baseline` by Welch's t-test."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = read_runs(folder)
    curves = {}
    for method, seeds in runs.items():
        steps = sorted({s for rows in seeds.values() for s, _ in rows})
        full = [dict(rows) for rows in seeds.values() if len(rows) == len(steps)]
        if not full:
            continue
        curves[method] = (np.array(steps), np.array([[r[s] for s in steps] for r in full]))
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for method, (steps, y) in sorted(curves.items()):
        m, h = y.mean(axis=0), ci95(y)
        ax.plot(steps, m, label=f"{method} (n={y.shape[0]})")
        ax.fill_between(steps, m - h, m + h, alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("true return (evaluation episodes)")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(folder / "learning_curves.png", dpi=120)
    plt.close(fig)

    def auc(steps, y):
        return np.trapezoid(y, steps, axis=1) / (steps[-1] - steps[0])

    lines = [
        f"| method | seeds | final true return (mean ± 95% CI) | AUC (mean return over training) | final vs {baseline}: Welch t, p | AUC vs {baseline}: t, p |",
        "|---|---|---|---|---|---|",
    ]
    summary = {}
    base = curves.get(baseline)
    for method, (steps, y) in sorted(curves.items()):
        final, area = y[:, -1], auc(steps, y)
        row = {"seeds": int(y.shape[0]), "final": final.tolist(), "auc": area.tolist()}
        tf = ta = None
        if base is not None and method != baseline:
            tf = welch(final, base[1][:, -1])
            ta = welch(area, auc(base[0], base[1]))
        row["welch_final"], row["welch_auc"] = tf, ta
        summary[method] = row
        fmt = lambda t: "—" if t is None else f"{t['t']:+.2f}, {t['p']:.3f}"
        lines.append(
            f"| {method} | {y.shape[0]} | {final.mean():.2f} ± {ci95(final[:, None])[0]:.2f} | "
            f"{area.mean():.2f} ± {ci95(area[:, None])[0]:.2f} | {fmt(tf)} | {fmt(ta)} |"
        )
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    table = "\n".join(lines)
    (folder / "summary.md").write_text(f"# {title}\n\n{table}\n")
    return table
