#!/usr/bin/env python3
"""Offline ratings → reward model → SAC on that reward, judged by the true
return (the R4 paper's offline policy experiment; the grid and its tests are
fixed in docs/policy-protocol.md).

For each learner and seed: train a reward model on the rated data with
`r4.train` and the learner's keywords (`common.METHODS`; the run's seed is the
reward model's seed), then train SAC (Stable-Baselines3 defaults) on
`r4.gym.LearnedReward(env, model)` — or on the task's own reward for `true`
— and evaluate the deterministic policy's *true* return every `--eval-every`
steps on `--eval-episodes` separate episodes, and at the budget on
`--final-episodes`.

Arms: `--arm sb3` (SB3 as it is: a time-limit truncation is bootstrapped
through) or `--arm authors` (truncation is termination, as the R4 authors'
SAC loop stores it: IRLL/R4 src/algos/sac.py, `done = terminated or
truncated` added to the buffer with no `TimeLimit.truncated`). `--standardize`
gives SAC `(r - mean) / std` with the learned reward's mean and std over the
rated data's steps; `--unit-rms` gives it `r / sqrt(mean(r²))` over the same
steps (sign and offset kept, root mean square 1).

Each (method, seed) is one CSV in OUT/runs and a JSON beside it (the reward
model's per-step statistics on the data, its search's choice, timings); a
finished run is kept and skipped, so the script resumes where it stopped.
Reward models are kept in `--models` (shared by the arms: the same learner,
data and seed give the same model bit for bit). `--jobs 2` runs two at a time
(one core each).

    python examples/policy/offline.py --env Reacher-v5 --data results/data/reacher.npz \\
        --seeds 0-9 --steps 50000 --out results/grid/reacher_offline --jobs 2
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import Optional

import numpy as np

from common import METHODS, SHARES, evaluate, one_thread, pending_jobs, run_csv, run_jobs, summarize, write_csv


def truncation_as_termination(env):
    """`env` with every time-limit truncation reported as a termination (so
    SAC does not bootstrap through it), as the R4 authors' loop stores it."""
    import gymnasium as gym

    class TruncationIsTermination(gym.Wrapper):
        def step(self, action):
            obs, r, term, trunc, info = self.env.step(action)
            return obs, r, bool(term or trunc), False, info

    return TruncationIsTermination(env)


def reward_model(data: Path, method: str, seed: int, models: Path, reward_steps: Optional[int]):
    """The learner's reward model for `seed` (trained once, then loaded from
    `models`) and what its training reported."""
    import r4

    path = models / f"{method}_seed{seed}.r4"
    info_path = path.with_suffix(".json")
    if path.exists() and info_path.exists():
        return r4.Model.load(path), json.loads(info_path.read_text())
    ds = r4.Dataset.load(data)
    kw = dict(METHODS[method])
    if reward_steps is not None:
        kw["steps"] = reward_steps
    t0 = time.time()
    trained = r4.train(ds, seed=seed, threads=1, progress=False, **kw)
    rep = trained.report
    info = {"r4_train_options": kw, "reward_seconds": round(time.time() - t0, 1),
            "reward_train_tau_b": rep["final"]["train"]["tau_b"]}
    choice = rep.get("l2_choice")
    if choice is not None:
        info["search"] = {k: choice[k] for k in ("chosen", "chosen_output", "skipped") if k in choice}
    models.mkdir(parents=True, exist_ok=True)
    trained.save(path)
    info_path.write_text(json.dumps(info))
    return trained.model, info


def step_rewards(model, data: Path) -> np.ndarray:
    """The model's reward on every step of the rated data, in order."""
    import r4

    arrays = r4.Dataset.load(data).to_arrays()
    lengths = np.asarray(arrays["lengths"])
    keep = np.arange(arrays["obs"].shape[1])[None, :] < lengths[:, None]
    return np.asarray(model.reward(arrays["obs"][keep], arrays["act"][keep]), np.float32)


def reward_scale(model, data: Path) -> dict:
    """The learned reward's per-step statistics on the rated data."""
    import r4

    lengths = np.asarray(r4.Dataset.load(data).to_arrays()["lengths"])
    r = step_rewards(model, data).astype(np.float64)
    per_traj = np.add.reduceat(r, np.concatenate([[0], np.cumsum(lengths)[:-1]]))
    mean, std = float(r.mean()), float(r.std())  # as r4.gym.step_reward_stats
    corr_len = float(np.corrcoef(per_traj, lengths)[0, 1]) if lengths.std() > 0 else None
    return {"step_mean": mean, "step_std": std, "fraction_positive": float((r > 0).mean()),
            "return_length_corr": corr_len}


def unit_rms_divisor(scale: dict) -> float:
    """`sqrt(mean(r²))` of the learned reward over the rated data's steps,
    from its per-step mean and population std (`reward_scale`): the divisor
    `--unit-rms` gives SAC's reward."""
    rms = float(np.hypot(scale["step_mean"], scale["step_std"]))
    if not (np.isfinite(rms) and rms > 0):
        raise SystemExit(f"--unit-rms: the reward's RMS on the rated steps is {rms}, not a positive number")
    return rms


