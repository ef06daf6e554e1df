#!/usr/bin/env python3
"""Offline ratings → reward model → SAC on that reward, judged by the true
return (the R4 paper's offline policy experiment).

For each method and seed: train a reward model on the rated data with
`r4.train` (R4's rMSE, RbRL or Bradley–Terry, each with r4's default
settings but no L2 penalty, `l2=0`, as the committed results were made; the
seed varied), then train SAC (Stable-Baselines3 defaults) on
`r4.gym.LearnedReward(env, model)` — or on the task's own reward for
`true` — and evaluate the deterministic policy's *true* return every
`--eval-every` steps on `--eval-episodes` separate episodes.

Each (method, seed) is one CSV in OUT/runs; a finished run is kept and
skipped, so the script resumes where it stopped. `--jobs 2` runs two at a
time (one core each). At the end: OUT/learning_curves.png, OUT/summary.md
(final return and area under the curve, Welch's t-test against `true`).

    python examples/policy/offline.py --env Reacher-v5 --data results/data/reacher.npz \\
        --seeds 0-4 --steps 20000 --out results/reacher_offline --jobs 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from common import METHODS, evaluate, one_thread, pending_jobs, run_csv, run_jobs, summarize, write_csv


def run_one(env_name: str, data: Path, method: str, seed: int, steps: int, eval_every: int,
            eval_episodes: int, out: Path, reward_steps: int = 1500) -> Path:
    """One run; returns its CSV."""
    path = run_csv(out, method, seed)
    if path.exists():
        return path
    one_thread()
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    import r4
    from r4.gym import LearnedReward

    t0 = time.time()
    env = gym.make(env_name)
    meta = {"method": method, "seed": seed}
    if METHODS[method] is not None:
        ds = r4.Dataset.load(data)
        trained = r4.train(ds, loss=METHODS[method], l2=0, seed=seed, steps=reward_steps, threads=1,
                           progress=False)
        model = trained.model
        meta["reward_train_tau_b"] = trained.report["final"]["train"]["tau_b"]
        meta["reward_seconds"] = trained.report["train"]["seconds"]
        (out / "models").mkdir(parents=True, exist_ok=True)
        trained.save(out / "models" / f"{method}_seed{seed}.r4")
        env = LearnedReward(env, model)
    rows = []

    class Eval(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every == 0:
                g = evaluate(self.model, env_name, eval_episodes, seed)
                rows.append((method, seed, self.num_timesteps, g, round(time.time() - t0, 1)))
                print(f"{method} seed {seed} step {self.num_timesteps}: true return {g:.2f}", flush=True)
            return True

    agent = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    rows.append((method, seed, 0, evaluate(agent, env_name, eval_episodes, seed), round(time.time() - t0, 1)))
    agent.learn(steps, callback=Eval())
    write_csv(path, ["method", "seed", "step", "true_return", "seconds"], rows)
    meta["seconds"] = round(time.time() - t0, 1)
    path.with_suffix(".json").write_text(json.dumps(meta))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Reacher-v5")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--methods", default="true,r4,rbrl,bt")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--eval-every", type=int, default=2000)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--reward-steps", type=int, default=1500)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--run", nargs=2, metavar=("METHOD", "SEED"), help="one run (used by --jobs)")
    a = ap.parse_args()
    if a.run:
        run_one(a.env, a.data, a.run[0], int(a.run[1]), a.steps, a.eval_every, a.eval_episodes, a.out,
                a.reward_steps)
        return
    common = ["--env", a.env, "--data", str(a.data), "--steps", str(a.steps), "--eval-every",
              str(a.eval_every), "--eval-episodes", str(a.eval_episodes), "--reward-steps",
              str(a.reward_steps), "--out", str(a.out)]
    jobs = pending_jobs(a.out, a.methods, a.seeds, common)
    run_jobs(Path(__file__), jobs, a.jobs)
    print(summarize(a.out, f"{a.env}: SAC on learned rewards (offline ratings)"))


if __name__ == "__main__":
    main()
