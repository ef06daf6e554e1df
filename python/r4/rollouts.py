"""Record rollouts a person can watch, in the layout ``r4 train`` and
``r4 studio`` read.

    import gymnasium as gym, r4
    env = gym.make("Reacher-v5", render_mode="rgb_array")
    rollouts = r4.collect(env, policy=None, n=20, horizon=50, seed=0)
    rollouts.save("rollouts.npz")       # r4 studio --data rollouts.npz

``policy`` is ``None`` (the env's random actions), a callable ``obs -> action``,
or anything with SB3's ``predict(obs, deterministic=...)`` (a trained
``stable_baselines3`` model).
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Optional

import numpy as np

if TYPE_CHECKING:
    from ._r4 import _Path

__all__ = ["Rollouts", "collect", "act_with"]


@dataclass
class Rollouts:
    """Trajectories in r4's padded layout: ``obs [N, H, D]`` and ``act [N, H, A]``
    float32 (rows past ``len[i]`` are zero), ``len [N]``, the env's own return
    ``true_return [N]`` (for evaluation, never shown to raters), and
    ``frames [N, H, h, w, 3]`` uint8 when rendered."""

    obs: np.ndarray
    act: np.ndarray
    len: np.ndarray
    true_return: np.ndarray
    frames: Optional[np.ndarray] = None
    rewards: list = field(default_factory=list, repr=False)

    def __len__(self) -> int:
        return int(self.len.shape[0])

    def arrays(self) -> dict:
        """The NPZ's arrays: ``obs``, ``act``, ``len``, ``true_return`` and
        ``frames`` when there are frames."""
        a = {"obs": self.obs, "act": self.act, "len": self.len.astype(np.int64),
             "true_return": self.true_return.astype(np.float64)}
        if self.frames is not None:
            a["frames"] = self.frames
        return a

    def save(self, path: _Path) -> None:
        """Writes ``path`` (``.npz``): what ``r4 studio --data`` shows and,
        with ratings, ``r4 train --data`` reads."""
        np.savez(path, **self.arrays())

    def to_bytes(self) -> bytes:
        """The ``.npz`` file's bytes (what a live studio's submit takes)."""
        buf = io.BytesIO()
        np.savez(buf, **self.arrays())
        return buf.getvalue()

    @staticmethod
    def from_windows(windows: list) -> "Rollouts":
        """Rollouts from ``(obs [T, D], act [T, A], true_return, frames [T, h, w, 3] or None)``
        tuples (windows of episodes, of any lengths up to the longest)."""
        if not windows:
            raise ValueError("no windows")
        h = max(len(w[0]) for w in windows)
        d, k = np.asarray(windows[0][0]).shape[1], np.asarray(windows[0][1]).shape[1]
        n = len(windows)
        obs = np.zeros((n, h, d), np.float32)
        act = np.zeros((n, h, k), np.float32)
        lens = np.zeros(n, np.int64)
        ret = np.zeros(n, np.float64)
        with_frames = all(w[3] is not None for w in windows)
        frames = None
        if with_frames:
            shape = np.asarray(windows[0][3]).shape[1:]
            frames = np.zeros((n, h) + tuple(shape), np.uint8)
        for i, (o, a, g, f) in enumerate(windows):
            t = len(o)
            obs[i, :t], act[i, :t], lens[i], ret[i] = o, a, t, g
            if frames is not None:
                frames[i, :t] = f
        return Rollouts(obs, act, lens, ret, frames)


def act_with(policy: Any, env: Any) -> Callable[[np.ndarray], np.ndarray]:
    """``policy`` as a function ``obs -> action``: ``None`` samples the env's
    action space, an object with ``predict`` (SB3) acts deterministically,
    anything else is called."""
    if policy is None:
        return lambda obs: env.action_space.sample()
    if hasattr(policy, "predict"):
        return lambda obs: policy.predict(obs, deterministic=True)[0]
    if callable(policy):
        return policy
    raise TypeError("policy must be None, a callable obs -> action, or have predict()")


def collect(env: Any, policy: Any = None, n: int = 10, horizon: Optional[int] = None,
            render: bool = True, seed: Optional[int] = None) -> Rollouts:
    """Runs ``n`` episodes of ``env`` (a Gymnasium env) with ``policy``, each up to
    ``horizon`` steps (default: until it ends), and records them. With ``render``
    and an env made with ``render_mode="rgb_array"``, every step's frame is kept
    (the frame before the step's action, so frame ``t`` shows ``obs[t]``).
    ``seed`` seeds the first reset and the action space; later resets continue
    from it. Episodes that end early are shorter (``len``)."""
    if n < 1:
        raise ValueError(f"n must be at least 1, not {n}")
    if horizon is not None and horizon < 1:
        raise ValueError(f"horizon must be at least 1, not {horizon}")
    if render and getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("render=True needs an env made with render_mode=\"rgb_array\" "
                         "(or pass render=False)")
    act = act_with(policy, env)
    if seed is not None:
        env.action_space.seed(seed)
    episodes = []
    for e in range(n):
        obs, _ = env.reset(seed=seed if (seed is not None and e == 0) else None)
        o_l, a_l, f_l, total = [], [], [], 0.0
        t = 0
        while horizon is None or t < horizon:
            if render:
                f_l.append(np.asarray(env.render(), np.uint8))
            a = np.asarray(act(obs), np.float32).reshape(-1)
            o_l.append(np.asarray(obs, np.float32).reshape(-1))
            a_l.append(a)
            obs, r, term, trunc, _ = env.step(a)
            total += float(r)
            t += 1
            if term or trunc:
                break
        episodes.append((np.stack(o_l), np.stack(a_l), total, np.stack(f_l) if render else None))
    return Rollouts.from_windows(episodes)
