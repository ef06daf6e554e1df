#!/usr/bin/env python3
"""The confirmation of docs/confirmation-protocol.md: the default learner
against Bradley–Terry and the paper's rMSE given the same search, and the
paper's recipe, on fresh rated data nobody tuned on.

    python3 docs/confirm.py run --r4 target/release/r4 --data DIR --out docs/img/confirm
    python3 docs/confirm.py report --out docs/img/confirm

`run` trains every (task, method, seed) with `r4 train` and keeps each test
trajectory's predicted return (`r4 relabel`, summed over its steps) in
`predictions/TASK/METHOD_seedS.csv`; a run whose file exists is kept, so it
resumes. `report` writes `confirm_summary.csv` and `confirm_tests.csv`:
per task, each method's mean test tau-b over the seeds, and for each
comparison the mean paired (by seed) difference, a 95% interval from a
bootstrap over test trajectories (the seeds' predictions resampled together),
and Holm-adjusted p-values across tasks.
"""

import argparse
import csv
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GRID = "0,0.001,0.01,0.1"
#: method -> r4 train options (each with --ensemble 4 and the run's --seed).
METHODS = {
    "default": [],
    "bt": ["--loss", "bt", "--l2-choose", GRID],
    "rmse": ["--loss", "rmse", "--l2-choose", GRID],
    "recipe": ["--loss", "rmse", "--l2", "0"],
}
# The default with the same λ grid as the others, so that the comparison
# is of losses, not of grids.
METHODS["default-grid"] = ["--l2-choose", GRID]
# The revised default on trajectories of one length (added 2026-12-25; the
# protocol's Deviations): the frozen default's λ search with a linear output.
# Trained only on tasks whose training trajectories all have one length.
METHODS["default-linear"] = ["--output-activation", "linear"]
ONE_LENGTH_ONLY = {"default-linear"}
COMPARISONS = [("default", "bt"), ("default", "rmse"), ("default", "recipe"), ("default-grid", "bt"),
               ("rmse", "bt"), ("default-linear", "default"), ("default-linear", "bt")]
SEEDS = 10
#: runs.csv: one row per training, with the learned reward's per-step
#: statistics on the training data (the report's `reward_stats`).
RUN_FIELDS = ["task", "method", "seed", "seconds", "cpu_seconds", "search_seconds", "l2", "output",
              "mean", "std", "fraction_positive", "return_length_corr"]


def tasks(data: Path, only: str = "") -> list:
    """The tasks under `data` (a `NAME_train.npz` with its `NAME_test.npz`),
    smallest training file first so that the quick tasks finish first, or
    those named in `only` (comma-separated) in that order."""
    found = sorted((p.stat().st_size, p.name[: -len("_train.npz")]) for p in data.glob("*_train.npz")
                   if (data / p.name.replace("_train.npz", "_test.npz")).exists())
    names = [n for _, n in found]
    if not only:
        return names
    wanted = [t for t in only.split(",") if t]
    missing = [t for t in wanted if t not in names]
    if missing:
        sys.exit(f"confirm.py: no task {', '.join(missing)} under {data} (found: {', '.join(names)})")
    return wanted


