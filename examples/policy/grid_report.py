#!/usr/bin/env python3
"""Every table and plot of docs/policy.md from the grid's committed CSVs
(docs/policy-protocol.md): per cell, the final return and the area under the
learning curve per learner (IQM with a stratified-bootstrap 95% interval,
mean ± 95% t-interval), the protocol's comparisons (paired t-tests by seed
where the reward data are shared, Welch otherwise, Holm within a table), the
learned rewards' per-step statistics, learning curves, and the verdict each
of the protocol's rules gives once the cells it reads are complete.

    python examples/policy/grid_report.py [GRID_DIR] [--out DIR]

GRID_DIR defaults to examples/policy/results/grid; the tables go to
DIR/report.md (default GRID_DIR) and the plots beside it. A cell with runs
missing is reported with the runs it has, and says how many it lacks.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

HERE = Path(__file__).resolve().parent

#: (cell, folder, title, budget, seeds, learners, test kind).
CELLS = [
    ("A", "reacher_offline", "Reacher-v5, offline ratings, SB3 loop", 50000, 10,
     ["true", "r4", "default", "bt", "rbrl"], "paired"),
    ("B", "reacher_offline_authors_loop", "Reacher-v5, offline ratings, authors' loop (truncation = termination)",
     50000, 10, ["true", "r4", "default"], "paired"),
    ("C", "idp_offline", "InvertedDoublePendulum-v5, offline ratings", 30000, 5,
     ["true", "r4", "default", "bt", "rbrl"], "paired"),
    ("D", "reacher_online", "Reacher-v5, online ratings (100 labels)", 20000, 10,
     ["true", "r4", "default", "rbrl"], "welch"),
    ("E", "reacher_offline_standardized", "Reacher-v5, offline ratings, standardised reward", 50000, 5,
     ["r4", "default"], "paired"),
    ("F", "reacher_offline_f", "Reacher-v5, fresh offline ratings: the revised default (linear output)",
     50000, 10, ["true", "default", "default-linear"], "paired"),
    ("G", "reacher_offline_f", "Reacher-v5, F's fresh offline ratings: rMSE with the search (linear output)",
     50000, 10, ["true", "default-linear", "rmse-linear"], "paired"),
    ("H", "idp_offline_unit_rms", "InvertedDoublePendulum-v5, offline ratings, reward divided by its RMS",
     30000, 5, ["default"], "paired"),
]

#: The protocol's comparisons per cell: (name, (folder, learner), (folder, learner)).
def comparisons(cell: str) -> List[Tuple[str, Tuple[str, str], Tuple[str, str]]]:
    own = {c[0]: c[1] for c in CELLS}
    f = own[cell]
    if cell in ("A", "C"):
        return ([(f"{m} − true", (f, m), (f, "true")) for m in ("r4", "default", "bt", "rbrl")]
                + [(f"default − {m}", (f, "default"), (f, m)) for m in ("r4", "bt", "rbrl")])
    if cell == "B":
        a = own["A"]
        return ([(f"{m} − true (authors' loop)", (f, m), (f, "true")) for m in ("r4", "default")]
                + [(f"{m}: authors' loop − SB3", (f, m), (a, m)) for m in ("true", "r4", "default")])
    if cell == "D":
        return ([(f"{m} − true", (f, m), (f, "true")) for m in ("r4", "default", "rbrl")]
                + [(f"{m} − rbrl", (f, m), (f, "rbrl")) for m in ("r4", "default")])
    if cell == "E":
        a = own["A"]
        return [(f"{m}: standardised − raw", (f, m), (a, m)) for m in ("r4", "default")]
    if cell == "F":
        return [("default-linear − default", (f, "default-linear"), (f, "default")),
                ("default-linear − true", (f, "default-linear"), (f, "true"))]
    if cell == "G":
        return [("rmse-linear − default-linear", (f, "rmse-linear"), (f, "default-linear")),
                ("rmse-linear − true", (f, "rmse-linear"), (f, "true"))]
    if cell == "H":
        c = own["C"]
        return [("default: unit RMS − unit std", (f, "default"), (c, "default")),
                ("default (unit RMS) − true", (f, "default"), (c, "true"))]
    raise ValueError(cell)


def read_cell(folder: Path, budget: int) -> Dict[str, Dict[int, Dict[int, float]]]:
    """{learner: {seed: {step: true_return}}} of the runs that reached the budget."""
    out: Dict[str, Dict[int, Dict[int, float]]] = {}
    for p in sorted((folder / "runs").glob("*.csv")):
        with open(p) as f:
            rows = list(csv.DictReader(f))
        curve = {int(r["step"]): float(r["true_return"]) for r in rows}
        if rows and max(curve) == budget:
            out.setdefault(rows[0]["method"], {})[int(rows[0]["seed"])] = curve
    return out


def auc(curve: Dict[int, float]) -> float:
    s = np.array(sorted(curve))
    y = np.array([curve[k] for k in s])
    return float(np.trapezoid(y, s) / (s[-1] - s[0]))


def endpoints(runs: Dict[int, Dict[int, float]], budget: int) -> Dict[str, Dict[int, float]]:
    return {"final": {s: c[budget] for s, c in runs.items()}, "auc": {s: auc(c) for s, c in runs.items()}}


def iqm(x: np.ndarray) -> float:
    from scipy import stats

    return float(stats.trim_mean(x, 0.25))


def iqm_ci(x: np.ndarray, reps: int = 10000, seed: int = 0) -> Tuple[float, float]:
    """95% percentile interval of the IQM over `reps` bootstrap resamples of
    the runs (one task: the stratified bootstrap has one stratum)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(x), size=(reps, len(x)))
    from scipy import stats

    vals = stats.trim_mean(x[idx], 0.25, axis=1)
    lo, hi = np.percentile(vals, [2.5, 97.5])
    return float(lo), float(hi)


