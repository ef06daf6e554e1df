"""Stable-Baselines3 helpers: learned rewards in replay buffers, and a
``VecEnv`` wrapper (``LearnedRewardVecEnv``) for SB3's vectorised envs.

>>> from stable_baselines3 import SAC                          # doctest: +SKIP
>>> import r4, r4.sb3                                          # doctest: +SKIP
>>> agent = SAC("MlpPolicy", env)                              # doctest: +SKIP
>>> r4.sb3.relabel(agent.replay_buffer, r4.Model.load("reward.r4"))  # doctest: +SKIP

No import of stable_baselines3 is needed: any object with SB3's
``ReplayBuffer`` layout (``observations`` ``[size, n_envs, *obs_shape]``,
``actions`` ``[size, n_envs, act_dim]``, ``rewards`` ``[size, n_envs]``,
``pos``, ``full``) works.
"""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from . import _r4

__all__ = ["LearnedRewardVecEnv", "RewardLogger", "relabel"]


def _unscale(actions: np.ndarray, space: Any) -> np.ndarray:
    low = np.asarray(getattr(space, "low", None), dtype=np.float64)
    high = np.asarray(getattr(space, "high", None), dtype=np.float64)
    if low.ndim == 0 or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        return actions
    low, high = low.reshape(-1), high.reshape(-1)
    return (low + 0.5 * (actions.astype(np.float64) + 1.0) * (high - low)).astype(np.float32)


def relabel(replay_buffer: Any, model: "_r4.Model", *, scaled_actions: bool = True) -> int:
    """Rewrites the rewards of every stored transition with ``model``'s, in
    place, in one batch call; returns the number of transitions.

    SB3's off-policy algorithms (SAC, TD3, DDPG) store Box actions rescaled
    to ``[-1, 1]``; with ``scaled_actions`` (the default) they are mapped back
    to the action space's bounds first, so the model sees the actions it was
    trained on. Pass ``scaled_actions=False`` for buffers filled with raw
    actions.

    Raises ``r4.DataError`` (nothing is changed) when the buffer's shapes do
    not fit the model or a stored value is not finite.
    """
    if isinstance(getattr(replay_buffer, "observations", None), dict):
        raise TypeError("r4.sb3.relabel: dict observation buffers are not supported")
    size = replay_buffer.buffer_size if replay_buffer.full else replay_buffer.pos
    rewards = replay_buffer.rewards
    if size == 0:
        return 0
    n_envs = rewards.shape[1] if rewards.ndim == 2 else 1
    obs = replay_buffer.observations[:size].reshape(size * n_envs, -1)
    info = model.info
    act = None
    if not info["state_only"]:
        act = replay_buffer.actions[:size].reshape(size * n_envs, -1)
        if scaled_actions:
            act = _unscale(act, getattr(replay_buffer, "action_space", None))
    r = model.reward(obs, act)
    rewards[:size] = r.reshape(rewards[:size].shape).astype(rewards.dtype, copy=False)
    return size * n_envs


