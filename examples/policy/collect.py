#!/usr/bin/env python3
"""Offline data for the policy experiments: rollouts of varied quality, rated
by thresholds on their true return.

A SAC agent is trained on the task's own reward for `--sac-steps`; snapshots
of its policy at `--snapshots` evenly spaced stages (the first one untrained)
are rolled out with Gaussian action noise of several sizes, which gives
trajectories from random to expert. The pool's returns are cut into
`--classes` equally filled classes (the thresholds are quantiles of the pool)
and `--per-class` trajectories are drawn from each. The file has r4's NPZ
layout (obs, act, len, rating, true_return, thresholds).

    python examples/policy/collect.py --env Reacher-v5 --out results/data/reacher.npz
"""

from __future__ import annotations

import argparse
import copy
import time
from pathlib import Path

import numpy as np

from common import one_thread


def rollouts(policy_fn, env_name: str, episodes: int, noise: float, horizon: int, seed: int, rng):
    import gymnasium as gym

    env = gym.make(env_name) if horizon is None else gym.make(env_name, max_episode_steps=horizon)
    low, high = env.action_space.low, env.action_space.high
    out = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        os_, as_, g, done = [], [], 0.0, False
        while not done:
            a = policy_fn(obs)
            a = np.clip(a + noise * (high - low) / 2 * rng.normal(size=a.shape), low, high).astype(np.float32)
            os_.append(np.asarray(obs, np.float32))
            as_.append(a)
            obs, r, term, trunc, _ = env.step(a)
            g += float(r)
            done = term or trunc
        out.append((np.array(os_), np.array(as_), g))
    env.close()
    return out


def sac_pool(env_name: str, sac_steps: int, snapshots: int, noises, episodes: int, horizon, seed: int, rng,
             start_seed: int = 0):
    """Trains SAC on the task's reward for `sac_steps`, keeps `snapshots`
    evenly spaced policies (the first untrained) and rolls each out
    `episodes` times at every action-noise level (episode starts seeded from
    `start_seed` on): a list of (obs, act, return) from random to expert."""
    import gymnasium as gym
    from stable_baselines3 import SAC

    t0 = time.time()
    env = gym.make(env_name)
    agent = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    snaps = [copy.deepcopy(agent.policy.state_dict())]
    per = sac_steps // (snapshots - 1)
    for _ in range(snapshots - 1):
        agent.learn(per, reset_num_timesteps=False)
        snaps.append(copy.deepcopy(agent.policy.state_dict()))
    print(f"SAC {sac_steps} steps in {time.time() - t0:.0f} s", flush=True)
    pool = []
    for i, sd in enumerate(snaps):
        agent.policy.load_state_dict(sd)
        fn = lambda o: agent.predict(o, deterministic=True)[0]
        for j, nz in enumerate(noises):
            pool += rollouts(fn, env_name, episodes, nz, horizon, start_seed + 10_000 * (i + 1) + 100 * j, rng)
    return pool


def save_npz(path: Path, pool, pick, ratings, thresholds) -> None:
    """Writes the trajectories `pick` of `pool` in r4's NPZ layout (zero
    padded to the longest)."""
    h = max(len(pool[i][0]) for i in pick)
    n = len(pick)
    d, k = pool[0][0].shape[1], pool[0][1].shape[1]
    obs = np.zeros((n, h, d), np.float32)
    act = np.zeros((n, h, k), np.float32)
    lens = np.zeros(n, np.int64)
    for r, i in enumerate(pick):
        o, ac, _ = pool[i]
        obs[r, : len(o)], act[r, : len(o)], lens[r] = o, ac, len(o)
    returns = np.array([pool[i][2] for i in pick])
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, obs=obs, act=act, len=lens, rating=np.asarray(ratings)[pick].astype(np.int64),
                        true_return=returns, thresholds=np.asarray(thresholds, np.float64))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Reacher-v5")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--sac-steps", type=int, default=15000)
    ap.add_argument("--snapshots", type=int, default=6)
    ap.add_argument("--noise", default="0,0.2,0.5,1.0", help="action noise std, as fractions of the half range")
    ap.add_argument("--episodes", type=int, default=25, help="per snapshot and noise level")
    ap.add_argument("--horizon", type=int, default=None,
                    help="episode step limit of the rollouts (default: the task's own)")
    ap.add_argument("--classes", type=int, default=4)
    ap.add_argument("--per-class", type=int, default=75)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--start-seed", type=int, default=0,
                    help="added to every rollout's reset seed: a file with other starting states")
    a = ap.parse_args()
    if a.out.exists():
        print(f"{a.out} exists: kept")
        return
    one_thread()
    t0 = time.time()
    rng = np.random.default_rng(a.seed)
    noises = [float(x) for x in a.noise.split(",")]
    pool = sac_pool(a.env, a.sac_steps, a.snapshots, noises, a.episodes, a.horizon, a.seed, rng,
                    start_seed=a.start_seed)
    returns = np.array([g for _, _, g in pool])
    thresholds = np.quantile(returns, np.arange(1, a.classes) / a.classes)
    ratings = np.searchsorted(thresholds, returns, side="right")
    pick = []
    for c in range(a.classes):
        idx = np.flatnonzero(ratings == c)
        if len(idx) < a.per_class:
            raise SystemExit(f"class {c} has {len(idx)} trajectories, fewer than --per-class {a.per_class}")
        pick += list(rng.choice(idx, a.per_class, replace=False))
    pick = np.array(sorted(pick))
    save_npz(a.out, pool, pick, ratings, thresholds)
    n, h = len(pick), max(len(pool[i][0]) for i in pick)
    print(f"wrote {a.out}: {n} trajectories (of a pool of {len(pool)}), horizon {h}, thresholds "
          f"{np.round(thresholds, 2).tolist()}, returns {returns[pick].min():.1f}..{returns[pick].max():.1f}, "
          f"{time.time() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
