"""r4.gym on a real MuJoCo environment (Reacher-v5) and r4.sb3 on a real
Stable-Baselines3 replay buffer."""

from __future__ import annotations

import numpy as np
import pytest

import r4

import gymnasium as gym


@pytest.fixture(scope="module")
def reacher_rated():
    """A small model trained on random Reacher-v5 rollouts rated by their
    return (enough for the wrappers: any model does)."""
    env = gym.make("Reacher-v5")
    obs_l, act_l, ret = [], [], []
    rng = np.random.default_rng(0)
    for ep in range(24):
        o, _ = env.reset(seed=ep)
        os_, as_, g = [], [], 0.0
        for t in range(20):
            a = rng.uniform(-1, 1, size=2).astype(np.float32)
            os_.append(o)
            as_.append(a)
            o, r, term, trunc, _ = env.step(a)
            g += r
        obs_l.append(np.array(os_))
        act_l.append(np.array(as_))
        ret.append(g)
    env.close()
    ratings = (np.argsort(np.argsort(ret)) * 3 // len(ret)).astype(np.int64)
    ds = r4.from_trajectories(obs_l, act_l, ratings, true_return=np.array(ret))
    return r4.train(ds, steps=30, hidden=[16], ensemble=2, progress=False).model, ds


@pytest.fixture(scope="module")
def reacher_model(reacher_rated):
    return reacher_rated[0]


def test_learned_reward_wrapper(reacher_model):
    from r4.gym import LearnedReward
    env = LearnedReward(gym.make("Reacher-v5"), reacher_model, use_ensemble_std=True)
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.uniform(-1, 1, size=2).astype(np.float32)
        want = reacher_model.reward(np.asarray(obs, np.float32), a)
        mean, std = reacher_model.reward_ensemble(np.asarray(obs, np.float32), a)
        obs, r, term, trunc, info = env.step(a)
        assert r == float(want)
        assert info["reward_std"] == float(std)
        assert isinstance(info["env_reward"], float) and info["env_reward"] <= 0.0
        assert r != info["env_reward"]
        if term or trunc:
            obs, _ = env.reset()
    env.close()


def test_standardized_reward_has_unit_scale_on_the_rated_steps(reacher_rated):
    from r4.gym import LearnedReward, LearnedRewardVec, step_reward_stats
    reacher_model, ds = reacher_rated
    arrays = ds.to_arrays()
    steps = [(arrays["obs"][i, t], arrays["act"][i, t]) for i in range(len(ds))
             for t in range(int(arrays["lengths"][i]))]
    r = np.array([float(reacher_model.reward(o, a)) for o, a in steps])
    mean, std = step_reward_stats(reacher_model, ds)
    assert mean == pytest.approx(r.mean(), rel=1e-6) and std == pytest.approx(r.std(), rel=1e-6)
    env = LearnedReward(gym.make("Reacher-v5"), reacher_model, use_ensemble_std=True, standardize=ds)
    assert env.standardization == (mean, std)
    obs, _ = env.reset(seed=3)
    a = np.full(2, 0.3, np.float32)
    raw = float(reacher_model.reward(np.asarray(obs, np.float32), a))
    _, ens_std = reacher_model.reward_ensemble(np.asarray(obs, np.float32), a)
    _, got, _, _, info = env.step(a)
    assert got == pytest.approx((raw - mean) / std, rel=1e-12)
    assert info["reward_std"] == pytest.approx(float(ens_std) / std, rel=1e-12)
    env.close()
    venv = LearnedRewardVec(gym.vector.SyncVectorEnv([lambda: gym.make("Reacher-v5")] * 2), reacher_model,
                            standardize=(1.0, 2.0))
    obs, _ = venv.reset(seed=4)
    acts = np.full((2, 2), -0.2, np.float32)
    want = (reacher_model.reward(np.asarray(obs, np.float32), acts).astype(np.float64) - 1.0) / 2.0
    _, got, *_ = venv.step(acts)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    venv.close()
    for bad in [(0.0, 0.0), (0.0, float("nan")), "x", 3]:
        with pytest.raises((TypeError, ValueError)):
            LearnedReward(gym.make("Reacher-v5"), reacher_model, standardize=bad)


def test_wrappers_refuse_a_model_of_other_spaces(reacher_model):
    from r4.gym import LearnedReward, LearnedRewardVec
    with pytest.raises(r4.ModelError, match="observation space"):
        LearnedReward(gym.make("Pendulum-v1"), reacher_model)
    with pytest.raises(r4.ModelError, match="observation space"):
        LearnedRewardVec(gym.vector.SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * 2), reacher_model)
    # Right observations, wrong actions: InvertedPendulum's obs are 4 values, so build a
    # model that reads Reacher's 10 observations and 1 action instead.
    obs = [np.zeros((3, 10), np.float32) + i for i in range(6)]
    act = [np.zeros((3, 1), np.float32) + i for i in range(6)]
    one_act = r4.train(r4.from_trajectories(obs, act, [0, 0, 1, 1, 2, 2]), steps=3, hidden=[4],
                       ensemble=1, l2=0, progress=False).model
    with pytest.raises(r4.ModelError, match="action space"):
        LearnedReward(gym.make("Reacher-v5"), one_act)


