"""examples/policy/grid_report.py on a synthetic grid: the endpoints, the
protocol's tests, Holm's adjustment and the IQM interval."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

POLICY = Path(__file__).resolve().parents[2] / "examples" / "policy"


@pytest.fixture()
def grid_report(monkeypatch):
    monkeypatch.syspath_prepend(str(POLICY))
    import grid_report as g

    yield g
    sys.modules.pop("grid_report", None)


def _run(folder: Path, method: str, seed: int, curve):
    p = folder / "runs" / f"{method}_seed{seed}.csv"
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "seed", "step", "true_return", "episodes", "seconds"])
        for step, g in curve:
            w.writerow([method, seed, step, g, 10, 1.0])


def test_holm_and_tests(grid_report):
    g = grid_report
    adj = g.holm([0.01, 0.04, 0.03, None])
    assert adj[3] is None
    assert adj[:3] == pytest.approx([0.03, 0.06, 0.06])
    a = {0: 1.0, 1: 2.0, 2: 4.0}
    b = {0: 0.5, 1: 1.0, 2: 3.0, 3: 100.0}
    r = g.test("paired", a, b)
    assert r["n"] == 3 and r["diff"] == pytest.approx((0.5 + 1.0 + 1.0) / 3)
    from scipy import stats

    assert r["p"] == pytest.approx(stats.ttest_rel([1, 2, 4], [0.5, 1, 3]).pvalue)
    w = g.test("welch", a, b)
    assert w["p"] == pytest.approx(stats.ttest_ind([1, 2, 4], [0.5, 1, 3, 100], equal_var=False).pvalue)
    assert g.auc({0: 0.0, 10: 10.0, 20: 10.0}) == pytest.approx(7.5)
    x = np.array([1.0, 2.0, 3.0, 4.0, 100.0, -50.0, 5.0, 6.0])
    assert g.iqm(x) == pytest.approx(np.mean(np.sort(x)[2:6]))
    lo, hi = g.iqm_ci(x)
    assert lo <= g.iqm(x) <= hi and g.iqm_ci(x) == (lo, hi)


def test_report_from_csvs(grid_report, tmp_path):
    grid = tmp_path / "grid"
    rng = np.random.default_rng(0)
    for seed in range(4):
        for m, shift in (("true", 0.0), ("r4", -2.0), ("default", -1.0), ("bt", -1.5), ("rbrl", -3.0)):
            base = -10 + shift + rng.normal(0, 0.1)
            _run(grid / "reacher_offline", m, seed, [(0, -40.0), (25000, base - 3), (50000, base)])
    _run(grid / "reacher_offline", "true", 9, [(0, -40.0), (25000, -20.0)])  # unfinished: ignored
    text = grid_report.report(grid, tmp_path / "out")
    assert "Cell A" in text and "runs done 20 of 50" in text
    summary = json.loads((tmp_path / "out" / "report.json").read_text())
    r = summary["A"]["final"]["r4 − true"]
    assert r["n"] == 4 and r["diff"] == pytest.approx(-2.0, abs=0.3) and r["p_holm"] < 0.05
    assert (tmp_path / "out" / "cell_A.png").exists()
    assert summary["A"]["final"]["default − r4"]["diff"] > 0


def test_cell_f_and_the_output_split(grid_report, tmp_path, monkeypatch):
    """Cells F and G (one folder, two families of comparisons), and
    `output_effect.py`'s split of a cell's runs by the output each learner's
    search chose (a stratified rank test)."""
    grid = tmp_path / "grid"
    rng = np.random.default_rng(1)
    folder = grid / "reacher_offline_f"
    for seed in range(5):
        for m, shift in (("true", 0.0), ("default", -3.0), ("default-linear", -1.0),
                         ("rmse-linear", -0.5)):
            base = -6 + shift + rng.normal(0, 0.1)
            _run(folder, m, seed, [(0, -40.0), (50000, base)])
    md = grid_report.report(grid, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "report.json").read_text())
    f = summary["F"]["final"]
    assert f["default-linear − default"]["diff"] == pytest.approx(2.0, abs=0.3)
    assert f["default-linear − default"]["p_holm"] < 0.05
    # G pairs its own learner with F's runs, in its own Holm family of 2.
    g = summary["G"]["final"]
    assert set(g) == {"rmse-linear − default-linear", "rmse-linear − true"}
    assert g["rmse-linear − default-linear"]["diff"] == pytest.approx(0.5, abs=0.3)
    assert g["rmse-linear − default-linear"]["n"] == 5
    assert "runs done 15 of 30 (true 5/10, default 5/10, default-linear 5/10)" in md
    assert "runs done 15 of 30 (true 5/10, default-linear 5/10, rmse-linear 5/10)" in md
    assert (tmp_path / "out" / "cell_G.png").exists()
    # H pairs each seed's unit-RMS run with C's unit-std run and C's true run.
    for seed in range(4):
        for folder, m, g in (("idp_offline", "true", 9000.0), ("idp_offline", "default", 300.0),
                             ("idp_offline_unit_rms", "default", 6000.0)):
            _run(grid / folder, m, seed, [(0, 50.0), (30000, g + 10 * seed)])
    summary = json.loads((grid_report.report(grid, tmp_path / "out"), tmp_path / "out" / "report.json")[1]
                         .read_text())
    h = summary["H"]["final"]
    assert h["default: unit RMS − unit std"]["diff"] == pytest.approx(5700.0)
    assert h["default (unit RMS) − true"]["diff"] == pytest.approx(-3000.0)
    assert h["default: unit RMS − unit std"]["n"] == 4
    monkeypatch.syspath_prepend(str(POLICY))
    import output_effect as oe

    cell = grid / "reacher_offline"
    for seed in range(8):
        for m in ("default", "bt"):
            output = "softplus" if seed % 2 else "linear"
            g = (-9.0 if output == "softplus" else -6.0) + (0.5 if m == "bt" else 0.0) + 0.01 * seed
            _run(cell, m, seed, [(0, -40.0), (50000, g)])
            (cell / "runs" / f"{m}_seed{seed}.json").write_text(json.dumps(
                {"search": {"chosen": 0.01, "chosen_output": output},
                 "reward_scale": {"step_mean": 5.0 if output == "softplus" else -1.0}}))
    rows = oe.runs_by_output(cell, 50000)
    assert {r["output"] for r in rows["default"]} == {"linear", "softplus"}
    share, p, n = oe.stratified_permutation(rows, "final", reps=2000)
    assert (share, n) == (1.0, 2) and p < 0.01
    # Labels that say nothing: no effect.
    for rs in rows.values():
        for r in rs:
            r["final"] = 0.0
    share, p, _ = oe.stratified_permutation(rows, "final", reps=2000)
    assert share == 0.0 and p == 1.0
    text = oe.report(cell, 50000)
    assert "| default | softplus | 4 |" in text
    sys.modules.pop("output_effect", None)


def test_verdicts_follow_the_protocols_rules(grid_report, tmp_path):
    """Each rule answers only for complete cells, with the protocol's words."""
    grid = tmp_path / "grid"
    rng = np.random.default_rng(2)
    # Cell A complete: r4 ends 1 above true and learns faster; default ends level.
    for seed in range(10):
        for m, final, mid in (("true", -6.0, -20.0), ("r4", -5.0, -10.0), ("default", -6.0, -20.0),
                              ("bt", -6.5, -20.0), ("rbrl", -7.0, -20.0)):
            noise = rng.normal(0, 0.05) if m != "default" else rng.normal(0, 0.5)
            _run(grid / "reacher_offline", m, seed, [(0, -40.0), (25000, mid), (50000, final + noise)])
    # Cell D: r4 ends 5 below rbrl, far beyond the margin of 2.
    for seed in range(10):
        for m, final in (("true", -5.0), ("r4", -15.0), ("default", -10.0), ("rbrl", -10.0)):
            _run(grid / "reacher_online", m, seed, [(0, -40.0), (20000, final + rng.normal(0, 0.2))])
    grid_report.report(grid, tmp_path / "out")
    rows = json.loads((tmp_path / "out" / "report.json").read_text())["verdicts"]
    by = {(r["claim"][:7], r["comparison"]): r["verdict"] for r in rows}
    assert by[("Offline", "r4 − true (final return)")] == "holds"
    assert by[("Offline", "r4 − true (AUC)")] == "holds"
    assert by[("Offline", "default − true (final return)")] == "undecided at this power"
    assert by[("Offline", "r4 − true (authors' loop) (final return)")].startswith("pending (runs: B 0/30")
    assert by[("Online ", "r4 − rbrl (final return)")] == "does not hold"
    assert by[("Cell H:", "default: unit RMS − unit std (final return)")].startswith("pending")
    md = (tmp_path / "out" / "report.md").read_text()
    assert md.index("## Verdicts") < md.index("## Cell A")
