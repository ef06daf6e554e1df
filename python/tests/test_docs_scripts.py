"""The analysis scripts under docs/ that experiments.md quotes: the exact
permutation test (compare.py), the summary of per-task searches (search.py), the
confirmation's Holm step (confirm.py) and the pairwise-weight table (pair_weight.py)."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_permutation_p_counts_every_split():
    compare = _load("compare")
    # Completely separated groups of 5: only the observed split and its mirror
    # are as extreme, 2 of C(10, 5) = 252.
    assert math.isclose(compare.permutation_p([5, 6, 7, 8, 9], [0, 1, 2, 3, 4]), 2 / 252)
    # Identical groups: every split is at least as extreme.
    assert compare.permutation_p([1, 1, 1], [1, 1, 1]) == 1.0
    # Unequal sizes: C(5, 2) = 10 splits; {1, 1} against {0, 0, 0} is the only
    # split as extreme (the mirror would need three 1s).
    assert math.isclose(compare.permutation_p([1, 1], [0, 0, 0]), 1 / 10)


def test_permutation_p_samples_when_there_are_too_many_splits():
    compare = _load("compare")
    # 20 a side: C(40, 20) is about 1.4e11 splits, so dealings are drawn.
    a = [1.0] * 20
    b = [0.0] * 20
    # Separated groups: no random dealing is as extreme (the chance of one is
    # 2 / 1.4e11), so p is the smallest a draw can give.
    assert compare.permutation_p(a, b, draws=2000) == 1 / 2001
    # Identical groups: every dealing is as extreme.
    assert compare.permutation_p([1.0] * 20, [1.0] * 20, draws=2000) == 1.0
    # Seeded: the same runs give the same p; it is near the exact value for
    # a difference in the middle of the distribution.
    mixed = [float(i % 3) for i in range(20)], [float(i % 4) for i in range(20)]
    p1 = compare.permutation_p(*mixed, draws=5000)
    assert p1 == compare.permutation_p(*mixed, draws=5000)
    assert 0.05 < p1 <= 1.0


def _csv(path: Path, header: str, lines: list) -> None:
    path.write_text("\n".join([header] + lines) + "\n")


def _search_csv(path: Path, rows: list) -> None:
    _csv(path, "experiment,task,method,x,seed,setting,value,accuracy",
         [f"baselines,{t},{m},0,{s},l2,{v},{a}" for t, m, s, v, a in rows])


def test_search_summary_reports_the_choice_margin_and_ties(tmp_path):
    p = tmp_path / "baselines_search.csv"
    _search_csv(p, [
        # Split 0 tells the candidates apart, split 1 ties at a perfect 1.
        ("arm", "bt-l2-pooled", 0, 0.01, 0.99), ("arm", "bt-l2-pooled", 0, 0.1, 0.98),
        ("arm", "bt-l2-pooled", 1, 0.01, 1.0), ("arm", "bt-l2-pooled", 1, 0.1, 1.0),
        # A tie on every split: the first candidate, as r4 chooses.
        ("idp", "r4-bt-l2-pooled", 0, 0.01, 0.995), ("idp", "r4-bt-l2-pooled", 0, 0.1, 0.995),
    ])
    out = subprocess.run([sys.executable, str(DOCS / "search.py"), str(p)], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert out[0].startswith("| task | method |")
    arm = next(line for line in out if line.startswith("| arm "))
    assert arm == ("| arm | bt-l2-pooled | 0.01: 0.9950, 0.1: 0.9900 | 0.01 | 0.0050 | 2 | 1 | 1 |")
    idp = next(line for line in out if line.startswith("| idp "))
    assert idp == "| idp | r4-bt-l2-pooled | 0.01: 0.9950, 0.1: 0.9950 | 0.01 | 0.0000 | 1 | 1 | 0 |"


def test_search_summary_names_the_output_of_joint_candidates(tmp_path):
    p = tmp_path / "baselines_search.csv"
    head = "experiment,task,method,x,seed,setting,value,accuracy,output"
    _csv(p, head, [f"baselines,arm,bt-joint,0,{s},l2,{v},{a},{o}" for s, o, v, a in [
        # Both outputs at λ = 0.1 score alike: softplus wins at 0.01.
        (0, "linear", 0.01, 0.97), (0, "linear", 0.1, 0.98),
        (0, "softplus", 0.01, 0.99), (0, "softplus", 0.1, 0.98),
    ]] + ["baselines,arm,bt-l2-pooled,0,0,l2,0.01,0.9,"])
    out = subprocess.run([sys.executable, str(DOCS / "search.py"), str(p)], capture_output=True,
                         text=True, check=True).stdout.splitlines()
    joint = next(line for line in out if "bt-joint" in line)
    assert joint == ("| arm | bt-joint | linear 0.01: 0.9700, linear 0.1: 0.9800, softplus 0.01: 0.9900, "
                     "softplus 0.1: 0.9800 | softplus 0.01 | 0.0100 | 1 | 0 | 0 |")
    pooled = next(line for line in out if "bt-l2-pooled" in line)
    assert pooled.startswith("| arm | bt-l2-pooled | 0.01: 0.9000 | 0.01 |")


def _runs_csv(path: Path, rows: list) -> None:
    _csv(path, "experiment,task,method,x,seed,tac,eps,l2,seconds",
         [f"baselines,{t},{m},0,{s},{tac},,{l2},1.0" for t, m, s, tac, l2 in rows])


def test_pooled_choice_collects_the_runs_at_that_lambda(tmp_path):
    search = tmp_path / "search.csv"
    # Over both seeds 0.1 wins (seed 0 alone would choose 0.01).
    _search_csv(search, [
        ("arm", "bt-l2-pooled", 0, 0.01, 0.99), ("arm", "bt-l2-pooled", 0, 0.1, 0.98),
        ("arm", "bt-l2-pooled", 1, 0.01, 0.97), ("arm", "bt-l2-pooled", 1, 0.1, 1.0),
    ])
    first, second = tmp_path / "a.csv", tmp_path / "b.csv"
    # Seed 0 at 0.1 only as a fixed-λ run; seed 1 as the pooled method's own
    # run and again as a fixed-λ run (the same training, the same TAC).
    _runs_csv(first, [("arm", "bt-l2-pooled", 0, 0.5, 0.01), ("arm", "bt-l2=0.1", 0, 0.7, ""),
                      ("arm", "bt", 0, 0.1, "")])
    _runs_csv(second, [("arm", "bt-l2-pooled", 1, 0.8, 0.1), ("arm", "bt-l2=0.1", 1, 0.8, "")])
    script = [sys.executable, str(DOCS / "pooled.py"), "bt-l2-pooled", "--search", str(search)]
    p = subprocess.run(script + ["--runs", str(first), str(second)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "arm x=0: λ = 0.1 over 2 seeds' splits (margin 0.0100)" in p.stderr
    rows = [line.split(",") for line in p.stdout.splitlines()[1:]]
    assert [(r[2], r[4], r[5], r[7]) for r in rows] == [
        ("bt-l2-pooled2", "0", "0.7", "0.1"), ("bt-l2-pooled2", "1", "0.8", "0.1")]
    # Without seed 0's fixed-λ run, seed 0 is missing: listed, status 1.
    p = subprocess.run(script + ["--runs", str(second)], capture_output=True, text=True)
    assert p.returncode == 1 and "missing: arm seed 0 at λ = 0.1" in p.stderr
    # Two runs of one training that disagree are an error.
    bad = tmp_path / "c.csv"
    _runs_csv(bad, [("arm", "bt-l2=0.1", 1, 0.81, "")])
    p = subprocess.run(script + ["--runs", str(first), str(second), str(bad)], capture_output=True,
                       text=True)
    assert p.returncode != 0 and "disagree" in p.stderr


def test_joint_choice_picks_the_method_and_lambda_with_the_best_mean(tmp_path):
    search = tmp_path / "search.csv"
    _search_csv(search, [
        # linear: best 0.985 at 0.01; softplus: best 0.99 at 0.1 on the arm.
        ("arm", "bt-l2-pooled", 0, 0.01, 0.99), ("arm", "bt-l2-pooled", 0, 0.1, 0.97),
        ("arm", "bt-l2-pooled", 1, 0.01, 0.98), ("arm", "bt-l2-pooled", 1, 0.1, 0.97),
        ("arm", "bt-softplus-l2-pooled", 0, 0.01, 0.98), ("arm", "bt-softplus-l2-pooled", 0, 0.1, 0.99),
        ("arm", "bt-softplus-l2-pooled", 1, 0.01, 0.98), ("arm", "bt-softplus-l2-pooled", 1, 0.1, 0.99),
        # A tie on IDP: the first method listed wins.
        ("idp", "bt-l2-pooled", 0, 0.01, 1.0), ("idp", "bt-l2-pooled", 0, 0.1, 0.9),
        ("idp", "bt-softplus-l2-pooled", 0, 0.01, 1.0), ("idp", "bt-softplus-l2-pooled", 0, 0.1, 1.0),
        # Softplus scored seed 0 only on Reacher: the choice is on seed 0, where it wins,
        # although linear's seed 1 would have pulled linear's mean above it.
        ("reacher", "bt-l2-pooled", 0, 0.01, 0.90), ("reacher", "bt-l2-pooled", 0, 0.1, 0.80),
        ("reacher", "bt-l2-pooled", 1, 0.01, 1.0), ("reacher", "bt-l2-pooled", 1, 0.1, 1.0),
        ("reacher", "bt-softplus-l2-pooled", 0, 0.01, 0.93), ("reacher", "bt-softplus-l2-pooled", 0, 0.1, 0.7),
    ])
    runs = tmp_path / "runs.csv"
    _runs_csv(runs, [("arm", "bt-l2-pooled", 0, 0.5, 0.01), ("arm", "bt-l2-pooled", 1, 0.6, 0.01),
                     ("arm", "bt-softplus-l2-pooled", 0, 0.7, 0.1), ("arm", "bt-softplus-l2-pooled", 1, 0.8, 0.1),
                     ("idp", "bt-l2-pooled", 0, 0.9, 0.01), ("idp", "bt-softplus-l2-pooled", 0, 0.95, 0.01),
                     ("reacher", "bt-softplus-l2-pooled", 0, 0.6, 0.01)])
    script = [sys.executable, str(DOCS / "pooled.py"), "bt-l2-pooled", "bt-softplus-l2-pooled",
              "--search", str(search), "--runs", str(runs)]
    p = subprocess.run(script, capture_output=True, text=True)
    assert p.returncode != 0 and "needs --name" in p.stderr
    p = subprocess.run(script + ["--name", "bt-joint"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "arm x=0: bt-softplus-l2-pooled, λ = 0.1 over 2 seeds' splits (margin 0.0050)" in p.stderr
    assert "idp x=0: bt-l2-pooled, λ = 0.01 over 1 seeds' splits (margin 0.0000)" in p.stderr
    rows = [line.split(",") for line in p.stdout.splitlines()[1:]]
    assert [(r[1], r[2], r[4], r[5], r[7]) for r in rows] == [
        ("arm", "bt-joint", "0", "0.7", "0.1"), ("arm", "bt-joint", "1", "0.8", "0.1"),
        ("idp", "bt-joint", "0", "0.9", "0.01"), ("reacher", "bt-joint", "0", "0.6", "0.01")]
    assert "reacher x=0: bt-softplus-l2-pooled, λ = 0.01 over 1 seeds' splits (margin 0.0300)" in p.stderr


def test_pooled_joint_method_collects_its_runs_at_the_chosen_pair(tmp_path):
    search = tmp_path / "search.csv"
    head = "experiment,task,method,x,seed,setting,value,accuracy,output"
    # Seed 0 (one part) alone picks linear 0.01; with seed 1 (another part)
    # softplus 0.1 has the best mean.
    _csv(search, head, [f"baselines,arm,bt-joint,0,{s},l2,{v},{a},{o}" for s, o, v, a in [
        (0, "linear", 0.01, 0.99), (0, "linear", 0.1, 0.97), (0, "softplus", 0.01, 0.96), (0, "softplus", 0.1, 0.98),
        (1, "linear", 0.01, 0.95), (1, "linear", 0.1, 0.97), (1, "softplus", 0.01, 0.96), (1, "softplus", 0.1, 0.99),
    ]])
    runs = tmp_path / "runs.csv"
    _csv(runs, "experiment,task,method,x,seed,tac,eps,l2,seconds,cpu_seconds,output", [
        # Seed 0's part trained linear 0.01; its softplus 0.1 run is a fixed one.
        "baselines,arm,bt-joint,0,0,0.5,,0.01,1.0,1.0,linear",
        "baselines,arm,bt-softplus-l2=0.1,0,0,0.7,,,1.0,1.0,",
        # Seed 1's own part chose softplus 0.1; a linear fixed run is not it.
        "baselines,arm,bt-joint,0,1,0.8,,0.1,1.0,1.0,softplus",
        "baselines,arm,bt-l2=0.1,0,1,0.6,,,1.0,1.0,",
    ])
    script = [sys.executable, str(DOCS / "pooled.py"), "bt-joint", "--search", str(search), "--runs", str(runs)]
    p = subprocess.run(script, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "arm x=0: softplus output, λ = 0.1 over 2 seeds' splits (margin 0.0150)" in p.stderr
    rows = [line.split(",") for line in p.stdout.splitlines()[1:]]
    assert [(r[2], r[4], r[5], r[7], r[10]) for r in rows] == [
        ("bt-joint2", "0", "0.7", "0.1", "softplus"), ("bt-joint2", "1", "0.8", "0.1", "softplus")]
    # A joint method with others is refused: it makes its own joint choice.
    p = subprocess.run(script[:2] + ["bt-joint", "bt-l2-pooled"] + script[3:] + ["--name", "x"],
                       capture_output=True, text=True)
    assert p.returncode != 0 and "-joint method alone" in p.stderr


def test_confirmation_holm_adjustment():
    confirm = _load("confirm")
    # Sorted: 0.01 x 3, 0.03 x 2, 0.04 x 1 (raised to the running maximum).
    assert confirm.holm([0.01, 0.04, 0.03]) == [0.03, 0.06, 0.06]
    assert confirm.holm([0.9, 0.8]) == [1.0, 1.0]


def test_pair_weight_report_scores_each_weight_against_bradley_terry(tmp_path):
    pw = _load("pair_weight")
    runs = tmp_path / "runs"
    runs.mkdir()
    scores = {"rmse-bt-w0": 0.90, "rmse-bt-w0.25": 0.95, "rmse-bt-w1": 0.92, "rmse-bt-w4": 0.91, "bt": 0.93}
    assert [m for m, _ in pw.methods()] == list(scores)
    for name, score in scores.items():
        for seed in pw.SEEDS:
            rec = {"task": "arm", "method": name, "seed": seed, "score": score + 0.01 * seed, "seconds": 1.0}
            (runs / f"arm__{name}__seed{seed}.json").write_text(json.dumps(rec))
    # A task without every method is left out, not reported half.
    (runs / "other__bt__seed0.json").write_text(
        json.dumps({"task": "other", "method": "bt", "seed": 0, "score": 0.5, "seconds": 1.0}))
    p = subprocess.run([sys.executable, str(DOCS / "pair_weight.py"), "report", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    row = [l for l in p.stdout.splitlines() if l.startswith("| arm ")][0].split(" | ")
    assert row[-3:] == ["0.25", "+0.0200", f"{len(pw.SEEDS)} |"]
    assert "| other " not in p.stdout
    summary = (tmp_path / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("task,") and summary[1].startswith("arm,")


def test_confirmation_runs_the_smallest_tasks_first(tmp_path):
    confirm = _load("confirm")
    for name, size in [("big", 300), ("small", 10), ("mid", 100)]:
        (tmp_path / f"{name}_train.npz").write_bytes(b"x" * size)
        (tmp_path / f"{name}_test.npz").write_bytes(b"x")
    # A training file without its test file is not a task.
    (tmp_path / "orphan_train.npz").write_bytes(b"x")
    assert confirm.tasks(tmp_path) == ["small", "mid", "big"]
    assert confirm.tasks(tmp_path, "big,small") == ["big", "small"]
    try:
        confirm.tasks(tmp_path, "small,orphan")
    except SystemExit as e:
        assert "no task orphan" in str(e)
    else:
        raise AssertionError("an unknown task was accepted")


def test_confirmation_summarises_each_method_s_trainings(tmp_path):
    confirm = _load("confirm")
    runs = tmp_path / "runs.csv"
    head = ",".join(confirm.RUN_FIELDS)
    _csv(runs, head, [
        "t,default,0,9.0,8.0,5.0,0.01,softplus,100.0,2.0,1.0,0.9",
        "t,default,1,9.0,6.0,5.0,0.1,linear,-3.0,1.0,0.0,0.5",
        # A rerun of seed 1 replaces its first row.
        "t,default,1,9.0,4.0,5.0,0.1,linear,-5.0,1.0,0.0,0.7",
        "t,recipe,0,3.0,2.0,0.0,,,,,,",
    ])
    rows = {r["method"]: r for r in confirm.runs_summary(runs)}
    d = rows["default"]
    assert (d["trainings"], d["cpu_seconds_mean"], d["softplus_share"]) == (2, 6.0, 0.5)
    # Medians of mean/std: 50 and -5.
    assert d["mean_over_std_median"] == 22.5 and d["return_length_corr_mean"] == 0.8
    assert rows["recipe"]["mean_over_std_median"] == "" and rows["recipe"]["softplus_share"] == 0.0
    assert confirm.runs_summary(tmp_path / "none.csv") == []


def test_confirmation_markdown_gives_each_comparison_its_verdict():
    confirm = _load("confirm")
    summary = [{"task": "t", "method": "default", "seeds": 10, "tau_b_mean": 0.9, "tau_b_std": 0.01}]
    tests = [{"task": "t", "comparison": "default - bt", "mean_paired_diff": -0.01, "ci_low": -0.02,
              "ci_high": -0.001, "p": 0.01, "p_holm": 0.02},
             {"task": "t", "comparison": "default - rmse", "mean_paired_diff": 0.01, "ci_low": -0.01,
              "ci_high": 0.02, "p": 0.04, "p_holm": 0.08}]
    md = confirm.markdown(summary, tests, [])
    assert "1 of the protocol's 8 so far" in md
    assert "| t | default - bt | -0.0100 | [-0.0200, -0.0010] | 0.0100 | 0.0200 | behind |" in md
    assert "| t | default - rmse | +0.0100 | [-0.0100, +0.0200] | 0.0400 | 0.0800 | level at this power |" in md


def test_confirmation_runs_and_reports_end_to_end(tmp_path, r4_bin):
    # Two tiny tasks of the built-in arm, short trainings, two seeds: every
    # method trains, predicts each test trajectory and is summarised.
    data, out = tmp_path / "data", tmp_path / "out"
    data.mkdir()
    for name, n in [("a", 24), ("b", 32)]:
        for part, seed in [("train", 0), ("test", 1)]:
            subprocess.run([str(r4_bin), "gen", "--out", str(data / f"{name}_{part}.npz"), "--n", str(n),
                            "--seed", str(seed)], check=True, capture_output=True)
    script = [sys.executable, str(DOCS / "confirm.py")]
    common = ["--data", str(data), "--out", str(out), "--seeds", "2"]
    p = subprocess.run(script + ["run", "--r4", str(r4_bin), *common, "--train-args",
                                 "--steps 6 --batch 4 --hidden 4"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    confirm = _load("confirm")
    for task in ["a", "b"]:
        for method in confirm.METHODS:
            for seed in range(2):
                f = out / "predictions" / task / f"{method}_seed{seed}.csv"
                assert len(f.read_text().splitlines()) == 1 + (24 if task == "a" else 32), f
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * len(confirm.METHODS)
    assert all(float(r["cpu_seconds"]) >= 0 and r["std"] for r in rows)
    # A second run finds every file and trains nothing.
    p = subprocess.run(script + ["run", "--r4", str(r4_bin), *common], capture_output=True, text=True)
    assert p.returncode == 0 and "done" not in p.stdout
    p = subprocess.run(script + ["report", *common, "--bootstrap", "50"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    md = (out / "summary.md").read_text()
    assert "2 of the protocol's 8 so far" in md and "| b | default - bt |" in md


def test_confirmation_report_pairs_seeds_and_bootstraps_test_trajectories(tmp_path):
    import numpy as np

    confirm = _load("confirm")
    rng = np.random.default_rng(1)
    data, out = tmp_path / "data", tmp_path / "out"
    data.mkdir()
    truth = rng.normal(size=40)
    np.savez(data / "arm_test.npz", true_return=truth)
    seeds = 3
    preds = {}
    for method, noise in [("default", 0.1), ("bt", 3.0)]:
        d = out / "predictions" / "arm"
        d.mkdir(parents=True, exist_ok=True)
        for s in range(seeds):
            pred = preds[method, s] = truth + noise * rng.normal(size=truth.size)
            rows = "".join(f"{i},{float(v)!r}\n" for i, v in enumerate(pred))
            (d / f"{method}_seed{s}.csv").write_text("trajectory,predicted_return\n" + rows)
    # A method with a seed missing is not reported half.
    (out / "predictions" / "arm" / "rmse_seed0.csv").write_text("trajectory,predicted_return\n0,1.0\n")
    p = subprocess.run([sys.executable, str(DOCS / "confirm.py"), "report", "--data", str(data), "--out", str(out),
                        "--seeds", str(seeds), "--bootstrap", "200"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(out / "confirm_tests.csv") as f:
        tests = list(csv.DictReader(f))
    assert [t["comparison"] for t in tests] == ["default - bt"]
    # The paired difference is the mean over seeds of the per-seed tau-b gap.
    gaps = [confirm.tau_b(preds["default", s], truth) - confirm.tau_b(preds["bt", s], truth) for s in range(seeds)]
    t = tests[0]
    assert math.isclose(float(t["mean_paired_diff"]), round(float(np.mean(gaps)), 4))
    # A near-exact ranking against a noisy one: the interval excludes 0.
    assert 0 < float(t["ci_low"]) <= float(t["mean_paired_diff"]) <= float(t["ci_high"])
    assert float(t["p"]) == 1 / 200 and float(t["p_holm"]) == 1 / 200
    md = (out / "summary.md").read_text()
    assert "| arm | default - bt |" in md and "| ahead |" in md and "| arm | rmse |" not in md