def shared_run(method: str, seed: int, model, data: Path, out: Path, models: Path):
    """For a learner of `SHARES`: the finished run of the learner it shares
    with, with this learner's name (rows, that learner), when both rewards
    are bit for bit the same on every rated step; else None."""
    import r4

    other = SHARES.get(method)
    if other is None:
        return None
    other_csv, other_model = run_csv(out, other, seed), models / f"{other}_seed{seed}.r4"
    if not (other_csv.exists() and other_model.exists()):
        return None
    mine, theirs = step_rewards(model, data), step_rewards(r4.Model.load(other_model), data)
    if mine.shape != theirs.shape or mine.tobytes() != theirs.tobytes():
        return None
    with open(other_csv) as f:
        rows = [(method, *r[1:]) for r in csv.reader(f)][1:]
    return rows, other


def run_one(env_name: str, data: Path, method: str, seed: int, steps: int, eval_every: int,
            eval_episodes: int, out: Path, reward_steps: Optional[int] = None, arm: str = "sb3",
            standardize: bool = False, final_episodes: Optional[int] = None,
            models: Optional[Path] = None, unit_rms: bool = False) -> Path:
    """One run; returns its CSV."""
    path = run_csv(out, method, seed)
    if path.exists():
        return path
    if arm not in ("sb3", "authors"):
        raise SystemExit(f"unknown arm {arm}; arms: sb3, authors")
    if standardize and unit_rms:
        raise SystemExit("--standardize and --unit-rms are two scalings: give one")
    one_thread()
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    import r4
    from r4.gym import LearnedReward

    t0 = time.time()
    env = gym.make(env_name)
    meta = {"method": method, "seed": seed, "env": env_name, "data": str(data), "arm": arm,
            "standardize": standardize, "steps": steps, "r4_version": r4.__version__}
    if unit_rms:
        meta["unit_rms"] = True
    if METHODS[method] is not None:
        model, info = reward_model(data, method, seed, models or out / "models", reward_steps)
        meta.update(info)
        meta["reward_scale"] = reward_scale(model, data)
        shared = shared_run(method, seed, model, data, out, models or out / "models")
        if shared is not None:
            rows, other = shared
            write_csv(path, ["method", "seed", "step", "true_return", "episodes", "seconds"], rows)
            meta.update(shared_with=other, seconds=0.0)
            path.with_suffix(".json").write_text(json.dumps(meta, indent=1))
            print(f"{out.name} {method} seed {seed}: the same reward as {other}, its run shared", flush=True)
            return path
        if unit_rms:
            meta["reward_divisor"] = unit_rms_divisor(meta["reward_scale"])
            env = LearnedReward(env, model, standardize=(0.0, meta["reward_divisor"]))
        else:
            env = LearnedReward(env, model, standardize=r4.Dataset.load(data) if standardize else None)
    if arm == "authors":
        env = truncation_as_termination(env)
    final_episodes = final_episodes or eval_episodes
    rows = []

    class Eval(BaseCallback):
        def _on_step(self) -> bool:
            t = self.num_timesteps
            if t % eval_every == 0 or t == steps:
                n = final_episodes if t == steps else eval_episodes
                g = evaluate(self.model, env_name, n, seed)
                rows.append((method, seed, t, g, n, round(time.time() - t0, 1)))
                print(f"{out.name} {method} seed {seed} step {t}: true return {g:.2f}", flush=True)
            return True

    agent = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    rows.append((method, seed, 0, evaluate(agent, env_name, eval_episodes, seed), eval_episodes,
                 round(time.time() - t0, 1)))
    agent.learn(steps, callback=Eval())
    write_csv(path, ["method", "seed", "step", "true_return", "episodes", "seconds"], rows)
    meta["seconds"] = round(time.time() - t0, 1)
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Reacher-v5")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--methods", default="true,r4,default,bt,rbrl")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--steps", type=int, default=50000)
    ap.add_argument("--eval-every", type=int, default=2000)
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--final-episodes", type=int, default=50)
    ap.add_argument("--reward-steps", type=int, default=None,
                    help="r4.train's steps (default: r4.train's own)")
    ap.add_argument("--arm", choices=["sb3", "authors"], default="sb3")
    ap.add_argument("--standardize", action="store_true")
    ap.add_argument("--unit-rms", action="store_true",
                    help="divide the learned reward by its RMS on the rated steps")
    ap.add_argument("--models", type=Path, default=None, help="reward models (default OUT/models)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--run", nargs=2, metavar=("METHOD", "SEED"), help="one run (used by --jobs)")
    a = ap.parse_args()
    if a.run:
        run_one(a.env, a.data, a.run[0], int(a.run[1]), a.steps, a.eval_every, a.eval_episodes, a.out,
                a.reward_steps, a.arm, a.standardize, a.final_episodes, a.models, a.unit_rms)
        return
    common = ["--env", a.env, "--data", str(a.data), "--steps", str(a.steps), "--eval-every",
              str(a.eval_every), "--eval-episodes", str(a.eval_episodes), "--final-episodes",
              str(a.final_episodes), "--arm", a.arm, "--out", str(a.out)]
    if a.reward_steps is not None:
        common += ["--reward-steps", str(a.reward_steps)]
    if a.standardize:
        common.append("--standardize")
    if a.unit_rms:
        common.append("--unit-rms")
    if a.models is not None:
        common += ["--models", str(a.models)]
    jobs = pending_jobs(a.out, a.methods, a.seeds, common)
    run_jobs(Path(__file__), jobs, a.jobs)
    print(summarize(a.out, f"{a.env}: SAC on learned rewards (offline ratings)"))


if __name__ == "__main__":
    main()