def test_learned_reward_needs_reset(reacher_model):
    from r4.gym import LearnedReward
    env = LearnedReward(gym.make("Reacher-v5"), reacher_model)
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2, np.float32))
    env.close()


def test_vector_wrapper_batches_all_envs(reacher_model):
    from r4.gym import LearnedRewardVec
    venv = gym.vector.SyncVectorEnv([lambda: gym.make("Reacher-v5", max_episode_steps=7)] * 3)
    env = LearnedRewardVec(venv, reacher_model)
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(2)
    was_done = np.zeros(3, bool)
    resets = 0
    for _ in range(20):
        a = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        want = reacher_model.reward(np.asarray(obs, np.float32), a).astype(np.float64)
        want[was_done] = 0.0
        obs, r, term, trunc, info = env.step(a)
        np.testing.assert_array_equal(r, want)
        assert info["env_reward"].shape == (3,)
        resets += int(was_done.sum())
        was_done = np.logical_or(term, trunc)
    assert resets > 0  # the NEXT_STEP autoreset steps were exercised
    env.close()


def test_sb3_relabel_replay_buffer(reacher_model):
    from stable_baselines3 import SAC
    import r4.sb3

    env = gym.make("Reacher-v5")
    agent = SAC("MlpPolicy", env, learning_starts=1000, buffer_size=2000, seed=0, device="cpu")
    agent.learn(total_timesteps=120)
    buf = agent.replay_buffer
    n = buf.pos
    assert n == 120
    before_tail = buf.rewards[n:].copy()
    env_rewards = buf.rewards[:n].copy()
    count = r4.sb3.relabel(buf, reacher_model)
    assert count == n
    obs = buf.observations[:n].reshape(n, -1)
    act = buf.actions[:n].reshape(n, -1)  # Reacher's bounds are [-1, 1]: scaled = raw
    want = reacher_model.reward(obs, act)
    np.testing.assert_array_equal(buf.rewards[:n, 0], want)
    assert not np.array_equal(buf.rewards[:n], env_rewards)
    np.testing.assert_array_equal(buf.rewards[n:], before_tail)
    # A buffer that does not fit the model is refused and left unchanged.
    saved = buf.rewards.copy()
    buf.observations[3, 0, 2] = np.nan
    with pytest.raises(r4.DataError):
        r4.sb3.relabel(buf, reacher_model)
    np.testing.assert_array_equal(buf.rewards, saved)
    env.close()


