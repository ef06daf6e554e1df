"""r4.interop against the real Minari and imitation, and r4.normalize.

Minari's dataset is written locally with its own writer
(``minari.create_dataset_from_buffers`` with ``EpisodeBuffer``s; its
``DataCollector`` needs jax, which the test environment does not carry).
imitation 1.0.1 pins Gymnasium 0.29 and SB3 2.2, older than the ones r4
supports; it is installed without its dependencies, and what r4 uses of it
(``imitation.data.types`` and ``RewardVecEnvWrapper``) runs against
Gymnasium 1.4 and SB3 2.9 here."""

import numpy as np
import pytest

import r4
import r4.interop
from r4.normalize import RunningNorm, stats_path

import gymnasium as gym


def pendulum_buffers(n=6, steps=20):
    from minari.data_collector import EpisodeBuffer

    env = gym.make("Pendulum-v1", max_episode_steps=steps)
    env.action_space.seed(0)
    out = []
    for ep in range(n):
        o, _ = env.reset(seed=ep)
        obs, acts, rews, terms, truncs = [o], [], [], [], []
        for _ in range(steps):
            a = env.action_space.sample()
            o, r, te, tr, _ = env.step(a)
            obs.append(o), acts.append(a), rews.append(r), terms.append(te), truncs.append(tr)
            if te or tr:
                break
        out.append(EpisodeBuffer(id=ep, seed=ep, observations=np.array(obs), actions=np.array(acts),
                                 rewards=np.array(rews), terminations=np.array(terms),
                                 truncations=np.array(truncs)))
    return env, out


@pytest.fixture()
def minari_dataset(tmp_path, monkeypatch):
    import minari
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    env, buffers = pendulum_buffers()
    with pytest.warns(UserWarning):
        return minari.create_dataset_from_buffers(dataset_id="r4test/pendulum-v0", buffer=buffers, env=env,
                                                  algorithm_name="random")


def test_from_minari_reads_the_rated_episodes(minari_dataset, tmp_path):
    ratings = {4: 2, 0: 0, 2: 1, 5: 1}
    ds = r4.interop.from_minari(minari_dataset, ratings)
    assert len(ds) == 4 and ds.obs_dim == 3 and ds.act_dim == 1 and ds.horizon == 20
    assert list(ds.ratings) == [0, 1, 2, 1]  # by episode id: 0, 2, 4, 5
    ep = next(minari_dataset.iterate_episodes(episode_indices=[2]))
    a = ds.to_arrays()
    np.testing.assert_array_equal(a["obs"][1], ep.observations[:20].astype(np.float32))
    np.testing.assert_array_equal(a["act"][1], ep.actions.astype(np.float32))
    assert a["true_return"][1] == pytest.approx(float(np.sum(ep.rewards)))
    # Ratings keyed by episode id, kept as CSV.
    p = tmp_path / "ratings.csv"
    r4.interop.save_ratings(p, ratings)
    assert r4.interop.load_ratings(p) == ratings
    again = r4.interop.from_minari(minari_dataset, p, keep_returns=False)
    np.testing.assert_array_equal(again.to_arrays()["obs"], a["obs"])
    assert again.true_return is None
    p.write_text("episode_id,rating\n1,0\n1,2\n")
    with pytest.raises(r4.DataError, match="twice"):
        r4.interop.load_ratings(p)
    with pytest.raises(r4.DataError, match="no ratings"):
        r4.interop.from_minari(minari_dataset, {})
    # It trains.
    model = r4.train(ds, steps=20, ensemble=1, l2=0.0).model
    assert np.isfinite(model.reward(a["obs"][0], a["act"][0])).all()


def small_model(ds):
    return r4.train(ds, steps=30, ensemble=2, l2=0.0, hidden=[8]).model