def _learned_reward_vec_env() -> type:
    """Builds ``LearnedRewardVecEnv`` on SB3's ``VecEnvWrapper`` when it is
    first asked for (SB3 is imported only then)."""
    try:
        from stable_baselines3.common.vec_env import VecEnvWrapper
    except ImportError as e:  # pragma: no cover - exercised without SB3
        raise ImportError("r4.sb3.LearnedRewardVecEnv needs stable-baselines3") from e
    from . import normalize as _normalize
    from .gym import _act_values, _check_spaces, _standardizer

    class LearnedRewardVecEnv(VecEnvWrapper):
        """An SB3 ``VecEnv`` whose rewards are ``model``'s: ``r(s_t, a_t)``
        for every sub-environment in one batch call per step, the
        environment's own reward kept in ``info["env_reward"]`` (as
        imitation's ``RewardVecEnvWrapper`` does for its reward nets).
        ``standardize`` and ``normalize`` are as for ``r4.gym.LearnedReward``
        (``normalize=True``: a running normalisation, as imitation's
        ``NormalizedRewardNet``, in ``self.norm``); the model is checked
        against the spaces when the wrapper is built.

        Logging: SB3's ``ep_rew_mean`` comes from a ``Monitor`` (or
        ``VecMonitor``). Put ``Monitor`` *inside*, around each environment
        before it is vectorised (``make_vec_env`` does), and it logs the
        **true** return; a ``VecMonitor`` *outside* this wrapper would log
        the learned one.

        >>> from stable_baselines3.common.env_util import make_vec_env   # doctest: +SKIP
        >>> venv = LearnedRewardVecEnv(make_vec_env("Reacher-v5", n_envs=4), model)  # doctest: +SKIP
        """

        def __init__(self, venv: Any, model: "_r4.Model", *, standardize: Any = None,
                     normalize: Any = None) -> None:
            super().__init__(venv)
            _check_spaces(model, venv.observation_space, venv.action_space, "LearnedRewardVecEnv")
            self.model = model
            self.standardization = _standardizer(model, standardize)
            self.norm = _normalize.make(normalize, self.standardization)
            info = model.info
            self._act_dim = 0 if info["state_only"] else int(info["act_dim"])
            self._obs: Optional[np.ndarray] = None
            self._actions: Any = None

        def reset(self) -> Any:
            obs = self.venv.reset()
            self._obs = np.asarray(obs).reshape(self.num_envs, -1)
            return obs

        def step_async(self, actions: Any) -> None:
            self._actions = actions
            self.venv.step_async(actions)

        def step_wait(self) -> Tuple[Any, Any, Any, Any]:
            if self._obs is None:
                raise RuntimeError("LearnedRewardVecEnv: call reset() before step()")
            obs, env_reward, dones, infos = self.venv.step_wait()
            act = _act_values(self.action_space, self._actions, self._act_dim, self.num_envs)
            # SB3 resets a finished sub-environment inside its step; the
            # transition just taken started from the observation kept here.
            reward = self.model.reward(self._obs, act).astype(np.float32)
            if self.standardization is not None:
                mean, std = self.standardization
                reward = ((reward.astype(np.float64) - mean) / std).astype(np.float32)
            if self.norm is not None:
                reward = np.asarray(self.norm(reward), dtype=np.float32)
            for i, info in enumerate(infos):
                info["env_reward"] = float(env_reward[i])
            self._obs = np.asarray(obs).reshape(self.num_envs, -1)
            return obs, reward, dones, infos

    LearnedRewardVecEnv.__module__ = __name__
    return LearnedRewardVecEnv


def _reward_logger() -> type:
    """Builds ``RewardLogger`` on SB3's ``BaseCallback`` when first asked for."""
    try:
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError as e:  # pragma: no cover - exercised without SB3
        raise ImportError("r4.sb3.RewardLogger needs stable-baselines3") from e

    class RewardLogger(BaseCallback):
        """Logs, at the end of every rollout, to SB3's logger (so TensorBoard,
        CSV and W&B see them): ``r4/learned_return`` and ``r4/true_return``,
        the mean returns of the episodes finished since the last record
        (learned from the rewards the agent saw, true from
        ``info["env_reward"]``, which r4's wrappers keep), and
        ``r4/reward_std``, the mean ensemble disagreement per step when the
        wrapper reports it (``LearnedReward(..., use_ensemble_std=True)``).

        >>> agent.learn(50_000, callback=r4.sb3.RewardLogger())   # doctest: +SKIP
        """

        def __init__(self, verbose: int = 0) -> None:
            super().__init__(verbose)
            self._learned: Optional[np.ndarray] = None
            self._true: Optional[np.ndarray] = None
            self._done_learned: list = []
            self._done_true: list = []
            self._stds: list = []

        def _on_step(self) -> bool:
            rewards = np.asarray(self.locals.get("rewards"), dtype=np.float64).reshape(-1)
            infos = self.locals.get("infos") or []
            dones = np.asarray(self.locals.get("dones"), dtype=bool).reshape(-1)
            learned, true = self._learned, self._true
            if learned is None or true is None or len(learned) != len(rewards):
                learned = self._learned = np.zeros(len(rewards))
                true = self._true = np.zeros(len(rewards))
            learned += rewards
            for i, info in enumerate(infos):
                if "env_reward" in info:
                    true[i] += float(info["env_reward"])
                if "reward_std" in info:
                    self._stds.append(float(info["reward_std"]))
            for j in np.flatnonzero(dones):
                self._done_learned.append(learned[j])
                self._done_true.append(true[j])
                learned[j] = true[j] = 0.0
            return True

        def _on_rollout_end(self) -> None:
            if self._done_learned:
                self.logger.record("r4/learned_return", float(np.mean(self._done_learned)))
                self.logger.record("r4/true_return", float(np.mean(self._done_true)))
                self._done_learned.clear()
                self._done_true.clear()
            if self._stds:
                self.logger.record("r4/reward_std", float(np.mean(self._stds)))
                self._stds.clear()

    RewardLogger.__module__ = __name__
    return RewardLogger


def __getattr__(name: str) -> Any:
    makers = {"LearnedRewardVecEnv": _learned_reward_vec_env, "RewardLogger": _reward_logger}
    if name in makers:
        cls = makers[name]()
        globals()[name] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