def test_sb3_relabel_unscales_actions(reacher_model):
    from stable_baselines3.common.buffers import ReplayBuffer
    import r4.sb3

    space = gym.spaces.Box(low=-2.0, high=4.0, shape=(2,), dtype=np.float32)
    obs_space = gym.spaces.Box(-np.inf, np.inf, shape=(10,), dtype=np.float64)
    buf = ReplayBuffer(50, obs_space, space, device="cpu", n_envs=2)
    rng = np.random.default_rng(3)
    for _ in range(10):
        o = rng.normal(size=(2, 10))
        a = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)  # as SAC stores them
        buf.add(o, o, a, np.zeros(2), np.zeros(2), [{}, {}])
    assert r4.sb3.relabel(buf, reacher_model) == 20
    raw = -2.0 + 0.5 * (buf.actions[:10].reshape(20, 2).astype(np.float64) + 1.0) * 6.0
    want = reacher_model.reward(buf.observations[:10].reshape(20, 10), raw.astype(np.float32))
    np.testing.assert_array_equal(buf.rewards[:10].reshape(20), want)
    r4.sb3.relabel(buf, reacher_model, scaled_actions=False)
    want = reacher_model.reward(buf.observations[:10].reshape(20, 10), buf.actions[:10].reshape(20, 2))
    np.testing.assert_array_equal(buf.rewards[:10].reshape(20), want)


def test_sb3_vec_env_wrapper_keeps_the_true_return_for_logging(reacher_model):
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from r4.sb3 import LearnedRewardVecEnv

    inner = make_vec_env("Reacher-v5", n_envs=2, seed=0, env_kwargs={"max_episode_steps": 7})
    venv = LearnedRewardVecEnv(inner, reacher_model)
    assert isinstance(venv, VecEnvWrapper)
    obs = venv.reset()
    rng = np.random.default_rng(3)
    episodes = 0
    for _ in range(20):
        a = rng.uniform(-1, 1, size=(2, 2)).astype(np.float32)
        want = reacher_model.reward(np.asarray(obs, np.float32), a)
        obs, r, dones, infos = venv.step(a)
        np.testing.assert_array_equal(r, want)
        assert all(isinstance(i["env_reward"], float) for i in infos)
        # Monitor sits inside (make_vec_env): its episode return is the true one.
        for i in infos:
            if "episode" in i:
                episodes += 1
                assert i["episode"]["r"] < 0  # Reacher's own reward is never positive
    assert episodes >= 4
    # SB3 trains on it.
    SAC("MlpPolicy", venv, learning_starts=20, batch_size=16, seed=0, device="cpu").learn(60)
    with pytest.raises(r4.ModelError, match="observation space"):
        LearnedRewardVecEnv(make_vec_env("Pendulum-v1", n_envs=1), reacher_model)


def test_learned_reward_in_subprocesses(reacher_model):
    """SubprocVecEnv pickles each env's maker, the model with it."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from r4.gym import LearnedReward

    model = reacher_model
    venv = make_vec_env(lambda: LearnedReward(gym.make("Reacher-v5"), model), n_envs=2, seed=1,
                        vec_env_cls=SubprocVecEnv)
    try:
        obs = venv.reset()
        a = np.zeros((2, 2), np.float32)
        want = model.reward(np.asarray(obs, np.float32), a)
        _, r, _, infos = venv.step(a)
        np.testing.assert_allclose(r, want, rtol=0, atol=0)
        assert all("env_reward" in i for i in infos)
    finally:
        venv.close()


def test_reward_logger_records_learned_and_true_returns(reacher_model, tmp_path):
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import configure

    from r4.gym import LearnedReward
    from r4.sb3 import RewardLogger

    env = LearnedReward(gym.make("Reacher-v5", max_episode_steps=10), reacher_model, use_ensemble_std=True)
    agent = SAC("MlpPolicy", env, learning_starts=20, batch_size=16, seed=0, device="cpu")
    agent.set_logger(configure(str(tmp_path), ["csv"]))
    logger = RewardLogger()
    agent.learn(60, callback=logger, log_interval=1)
    import csv
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    keys = rows[-1].keys()
    assert {"r4/learned_return", "r4/true_return", "r4/reward_std"} <= set(keys)
    true = [float(r["r4/true_return"]) for r in rows if r.get("r4/true_return")]
    learned = [float(r["r4/learned_return"]) for r in rows if r.get("r4/learned_return")]
    assert true and learned and all(t <= 0 for t in true)  # Reacher's own reward is never positive
    assert learned != true
