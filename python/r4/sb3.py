"""Stable-Baselines3 helpers: learned rewards in replay buffers.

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

from typing import Any

import numpy as np

from . import _r4

__all__ = ["relabel"]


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