def run(a) -> None:
    tmp = Path(tempfile.mkdtemp())
    for task in tasks(a.data, a.tasks):
        train, test = a.data / f"{task}_train.npz", a.data / f"{task}_test.npz"
        lens = np.load(test)["len"]
        one_length = len(set(np.load(train)["len"].tolist())) == 1
        for seed in range(a.seeds):
            for method, opts in METHODS.items():
                if method in ONE_LENGTH_ONLY and not one_length:
                    continue
                out = a.out / "predictions" / task / f"{method}_seed{seed}.csv"
                if out.exists():
                    continue
                out.parent.mkdir(parents=True, exist_ok=True)
                model, rew, rep = tmp / "m.r4", tmp / "r.npy", tmp / "m.report.json"
                start, cpu = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
                subprocess.run([a.r4, "train", "--data", str(train), "--out", str(model), "--report", str(rep),
                                "--seed", str(seed),
                                "--ensemble", "4", "--threads", str(a.threads), "--quiet", *opts,
                                *a.train_args.split()],
                               check=True, stdout=subprocess.DEVNULL)
                report = json.loads(rep.read_text())
                subprocess.run([a.r4, "relabel", "--model", str(model), "--data", str(test), "--out", str(rew)],
                               check=True, stdout=subprocess.DEVNULL)
                r = np.load(rew)
                pred = [float(r[i, :lens[i]].astype(np.float64).sum()) for i in range(len(lens))]
                choice = report.get("l2_choice") or {}
                tmp_out = out.with_suffix(".tmp")
                with open(tmp_out, "w", newline="") as f:
                    w = csv.writer(f)
                    w.writerow(["trajectory", "predicted_return", "l2", "output"])
                    for i, p in enumerate(pred):
                        w.writerow([i, repr(p), choice.get("chosen", ""),
                                    choice.get("chosen_output", "")])
                tmp_out.replace(out)
                stats = report.get("reward_stats") or {}
                runs = a.out / "runs.csv"
                fresh = not runs.exists()
                with open(runs, "a", newline="") as f:
                    w = csv.writer(f)
                    if fresh:
                        w.writerow(RUN_FIELDS)
                    used = resource.getrusage(resource.RUSAGE_CHILDREN)
                    cpu_s = used.ru_utime + used.ru_stime - cpu.ru_utime - cpu.ru_stime
                    w.writerow([task, method, seed, round(time.monotonic() - start, 1), round(cpu_s, 1),
                                round(report.get("search_seconds") or 0.0, 1), choice.get("chosen", ""),
                                choice.get("chosen_output", ""),
                                *(stats.get(k, "") for k in RUN_FIELDS[8:])])
                print(f"{task} {method} seed {seed}: done", flush=True)


