"""Datasets and rewards across Minari and imitation.

**Minari** (offline datasets): :func:`from_minari` makes an ``r4.Dataset`` of a
Minari dataset's episodes with ratings keyed by episode id, and
:func:`save_ratings` / :func:`load_ratings` keep such ratings as
``episode_id,rating`` CSV.

    import minari, r4.interop
    ds = minari.load_dataset("mujoco/reacher/expert-v0")
    data = r4.interop.from_minari(ds, ratings={0: 2, 1: 0, 5: 1})   # episode id -> class

**imitation** (``imitation.data.types``): :func:`to_imitation` gives the
``TrajectoryWithRew`` list of an ``r4.Dataset`` (or of ``r4.Rollouts``),
:func:`from_imitation` rates imitation trajectories into an ``r4.Dataset``,
and :func:`reward_fn` is a reward function with the signature imitation's
``RewardVecEnvWrapper`` takes (``(obs, acts, next_obs, dones) -> rewards``),
so r4 can stand where imitation's learned reward nets stand.

Neither library is a dependency of r4: each function imports its own when
called.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _r4

__all__ = ["from_minari", "save_ratings", "load_ratings", "to_imitation", "from_imitation", "reward_fn"]


def _episodes_to_dataset(obs: list, act: list, ratings: Sequence[int], returns: Optional[list],
                         rating_base: int = 0) -> "_r4.Dataset":
    n = len(obs)
    if n == 0:
        raise _r4.DataError("no episodes to rate")
    h = max(len(o) for o in obs)
    d = np.asarray(obs[0]).reshape(len(obs[0]), -1).shape[1]
    k = np.asarray(act[0]).reshape(len(act[0]), -1).shape[1]
    o_pad = np.zeros((n, h, d), np.float32)
    a_pad = np.zeros((n, h, k), np.float32)
    lens = np.zeros(n, np.int64)
    for i, (o, a) in enumerate(zip(obs, act)):
        o = np.asarray(o, np.float32).reshape(len(o), -1)
        a = np.asarray(a, np.float32).reshape(len(a), -1)
        if o.shape[1] != d or a.shape[1] != k or len(a) != len(o):
            raise _r4.DataError(f"episode {i}: shapes {o.shape} and {a.shape} differ from the first "
                                f"episode's ({d} observation and {k} action values a step)")
        o_pad[i, :len(o)], a_pad[i, :len(a)], lens[i] = o, a, len(o)
    ret = None if returns is None else np.asarray(returns, np.float64)
    return _r4.Dataset(o_pad, a_pad, np.asarray(ratings, np.int64), lens, ret, rating_base=rating_base)


def from_minari(dataset: Any, ratings: Union[Mapping[int, int], str, Path], rating_base: int = 0,
                keep_returns: bool = True) -> "_r4.Dataset":
    """The rated episodes of a Minari dataset as an ``r4.Dataset``.

    ``ratings`` maps Minari episode ids to classes (``0..K-1``, or from
    ``rating_base``), or is a CSV written by :func:`save_ratings`; only those
    episodes are read, in the order of their ids. Each episode's
    observations ``o_0 .. o_T`` and actions ``a_0 .. a_{T-1}`` become the
    steps ``(o_t, a_t)`` (the final observation has no action), and the sum
    of its rewards the evaluation-only ``true_return`` (``keep_returns``).
    Observations and actions must be flat boxes (dict spaces are refused)."""
    if not isinstance(ratings, Mapping):
        ratings = load_ratings(ratings)
    if not ratings:
        raise _r4.DataError("no ratings: rate some episodes first")
    ids = sorted(int(i) for i in ratings)
    obs, act, rets = [], [], []
    for ep in dataset.iterate_episodes(episode_indices=ids):
        o, a = ep.observations, ep.actions
        if isinstance(o, dict) or isinstance(a, dict):
            raise _r4.DataError(f"episode {ep.id}: dict observations or actions; flatten them first")
        o = np.asarray(o)
        t = len(np.asarray(a))
        obs.append(o[:t])
        act.append(np.asarray(a))
        rets.append(float(np.sum(ep.rewards)))
    return _episodes_to_dataset(obs, act, [ratings[i] for i in ids], rets if keep_returns else None,
                                rating_base)


def save_ratings(path: Union[str, Path], ratings: Mapping[int, int]) -> None:
    """Writes ``episode_id,rating`` CSV, sorted by id."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["episode_id", "rating"])
        for i in sorted(ratings):
            w.writerow([int(i), int(ratings[i])])


