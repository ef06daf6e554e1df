#!/usr/bin/env python3
"""The reward models an offline sweep trained (OUT/models/*.r4), on their own
training data: mean per-step reward, share of positive steps, and the tau-b
of predicted against true returns. Writes OUT/reward_stats.md.

    python examples/policy/reward_stats.py results/idp_offline results/data/idp.npz
"""

import sys
from pathlib import Path

import numpy as np

import r4


def main() -> None:
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    out, data = Path(sys.argv[1]), Path(sys.argv[2])
    ds = r4.Dataset.load(data)
    a = ds.to_arrays()
    mask = np.arange(a["obs"].shape[1])[None, :] < a["lengths"][:, None]
    lines = ["| model | mean step reward | steps with reward > 0 | tau-b (train) |", "|---|---|---|---|"]
    for f in sorted((out / "models").glob("*.r4")):
        m = r4.Model.load(f)
        r = m.reward(a["obs"], a["act"], a["lengths"])[mask]
        g = m.returns(a["obs"], a["act"], a["lengths"])
        lines.append(f"| {f.stem} | {r.mean():.3f} | {(r > 0).mean():.2f} | "
                     f"{r4.metrics.tau_b(g, ds.true_return):.3f} |")
    text = "\n".join(lines)
    (out / "reward_stats.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