def test_imitation_trajectories_and_reward_fn(minari_dataset):
    import imitation.data.types as types
    ds = r4.interop.from_minari(minari_dataset, {i: i % 3 for i in range(6)})
    trajs = r4.interop.to_imitation(ds)
    assert len(trajs) == 6 and all(isinstance(t, types.TrajectoryWithRew) for t in trajs)
    assert trajs[0].obs.shape == (21, 3) and trajs[0].acts.shape == (20, 1) and trajs[0].terminal
    assert float(np.sum(trajs[0].rews)) == pytest.approx(float(ds.true_return[0]), rel=1e-5)
    back = r4.interop.from_imitation(trajs, list(ds.ratings))
    np.testing.assert_array_equal(back.to_arrays()["obs"], ds.to_arrays()["obs"])
    with pytest.raises(r4.DataError, match="ratings"):
        r4.interop.from_imitation(trajs, [0])
    # A reward that imitation's RewardVecEnvWrapper takes.
    from imitation.rewards.reward_wrapper import RewardVecEnvWrapper
    from stable_baselines3.common.vec_env import DummyVecEnv

    model = small_model(ds)
    fn = r4.interop.reward_fn(model)
    obs = ds.to_arrays()["obs"][0]
    act = ds.to_arrays()["act"][0]
    np.testing.assert_array_equal(fn(obs, act, obs, np.zeros(len(obs), bool)), model.reward(obs, act))
    venv = RewardVecEnvWrapper(DummyVecEnv([lambda: gym.make("Pendulum-v1", max_episode_steps=20)] * 2), fn)
    o = venv.reset()
    a = np.zeros((2, 1), np.float32)
    _, rew, _, infos = venv.step(a)
    np.testing.assert_allclose(rew, model.reward(o.astype(np.float32), a), rtol=1e-6)
    assert "original_env_rew" in infos[0]


def test_running_norm_matches_numpy_and_survives_a_save(tmp_path):
    rng = np.random.default_rng(0)
    xs = [rng.normal(3.0, 2.0, size=k) for k in (1, 7, 30, 2)]
    norm = RunningNorm()
    for x in xs:
        norm.update(x)
    allx = np.concatenate(xs)
    assert norm.count == allx.size
    assert norm.mean == pytest.approx(allx.mean(), rel=1e-12)
    assert norm.var == pytest.approx(allx.var(), rel=1e-12)
    p = stats_path(tmp_path / "reward.r4")
    assert p.name == "reward.r4.norm.json"
    norm.save(p)
    frozen = RunningNorm.load(p)
    assert not frozen.update_stats
    y = frozen(np.array([3.0, 5.0]))
    assert frozen.count == allx.size
    np.testing.assert_allclose(y, (np.array([3.0, 5.0]) - allx.mean()) / np.sqrt(allx.var() + 1e-8))
    with pytest.raises(ValueError, match="finite"):
        RunningNorm().update([np.nan])
    p.write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a reward normalisation"):
        RunningNorm.load(p)


def test_wrappers_normalize_the_learned_reward(minari_dataset):
    from r4.gym import LearnedReward

    ds = r4.interop.from_minari(minari_dataset, {i: i % 3 for i in range(6)})
    model = small_model(ds)
    env = LearnedReward(gym.make("Pendulum-v1", max_episode_steps=20), model, normalize=True)
    raw = LearnedReward(gym.make("Pendulum-v1", max_episode_steps=20), model)
    env.reset(seed=1)
    raw.reset(seed=1)
    got, want = [], []
    for _ in range(15):
        a = np.array([0.3], np.float32)
        got.append(env.step(a)[1])
        want.append(raw.step(a)[1])
    # The last reward is scaled by the statistics of all fifteen.
    w = np.array(want)
    assert got[-1] == pytest.approx((w[-1] - w.mean()) / np.sqrt(w.var() + 1e-8), rel=1e-9)
    assert env.norm.count == 15
    with pytest.raises(ValueError, match="not both"):
        LearnedReward(gym.make("Pendulum-v1"), model, normalize=True, standardize=(0.0, 1.0))
    # The SB3 wrapper too.
    from stable_baselines3.common.vec_env import DummyVecEnv
    from r4.sb3 import LearnedRewardVecEnv

    venv = LearnedRewardVecEnv(DummyVecEnv([lambda: gym.make("Pendulum-v1", max_episode_steps=20)] * 2), model,
                               normalize=True)
    venv.reset()
    for _ in range(3):
        venv.step(np.zeros((2, 1), np.float32))
    assert venv.norm.count == 6
