"""The policy experiments' pieces in seconds: SAC on a learned reward through
r4.gym.LearnedReward, the replay-buffer relabel, and the scripts of
examples/policy at a few hundred steps."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import r4

POLICY = Path(__file__).resolve().parents[2] / "examples" / "policy"


@pytest.fixture(scope="module")
def reacher_data(tmp_path_factory):
    """Rated random Reacher-v5 rollouts as an NPZ file (r4's layout)."""
    env = gym.make("Reacher-v5")
    rng = np.random.default_rng(0)
    obs, act, ret = [], [], []
    for ep in range(16):
        o, _ = env.reset(seed=ep)
        os_, as_, g = [], [], 0.0
        for _ in range(50):
            a = rng.uniform(-1, 1, 2).astype(np.float32)
            os_.append(o)
            as_.append(a)
            o, r, *_ = env.step(a)
            g += r
        obs.append(np.array(os_))
        act.append(np.array(as_))
        ret.append(g)
    env.close()
    ratings = np.searchsorted(np.quantile(ret, [0.25, 0.5, 0.75]), ret, side="right")
    ds = r4.from_trajectories(obs, act, ratings, np.array(ret))
    path = tmp_path_factory.mktemp("policy") / "reacher.npz"
    ds.save(path)
    return path


def test_sac_sees_the_models_rewards(reacher_data):
    from stable_baselines3 import SAC
    import r4.sb3
    from r4.gym import LearnedReward

    model = r4.train(r4.Dataset.load(reacher_data), steps=30, hidden=[16], ensemble=2, progress=False).model
    env = LearnedReward(gym.make("Reacher-v5"), model)
    agent = SAC("MlpPolicy", env, learning_starts=100, batch_size=32, seed=0, device="cpu")
    agent.learn(total_timesteps=300)
    buf = agent.replay_buffer
    n = buf.pos
    obs, act = buf.observations[:n, 0], buf.actions[:n, 0]
    want = model.reward(obs, act)  # Reacher's actions span [-1, 1]: stored = taken
    np.testing.assert_array_equal(buf.rewards[:n, 0], want)
    # A new model's rewards, written by the relabel, are what the agent trains on next.
    other = r4.train(r4.Dataset.load(reacher_data), steps=10, hidden=[8], ensemble=1, seed=3,
                     progress=False).model
    r4.sb3.relabel(buf, other)
    np.testing.assert_array_equal(buf.rewards[:n, 0], other.reward(obs, act))
    batch = buf.sample(64)
    assert np.all(np.isin(batch.rewards.numpy().ravel(), buf.rewards[:n, 0]))
    agent.learn(total_timesteps=50, reset_num_timesteps=False)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_policy_scripts_run(reacher_data, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(POLICY))
    import offline
    import online

    out = tmp_path / "offline"
    p = offline.run_one("Reacher-v5", reacher_data, "r4", 0, steps=200, eval_every=100,
                        eval_episodes=1, out=out, reward_steps=20)
    rows = _rows(p)
    assert [int(r["step"]) for r in rows] == [0, 100, 200]
    assert all(np.isfinite(float(r["true_return"])) for r in rows)
    assert (out / "models" / "r4_seed0.r4").exists()
    # A finished run is kept, not redone.
    mtime = p.stat().st_mtime_ns
    offline.run_one("Reacher-v5", reacher_data, "r4", 0, 200, 100, 1, out, 20)
    assert p.stat().st_mtime_ns == mtime

    out = tmp_path / "online"
    p = online.run_one("Reacher-v5", "r4", 0, steps=400, budget=20, per_round=3, gaps=[150, 150],
                       window=50, bins=[-40.0, -25.0, -10.0], reward_steps=20, eval_every=200,
                       eval_episodes=1, out=out, learning_starts=50)
    rows = _rows(p)
    assert [int(r["step"]) for r in rows] == [0, 200, 400]
    assert int(rows[-1]["labels"]) == 6  # rounds at 150 (3 episodes exist) and 300
    # The same run again (deleted first) gives the same CSV but for timings.
    again = online.run_one("Reacher-v5", "r4", 0, 400, 20, 3, [150, 150], 50, [-40.0, -25.0, -10.0],
                           20, 200, 1, tmp_path / "online2", learning_starts=50)
    strip = lambda rs: [(r["step"], r["true_return"], r["labels"]) for r in rs]
    assert strip(_rows(again)) == strip(rows)
    sys.modules.pop("offline", None)
    sys.modules.pop("online", None)


def test_unit_rms_divides_the_reward_by_its_rms_on_the_rated_steps(reacher_data, tmp_path, monkeypatch):
    import json

    monkeypatch.syspath_prepend(str(POLICY))
    import offline
    from r4.gym import LearnedReward

    out = tmp_path / "rms"
    with pytest.raises(SystemExit, match="give one"):
        offline.run_one("Reacher-v5", reacher_data, "r4", 0, 200, 100, 1, out, 20,
                        standardize=True, unit_rms=True)
    p = offline.run_one("Reacher-v5", reacher_data, "r4", 0, 200, 100, 1, out, 20, unit_rms=True)
    meta = json.loads(p.with_suffix(".json").read_text())
    model = r4.Model.load(out / "models" / "r4_seed0.r4")
    r = offline.step_rewards(model, reacher_data).astype(np.float64)
    assert meta["unit_rms"] is True
    assert meta["reward_divisor"] == pytest.approx(np.sqrt(np.mean(r * r)), rel=1e-12)
    # What SAC is given: the model's reward over that divisor, sign kept.
    env = LearnedReward(gym.make("Reacher-v5"), model, standardize=(0.0, meta["reward_divisor"]))
    o, _ = env.reset(seed=0)
    a = np.full(2, 0.3, np.float32)
    _, got, *_ = env.step(a)
    want = float(model.reward(o[None].astype(np.float32), a[None])[0]) / meta["reward_divisor"]
    assert got == pytest.approx(want, rel=1e-6)
    sys.modules.pop("offline", None)


def test_a_learner_shares_the_run_of_one_with_the_same_reward(reacher_data, tmp_path, monkeypatch):
    """Cell F: `default-linear` takes `default`'s finished run of a seed when
    their rewards are bit for bit the same on every rated step, else none."""
    monkeypatch.syspath_prepend(str(POLICY))
    import offline

    ds = r4.Dataset.load(reacher_data)
    models, out = tmp_path / "models", tmp_path / "cell"
    models.mkdir()
    a = r4.train(ds, steps=10, hidden=[8], ensemble=1, l2=0.01, seed=1, progress=False)
    b = r4.train(ds, steps=10, hidden=[8], ensemble=1, l2=0.01, seed=2, progress=False)
    a.save(models / "default_seed0.r4")
    # No finished default run yet: nothing to share.
    assert offline.shared_run("default-linear", 0, a.model, reacher_data, out, models) is None
    offline.write_csv(offline.run_csv(out, "default", 0),
                      ["method", "seed", "step", "true_return", "episodes", "seconds"],
                      [("default", 0, 0, -40.0, 10, 1.0), ("default", 0, 200, -9.5, 50, 2.0)])
    rows, other = offline.shared_run("default-linear", 0, a.model, reacher_data, out, models)
    assert other == "default"
    assert [r[0] for r in rows] == ["default-linear"] * 2 and [r[2] for r in rows] == ["0", "200"]
    assert offline.shared_run("default-linear", 0, b.model, reacher_data, out, models) is None
    assert offline.shared_run("r4", 0, a.model, reacher_data, out, models) is None
    sys.modules.pop("offline", None)