def load_ratings(path: Union[str, Path]) -> dict:
    """Reads what :func:`save_ratings` wrote; an id twice is refused."""
    out: dict = {}
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        if r.fieldnames is None or "episode_id" not in r.fieldnames or "rating" not in r.fieldnames:
            raise _r4.DataError(f"{path}: expected the columns episode_id,rating")
        for line, row in enumerate(r, start=2):
            try:
                i, c = int(row["episode_id"]), int(row["rating"])
            except (TypeError, ValueError):
                raise _r4.DataError(f"{path} line {line}: {row} is not two integers") from None
            if i in out:
                raise _r4.DataError(f"{path} line {line}: episode {i} is rated twice")
            out[i] = c
    return out


def to_imitation(data: Any, rewards: Optional[Sequence[np.ndarray]] = None) -> list:
    """imitation ``TrajectoryWithRew`` objects of an ``r4.Dataset`` or
    ``r4.Rollouts``: each trajectory's steps, with ``obs`` one longer than
    ``acts`` as imitation requires (the last observation repeated, r4 keeping
    none after the last action) and ``terminal=True``. ``rewards`` (one array
    per trajectory) default to the true return spread evenly over the steps
    when the data has one, else zeros."""
    from imitation.data.types import TrajectoryWithRew

    if isinstance(data, _r4.Dataset):
        a = data.to_arrays()
        obs, act, lens = a["obs"], a["act"], a["lengths"]
        ret = a.get("true_return")
    else:
        obs, act, lens, ret = data.obs, data.act, data.len, data.true_return
    out = []
    for i, t in enumerate(np.asarray(lens, np.int64)):
        o = np.concatenate([obs[i, :t], obs[i, t - 1:t]], axis=0).astype(np.float32)
        if rewards is not None:
            r = np.asarray(rewards[i], np.float32)
        elif ret is not None:
            r = np.full(t, float(ret[i]) / t, np.float32)
        else:
            r = np.zeros(t, np.float32)
        out.append(TrajectoryWithRew(obs=o, acts=np.asarray(act[i, :t], np.float32), infos=None,
                                     terminal=True, rews=r))
    return out


def from_imitation(trajectories: Sequence[Any], ratings: Sequence[int], rating_base: int = 0) -> "_r4.Dataset":
    """An ``r4.Dataset`` of imitation ``Trajectory`` (or ``TrajectoryWithRew``)
    objects, with one rating each: the steps ``(obs[t], acts[t])`` (the final
    observation has no action) and, for trajectories with rewards, their sum
    as ``true_return``."""
    if len(trajectories) != len(ratings):
        raise _r4.DataError(f"{len(trajectories)} trajectories but {len(ratings)} ratings")
    obs = [np.asarray(t.obs)[:len(t.acts)] for t in trajectories]
    act = [np.asarray(t.acts) for t in trajectories]
    with_rew = all(getattr(t, "rews", None) is not None for t in trajectories)
    rets = [float(np.sum(t.rews)) for t in trajectories] if with_rew else None
    return _episodes_to_dataset(obs, act, ratings, rets, rating_base)


def reward_fn(model: "_r4.Model", normalize: Any = None) -> Callable[..., np.ndarray]:
    """``model``'s reward as imitation's ``RewardFn``:
    ``fn(obs [N, D], acts [N, A], next_obs, dones) -> rewards [N]`` (float32;
    ``next_obs`` and ``dones`` are not used: r4's reward is ``r(s_t, a_t)``).
    Pass it to ``imitation.rewards.reward_wrapper.RewardVecEnvWrapper(venv,
    reward_fn(model))``. ``normalize`` as the wrappers take it."""
    from . import normalize as _normalize

    norm = _normalize.make(normalize, None)
    state_only = bool(model.info["state_only"])

    def fn(obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        o = np.asarray(obs).reshape(len(obs), -1)
        a = None if state_only else np.asarray(acts).reshape(len(acts), -1)
        r = model.reward(o, a)
        if norm is not None:
            r = np.asarray(norm(r), np.float32)
        return np.asarray(r, np.float32)

    fn.norm = norm  # type: ignore[attr-defined]
    return fn