def t_half(x: np.ndarray) -> float:
    from scipy import stats

    if len(x) < 2:
        return float("nan")
    return float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))


def test(kind: str, a: Dict[int, float], b: Dict[int, float]) -> Optional[dict]:
    """Paired t-test over the seeds both have, or Welch's over all runs."""
    from scipy import stats

    if kind == "paired":
        seeds = sorted(set(a) & set(b))
        if len(seeds) < 2:
            return None
        d = np.array([a[s] - b[s] for s in seeds])
        if np.all(d == d[0]):
            t, p = (0.0, 1.0) if d[0] == 0 else (np.inf * np.sign(d[0]), 0.0)
        else:
            t, p = stats.ttest_rel([a[s] for s in seeds], [b[s] for s in seeds])
        return {"n": len(seeds), "diff": float(d.mean()), "half": t_half(d), "t": float(t), "p": float(p)}
    x, y = np.array(list(a.values())), np.array(list(b.values()))
    if len(x) < 2 or len(y) < 2:
        return None
    t, p = stats.ttest_ind(x, y, equal_var=False)
    va, vb = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    dof = (va + vb) ** 2 / (va ** 2 / (len(x) - 1) + vb ** 2 / (len(y) - 1)) if va + vb > 0 else 1
    half = float(stats.t.ppf(0.975, dof) * np.sqrt(va + vb))
    return {"n": f"{len(x)}/{len(y)}", "diff": float(x.mean() - y.mean()), "half": half, "t": float(t),
            "p": float(p)}


def holm(ps: Sequence[Optional[float]]) -> List[Optional[float]]:
    """Holm-adjusted p-values (None stays None)."""
    idx = [i for i, p in enumerate(ps) if p is not None]
    order = sorted(idx, key=lambda i: ps[i])
    out: List[Optional[float]] = [None] * len(ps)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(order) - rank) * ps[i]))
        out[i] = running
    return out