def tau_b(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import kendalltau
    return float(kendalltau(x, y).statistic)


def runs_summary(path: Path) -> list:
    """Per task and method, over the trainings in `runs.csv` (the last row
    of a (task, method, seed) counts): how many, their mean CPU seconds, how
    often the search chose softplus, and the learned per-step reward's mean
    offset in units of its spread and its return-length correlation."""
    if not path.exists():
        return []
    last = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            last[(r["task"], r["method"], r["seed"])] = r
    groups = {}
    for (task, method, _), r in sorted(last.items()):
        groups.setdefault((task, method), []).append(r)

    def mean(rows, key):
        vals = [float(r[key]) for r in rows if r[key] not in ("", None)]
        return round(float(np.mean(vals)), 4) if vals else ""

    out = []
    for (task, method), rows in groups.items():
        offsets = [float(r["mean"]) / float(r["std"]) for r in rows if r["mean"] and r["std"] and float(r["std"]) > 0]
        out.append({"task": task, "method": method, "trainings": len(rows),
                    "cpu_seconds_mean": mean(rows, "cpu_seconds"),
                    "softplus_share": round(sum(r["output"] == "softplus" for r in rows) / len(rows), 2),
                    "mean_over_std_median": round(float(np.median(offsets)), 2) if offsets else "",
                    "return_length_corr_mean": mean(rows, "return_length_corr")})
    return out


def holm(p: list) -> list:
    order = np.argsort(p)
    m, out, run_max = len(p), [0.0] * len(p), 0.0
    for rank, i in enumerate(order):
        run_max = max(run_max, min(1.0, (m - rank) * p[i]))
        out[i] = run_max
    return out


def report(a) -> None:
    rng = np.random.default_rng(0)
    summary, tests = [], []
    for task_dir in sorted((a.out / "predictions").iterdir()):
        task = task_dir.name
        truth = np.load(a.data / f"{task}_test.npz")["true_return"] if a.data else None
        preds = {}
        for method in METHODS:
            runs = []
            for seed in range(a.seeds):
                f = task_dir / f"{method}_seed{seed}.csv"
                if f.exists():
                    with open(f) as fh:
                        runs.append([float(r["predicted_return"]) for r in csv.DictReader(fh)])
            if len(runs) == a.seeds:
                preds[method] = np.array(runs)
        # Each (method, seed)'s tau-b on the test set, shared by the summary and the comparisons.
        full = {m: [tau_b(p[s], truth) for s in range(len(p))] for m, p in preds.items()}
        for method, p in preds.items():
            taus = full[method]
            summary.append({"task": task, "method": method, "seeds": len(p),
                            "tau_b_mean": round(float(np.mean(taus)), 4),
                            "tau_b_std": round(float(np.std(taus, ddof=1)), 4)})
        n = len(truth)
        boot = [rng.integers(0, n, n) for _ in range(a.bootstrap)]
        # Each (method, seed)'s tau-b on each resample, computed once and shared
        # by every comparison that reads the method.
        resampled = {m: [[tau_b(p[s][idx], truth[idx]) for idx in boot] for s in range(a.seeds)]
                     for m, p in preds.items() if any(m in c for c in COMPARISONS)}
        for x, y in COMPARISONS:
            if x not in preds or y not in preds:
                continue
            diff = [full[x][s] - full[y][s] for s in range(a.seeds)]
            tx, ty = resampled[x], resampled[y]
            bd = np.array([np.mean([tx[s][i] - ty[s][i] for s in range(a.seeds)]) for i in range(len(boot))])
            p = 2 * min((bd <= 0).mean(), (bd >= 0).mean())
            tests.append({"task": task, "comparison": f"{x} - {y}", "mean_paired_diff": round(float(np.mean(diff)), 4),
                          "ci_low": round(float(np.quantile(bd, 0.025)), 4),
                          "ci_high": round(float(np.quantile(bd, 0.975)), 4), "p": float(max(p, 1 / a.bootstrap))})
    for comp in {t["comparison"] for t in tests}:
        rows = [t for t in tests if t["comparison"] == comp]
        for t, adj in zip(rows, holm([t["p"] for t in rows])):
            t["p_holm"] = round(adj, 4)
    runs = runs_summary(a.out / "runs.csv")
    for name, rows in [("confirm_summary.csv", summary), ("confirm_tests.csv", tests),
                       ("confirm_runs.csv", runs)]:
        if rows:
            with open(a.out / name, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
    (a.out / "summary.md").write_text(markdown(summary, tests, runs))
    print(json.dumps({"summary": summary, "tests": tests, "runs": runs}, indent=1))


def markdown(summary: list, tests: list, runs: list) -> str:
    """The report's three tables as Markdown (`summary.md`): the tasks with
    all seeds of a method, the paired comparisons with their Holm-adjusted
    p-values and verdicts, and every training's choices and reward."""
    done = len({r["task"] for r in summary})
    holm_over = (f"Holm is over the tasks listed here, {done} of the protocol's 8 so far." if done < 8
                 else "Holm is over the protocol's 8 tasks.")
    lines = ["# Confirmation on fresh data: results", "",
             "Generated by `docs/confirm.py report` from `predictions/` and `runs.csv`; the protocol is",
             f"`docs/confirmation-protocol.md`. {holm_over}", "",
             "| task | method | seeds | test tau-b, mean ± std |", "|---|---|---|---|"]
    lines += [f"| {r['task']} | {r['method']} | {r['seeds']} | {r['tau_b_mean']:.4f} ± {r['tau_b_std']:.4f} |"
              for r in summary]
    lines += ["", "| task | comparison | mean paired difference | 95% interval | p | p (Holm) | verdict |",
              "|---|---|---|---|---|---|---|"]
    for t in tests:
        p = t.get("p_holm", t["p"])
        verdict = ("ahead" if t["mean_paired_diff"] > 0 else "behind") if p < 0.05 else "level at this power"
        lines.append(f"| {t['task']} | {t['comparison']} | {t['mean_paired_diff']:+.4f} | "
                     f"[{t['ci_low']:+.4f}, {t['ci_high']:+.4f}] | {t['p']:.4f} | {p:.4f} | {verdict} |")
    lines += ["", "| task | method | trainings | CPU s (mean) | softplus chosen | reward mean / std (median) | "
              "return-length correlation |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['task']} | {r['method']} | {r['trainings']} | {r['cpu_seconds_mean']} | "
              f"{r['softplus_share']:.0%} | {r['mean_over_std_median']} | {r['return_length_corr_mean']} |"
              for r in runs]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["run", "report"])
    ap.add_argument("--r4", default="target/release/r4")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--bootstrap", type=int, default=2000)
    ap.add_argument("--seeds", type=int, default=SEEDS, help="seeds 0 .. N-1 (the protocol's: 10)")
    ap.add_argument("--train-args", default="", help="extra r4 train options for every training (tests only)")
    ap.add_argument("--tasks", default="", help="run only these tasks (comma-separated), in this order")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    (run if a.what == "run" else report)(a)


if __name__ == "__main__":
    sys.exit(main())
