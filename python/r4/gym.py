"""Gymnasium wrappers that replace an environment's reward with a learned one.

The reward of a step is ``model.reward(s_t, a_t)``: the observation *before*
the action and the action taken, as r4's datasets pair them. The
environment's own reward stays in ``info["env_reward"]``.

>>> import gymnasium as gym, r4                                # doctest: +SKIP
>>> from r4.gym import LearnedReward                          # doctest: +SKIP
>>> env = LearnedReward(gym.make("Reacher-v5"), r4.Model.load("reacher.r4"))  # doctest: +SKIP

Observations and actions must be numeric arrays (Box spaces, flattened in C
order); a Discrete action is one-hot encoded when the model takes as many
action values as the space has choices.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

import numpy as np

try:
    import gymnasium
except ImportError as e:  # pragma: no cover - exercised without gymnasium
    raise ImportError("r4.gym needs gymnasium: pip install gymnasium") from e

from . import _r4
from . import normalize as _normalize

__all__ = ["LearnedReward", "LearnedRewardVec", "step_reward_stats"]


def step_reward_stats(model: "_r4.Model", dataset: "_r4.Dataset") -> tuple:
    """The mean and population standard deviation of ``model``'s reward over
    every step of ``dataset`` (each trajectory's steps up to its length): the
    scale a learned reward has on the data it was rated on. These are what
    ``standardize=dataset`` in the wrappers subtracts and divides by.

    >>> import numpy as np, r4
    >>> rng = np.random.default_rng(0)
    >>> obs = [rng.normal(size=(5, 2)).astype(np.float32) for _ in range(6)]
    >>> ds = r4.from_trajectories(obs, None, [0, 0, 1, 1, 2, 2])
    >>> m = r4.train(ds, steps=5, hidden=[4], ensemble=1, l2=0, state_only=True, progress=False).model
    >>> mean, std = step_reward_stats(m, ds)
    >>> bool(std > 0)
    True
    """
    arrays = dataset.to_arrays()
    lengths = np.asarray(arrays["lengths"])
    keep = np.arange(arrays["obs"].shape[1])[None, :] < lengths[:, None]
    obs = np.asarray(arrays["obs"])[keep]
    act = None if model.info["state_only"] or dataset.act_dim == 0 else np.asarray(arrays["act"])[keep]
    r = np.asarray(model.reward(obs, act), dtype=np.float64)
    return float(r.mean()), float(r.std())


def _flat_size(space: Any) -> Optional[int]:
    """Values per step a Box (or one-hot Discrete) space gives the model."""
    if isinstance(space, gymnasium.spaces.Discrete):
        return int(space.n)
    shape = getattr(space, "shape", None)
    return None if shape is None else int(np.prod(shape))


def _check_spaces(model: "_r4.Model", obs_space: Any, act_space: Any, who: str) -> None:
    """Refuses, when the wrapper is built, a model whose input sizes are not
    the environment's (rather than at the first ``step()``)."""
    info = model.info
    d = _flat_size(obs_space)
    if d is not None and d != int(info["obs_dim"]):
        raise _r4.ModelError(
            f"{who}: the model reads {info['obs_dim']} observation values per step, "
            f"the environment's observation space {obs_space} has {d}"
        )
    if info["state_only"]:
        return
    a = _flat_size(act_space)
    # A Discrete action is one-hot (n values) or its index (one value).
    ok = (a, 1) if isinstance(act_space, gymnasium.spaces.Discrete) else (a,)
    if a is not None and int(info["act_dim"]) not in ok:
        raise _r4.ModelError(
            f"{who}: the model reads {info['act_dim']} action values per step, "
            f"the environment's action space {act_space} has {a}"
        )


def _standardizer(model: "_r4.Model", standardize: Any) -> Optional[tuple]:
    """``(mean, std)`` from a Dataset or a pair; None for None."""
    if standardize is None:
        return None
    if isinstance(standardize, _r4.Dataset):
        mean, std = step_reward_stats(model, standardize)
    else:
        try:
            mean, std = (float(v) for v in standardize)
        except (TypeError, ValueError):
            raise TypeError("standardize: a Dataset or a (mean, std) pair") from None
    if not (np.isfinite(mean) and np.isfinite(std) and std > 0):
        raise ValueError(f"standardize: the reward's std on the data is {std}, not a positive number")
    return mean, std


def _act_values(space: Any, action: Any, act_dim: int, batch: Optional[int]) -> Optional[np.ndarray]:
    """The action(s) as the float32 rows the model reads."""
    if act_dim == 0:
        return None
    discrete = isinstance(space, gymnasium.spaces.Discrete) or (
        batch is not None and isinstance(space, gymnasium.spaces.MultiDiscrete) and space.nvec.ndim == 1
    )
    if discrete and batch is None and int(space.n) == act_dim:
        out = np.zeros(act_dim, dtype=np.float32)
        out[int(action) - int(space.start)] = 1.0
        return out
    a = np.asarray(action)
    if batch is not None and discrete and a.ndim == 1:
        n = int(np.asarray(space.nvec)[0])
        if n == act_dim:
            out = np.zeros((batch, act_dim), dtype=np.float32)
            out[np.arange(batch), a.astype(np.int64)] = 1.0
            return out
    if batch is None:
        return a.reshape(-1)
    return a.reshape(batch, -1)


class LearnedReward(gymnasium.Wrapper):
    """A single environment whose reward is the model's.

    ``use_ensemble_std``: add ``info["reward_std"]``, the members'
    disagreement (an uncertainty for exploration bonuses or safety checks).

    ``standardize``: None (the default) gives the model's reward as it is; a
    Dataset (the rated data) or a ``(mean, std)`` pair gives
    ``(reward - mean) / std``, with the mean and std of the model's reward
    over the dataset's steps (``step_reward_stats``); ``info["reward_std"]``
    is scaled alike.

    ``normalize``: True keeps a running mean and variance of the rewards
    given and returns them normalised (``r4.normalize.RunningNorm``, as
    imitation's ``NormalizedRewardNet``); a ``RunningNorm`` uses that one (one
    loaded frozen for evaluation, say). ``self.norm`` holds it:
    ``self.norm.save(r4.normalize.stats_path("reward.r4"))`` keeps it beside
    the model. Not with ``standardize``.
    """

    def __init__(self, env: gymnasium.Env, model: "_r4.Model", *, use_ensemble_std: bool = False,
                 standardize: Any = None, normalize: Any = None):
        super().__init__(env)
        _check_spaces(model, env.observation_space, env.action_space, "LearnedReward")
        self.model = model
        self.standardization = _standardizer(model, standardize)
        self.norm = _normalize.make(normalize, self.standardization)
        info = model.info
        self._act_dim = 0 if info["state_only"] else int(info["act_dim"])
        self._std = use_ensemble_std
        self._obs: Optional[np.ndarray] = None

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = np.asarray(obs).reshape(-1)
        return obs, info

    def step(self, action: Any) -> Tuple[Any, Any, Any, Any, Dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("LearnedReward: call reset() before step()")
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        act = _act_values(self.env.action_space, action, self._act_dim, None)
        info = dict(info)
        info["env_reward"] = env_reward
        if self._std:
            mean, std = self.model.reward_ensemble(self._obs, act)
            reward, info["reward_std"] = float(mean), float(std)
        else:
            reward = float(self.model.reward(self._obs, act))
        if self.standardization is not None:
            mean, std = self.standardization
            reward = (reward - mean) / std
            if self._std:
                info["reward_std"] /= std
        if self.norm is not None:
            reward = self.norm(reward)
            if self._std:
                info["reward_std"] /= self.norm.std
        self._obs = np.asarray(obs).reshape(-1)
        return obs, reward, terminated, truncated, info


class LearnedRewardVec(gymnasium.vector.VectorWrapper):
    """A vector environment whose rewards are the model's, all sub-environments
    in one batch call per step.

    With Gymnasium's default ``NEXT_STEP`` autoreset, the step that resets a
    finished sub-environment has no transition; its reward is 0, as the
    environment's own is.

    ``standardize`` and ``normalize``: as for ``LearnedReward`` (the running
    statistics are updated with the rewards of real transitions only).
    """

    def __init__(self, env: gymnasium.vector.VectorEnv, model: "_r4.Model", *, standardize: Any = None,
                 normalize: Any = None):
        super().__init__(env)
        _check_spaces(model, env.single_observation_space, env.single_action_space, "LearnedRewardVec")
        self.model = model
        self.standardization = _standardizer(model, standardize)
        self.norm = _normalize.make(normalize, self.standardization)
        info = model.info
        self._act_dim = 0 if info["state_only"] else int(info["act_dim"])
        self._obs: Optional[np.ndarray] = None
        self._resetting = np.zeros(self.num_envs, dtype=bool)
        mode = env.metadata.get("autoreset_mode", None)
        self._next_step = mode is None or getattr(mode, "name", str(mode)).upper().endswith("NEXT_STEP")

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = np.asarray(obs).reshape(self.num_envs, -1)
        self._resetting[:] = False
        return obs, info

    def step(self, actions: Any) -> Tuple[Any, Any, Any, Any, Dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("LearnedRewardVec: call reset() before step()")
        obs, env_reward, terminated, truncated, info = self.env.step(actions)
        act = _act_values(self.env.single_action_space, actions, self._act_dim, self.num_envs)
        reward: np.ndarray = np.asarray(self.model.reward(self._obs, act), dtype=np.float64)
        if self.standardization is not None:
            mean, std = self.standardization
            reward = (reward - mean) / std
        if self.norm is not None:
            real = ~self._resetting if self._next_step else np.ones(self.num_envs, dtype=bool)
            if self.norm.update_stats:
                self.norm.update(reward[real])
            reward = (reward - self.norm.mean) / self.norm.std
        if self._next_step:
            reward[self._resetting] = 0.0
            self._resetting = np.logical_or(terminated, truncated)
        info = dict(info)
        info["env_reward"] = np.asarray(env_reward)
        self._obs = np.asarray(obs).reshape(self.num_envs, -1)
        return obs, reward, terminated, truncated, info