def plot(folder: Path, title: str, runs: Dict[str, Dict[int, Dict[int, float]]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for m, seeds in sorted(runs.items()):
        steps = sorted(set.intersection(*(set(c) for c in seeds.values())))
        y = np.array([[c[s] for s in steps] for c in seeds.values()])
        mean = y.mean(axis=0)
        h = np.array([t_half(y[:, j]) for j in range(y.shape[1])]) if len(y) > 1 else np.zeros(len(steps))
        ax.plot(steps, mean, label=f"{m} (n={len(y)})")
        ax.fill_between(steps, mean - h, mean + h, alpha=0.15)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("true return (evaluation episodes)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def reward_stats_table(folder: Path, learners: Sequence[str]) -> List[str]:
    rows = []
    for p in sorted((folder / "runs").glob("*.json")):
        meta = json.loads(p.read_text())
        if meta.get("method") not in learners:
            continue
        sc = meta.get("reward_scale")
        if not sc:
            continue
        corr = sc["return_length_corr"]
        search = meta.get("search", {})
        rows.append(f"| {meta['method']} | {meta['seed']} | {sc['step_mean']:.3f} | {sc['step_std']:.3f} | "
                    f"{sc['fraction_positive']:.2f} | {'—' if corr is None else f'{corr:+.2f}'} | "
                    f"{search.get('chosen', '—')} | {search.get('chosen_output', '—')} | "
                    f"{meta.get('reward_train_tau_b', float('nan')):.3f} | {meta.get('reward_seconds', '—')} |")
    if not rows:
        return []
    return ["| learner | seed | step mean | step std | fraction > 0 | corr(return, length) | λ chosen | output | "
            "tau-b (train) | training s |", "|---|---|---|---|---|---|---|---|---|---|", *rows]


#: The online claim's margin: 5% of the span from a random policy (about −43)
#: to SAC on the true reward (about −4) (docs/policy-protocol.md).
ONLINE_MARGIN = -2.0


def _signed(r: Optional[dict], up: str, down: str, neither: str) -> Optional[str]:
    """`up`/`down` when the comparison is significant after Holm with that
    sign, `neither` when it is not; None without a comparison."""
    if r is None:
        return None
    if r["p_holm"] < 0.05:
        return up if r["diff"] > 0 else down
    return neither


def _fmt(r: dict) -> str:
    return f"{r['diff']:+.2f} ± {r['half']:.2f}, p (Holm) {r['p_holm']:.4f}, n {r['n']}"


def unshared_seeds(folder: Path, learner: str) -> int:
    """Runs of `learner` in `folder` that were trained, not shared with
    another learner's identical reward (`shared_with` in their JSON)."""
    n = 0
    for p in (folder / "runs").glob(f"{learner}_seed*.json"):
        if "shared_with" not in json.loads(p.read_text()):
            n += 1
    return n


def verdicts(grid: Path, summary: dict, done: Dict[str, Tuple[int, int]]) -> List[dict]:
    """The protocol's verdicts: one row per (claim, learner/arm, endpoint)
    with its rule's answer, or `pending` until the cells it reads are
    complete (`done`: cell -> (runs done, runs wanted))."""
    rows: List[dict] = []

    def pending(cells: Sequence[str]) -> Optional[str]:
        short = [f"{c} {done[c][0]}/{done[c][1]}" for c in cells if done[c][0] < done[c][1]]
        return f"pending (runs: {', '.join(short)})" if short else None

    def add(claim: str, cells: Sequence[str], cell: str, key: str, name: str, rule) -> None:
        wait = pending(cells)
        r = summary.get(cell, {}).get(key, {}).get(name)
        verdict = wait or (rule(r) if r is not None else "no comparison")
        rows.append({"claim": claim, "comparison": f"{name} ({'final return' if key == 'final' else 'AUC'})",
                     "verdict": verdict, "evidence": "" if r is None else _fmt(r)})

    paper = "Offline Reacher: SAC on the learned reward ends higher (final) and learns faster (AUC) than on the true reward"
    for m in ("r4", "default"):
        for cell, name, cells in (("A", f"{m} − true", ["A"]), ("B", f"{m} − true (authors' loop)", ["B"])):
            for key in ("final", "auc"):
                add(paper, cells, cell, key, name,
                    lambda r: _signed(r, "holds", "does not hold", "undecided at this power"))

    def online(r: dict) -> str:
        lo, hi = r["diff"] - r["half"], r["diff"] + r["half"]
        return "holds" if lo > ONLINE_MARGIN else "does not hold" if hi < ONLINE_MARGIN else "undecided at this power"

    add(f"Online Reacher: r4 matches or beats RbRL (95% interval of the difference above {ONLINE_MARGIN})",
        ["D"], "D", "final", "r4 − rbrl", online)
    add("Cell F: the revised default (linear output on one-length data) trains better policies", ["F"], "F",
        "final", "default-linear − default",
        lambda r: _signed(r, "holds", "does not hold", "undecided") +
        f" ({unshared_seeds(grid / 'reacher_offline_f', 'default-linear')} seeds with a reward of its own)")
    add("Cell G: rMSE with the search (linear output) trains policies no worse than the revised default",
        ["G"], "G", "final", "rmse-linear − default-linear",
        lambda r: "worse on policies" if r["p_holm"] < 0.05 and r["diff"] < 0 else "no worse")
    add("Cell H: dividing IDP's default reward by its RMS instead of its std", ["H", "C"], "H", "final",
        "default: unit RMS − unit std", lambda r: _signed(r, "helps", "hurts", "undecided"))
    return rows


def report(grid: Path, out: Path) -> str:
    out.mkdir(parents=True, exist_ok=True)
    data = {c[1]: read_cell(grid / c[1], c[3]) for c in CELLS}
    ends = {f: {m: endpoints(r, c[3]) for m, r in data[f].items()} for c in CELLS for f in [c[1]]}
    md = ["# Policy grid: tables", "", "Generated by `examples/policy/grid_report.py` from the run CSVs; "
          "the protocol is docs/policy-protocol.md.", ""]
    summary = {}
    progress: Dict[str, Tuple[int, int]] = {}
    for cell, folder, title, budget, seeds, learners, kind in CELLS:
        runs = data[folder]
        have = {m: min(seeds, len(runs.get(m, {}))) for m in learners}
        done, want = sum(have.values()), seeds * len(learners)
        progress[cell] = (done, want)
        md += [f"## Cell {cell}: {title}", "", f"Budget {budget:,} steps; runs done {done} of {want} "
               f"({', '.join(f'{m} {n}/{seeds}' for m, n in have.items())}).", ""]
        if done == 0:
            continue
        md += ["| learner | runs | final: IQM [95% CI] | final: mean ± 95% | AUC: IQM [95% CI] | AUC: mean ± 95% |",
               "|---|---|---|---|---|---|"]
        for m in learners:
            e = ends[folder].get(m)
            if not e:
                continue
            cells_md = []
            for key in ("final", "auc"):
                x = np.array(list(e[key].values()))
                lo, hi = iqm_ci(x) if len(x) > 1 else (float("nan"),) * 2
                cells_md += [f"{iqm(x):.2f} [{lo:.2f}, {hi:.2f}]", f"{x.mean():.2f} ± {t_half(x):.2f}"]
            md.append(f"| {m} | {len(e['final'])} | " + " | ".join(cells_md) + " |")
        md.append("")
        for key, label in (("final", "final return"), ("auc", "AUC")):
            comps = comparisons(cell)
            results = []
            for name, (fa, ma), (fb, mb) in comps:
                a, b = ends[fa].get(ma), ends[fb].get(mb)
                results.append(None if a is None or b is None else test(kind if fa == fb else "paired",
                                                                       a[key], b[key]))
            adj = holm([r["p"] if r else None for r in results])
            md += [f"Comparisons, {label} ({'paired by seed' if kind == 'paired' else 'Welch'}; "
                   f"Holm over {len(comps)}):", "",
                   "| comparison | n | difference ± 95% | t | p | p (Holm) |", "|---|---|---|---|---|---|"]
            for (name, *_), r, pa in zip(comps, results, adj):
                if r is None:
                    md.append(f"| {name} | — | — | — | — | — |")
                    continue
                md.append(f"| {name} | {r['n']} | {r['diff']:+.2f} ± {r['half']:.2f} | {r['t']:+.2f} | "
                          f"{r['p']:.4f} | {pa:.4f} |")
                summary.setdefault(cell, {}).setdefault(key, {})[name] = {**r, "p_holm": pa}
            md.append("")
        plot(grid / folder, f"Cell {cell}: {title}", {m: runs[m] for m in learners if m in runs},
             out / f"cell_{cell}.png")
        md += [f"![cell {cell}](cell_{cell}.png)", ""]
        stats_md = reward_stats_table(grid / folder, learners)
        if stats_md and cell in ("A", "C", "F", "G", "H"):
            md += ["Learned rewards on the rated data (per step):", "", *stats_md, ""]
    rows = verdicts(grid, summary, progress)
    md[4:4] = ["## Verdicts (the protocol's rules)", "",
               "Each rule answers only once every cell it reads has all its runs; until then it says what is "
               "missing.", "", "| claim | comparison | verdict | difference ± 95%, p (Holm), n |",
               "|---|---|---|---|",
               *[f"| {r['claim']} | {r['comparison']} | {r['verdict']} | {r['evidence'] or '—'} |" for r in rows],
               ""]
    summary["verdicts"] = rows
    (out / "report.md").write_text("\n".join(md))
    (out / "report.json").write_text(json.dumps(summary, indent=1))
    return "\n".join(md)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", nargs="?", type=Path, default=HERE / "results" / "grid")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    print(report(a.grid, a.out or a.grid))


if __name__ == "__main__":
    main()
