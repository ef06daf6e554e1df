"""A running normalisation of the learned reward, as imitation's
``NormalizedRewardNet`` and SB3's ``VecNormalize`` keep one.

The wrappers take ``normalize=True`` (a fresh :class:`RunningNorm`) or a
:class:`RunningNorm` (for example one saved beside the model and loaded
frozen for evaluation):

>>> import numpy as np
>>> from r4.normalize import RunningNorm
>>> norm = RunningNorm()
>>> out = norm(np.array([1.0, 2.0, 3.0]))      # the statistics include these
>>> round(norm.mean, 6), round(norm.var, 6), norm.count
(2.0, 0.666667, 3)
>>> np.round(out, 4).tolist()
[-1.2247, 0.0, 1.2247]

Statistics are float64 and updated with each batch before it is scaled
(Chan et al.'s parallel update of Welford's sums), so the first rewards are
scaled by what has been seen so far. ``save(path)`` writes them as JSON;
``RunningNorm.load(path)`` reads them back frozen (``update=False``) unless
asked otherwise.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Union

import numpy as np

__all__ = ["RunningNorm", "stats_path"]

FORMAT = "r4-reward-norm/1"


def stats_path(model_path: Union[str, Path]) -> Path:
    """Where the statistics of a model's normalisation are kept: beside it,
    ``reward.r4`` -> ``reward.r4.norm.json``."""
    return Path(str(model_path) + ".norm.json")


class RunningNorm:
    """Running mean and variance of rewards; ``norm(x)`` updates them with
    ``x`` (when ``update``) and returns ``(x - mean) / sqrt(var + eps)``."""

    def __init__(self, eps: float = 1e-8, update: bool = True):
        if not (eps > 0 and np.isfinite(eps)):
            raise ValueError(f"eps must be a positive number, not {eps}")
        self.eps = float(eps)
        self.update_stats = bool(update)
        self.count = 0
        self.mean = 0.0
        self._m2 = 0.0

    @property
    def var(self) -> float:
        """The population variance of the rewards seen (1 before any)."""
        return self._m2 / self.count if self.count else 1.0

    @property
    def std(self) -> float:
        """``sqrt(var + eps)``, what rewards are divided by."""
        return float(np.sqrt(self.var + self.eps))

    def update(self, x: Any) -> None:
        """Adds the rewards ``x`` to the statistics."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.size == 0:
            return
        if not np.all(np.isfinite(x)):
            raise ValueError("RunningNorm: rewards must be finite")
        n, m = x.size, float(x.mean())
        m2 = float(((x - m) ** 2).sum())
        total = self.count + n
        delta = m - self.mean
        self.mean += delta * n / total
        self._m2 += m2 + delta * delta * self.count * n / total
        self.count = total

    def __call__(self, x: Any) -> Any:
        """``x`` scaled (updating the statistics first when ``update_stats``);
        a float for a scalar, an array otherwise."""
        if self.update_stats:
            self.update(x)
        out = (np.asarray(x, dtype=np.float64) - self.mean) / self.std
        return float(out) if np.ndim(out) == 0 else out

    def state(self) -> dict:
        """The statistics as a JSON-ready dict."""
        return {"format": FORMAT, "count": self.count, "mean": self.mean, "m2": self._m2, "eps": self.eps}

    def save(self, path: Union[str, Path]) -> None:
        """Writes the statistics to ``path`` (JSON)."""
        Path(path).write_text(json.dumps(self.state(), indent=1))

    @classmethod
    def load(cls, path: Union[str, Path], update: bool = False) -> "RunningNorm":
        """The statistics saved at ``path``, frozen unless ``update``."""
        d = json.loads(Path(path).read_text())
        if d.get("format") != FORMAT:
            raise ValueError(f"{path}: not a reward normalisation ({d.get('format')!r})")
        norm = cls(eps=d["eps"], update=update)
        norm.count, norm.mean, norm._m2 = int(d["count"]), float(d["mean"]), float(d["m2"])
        if norm.count < 0 or norm._m2 < 0 or not np.isfinite(norm.mean):
            raise ValueError(f"{path}: damaged statistics")
        return norm

    def __repr__(self) -> str:
        return f"RunningNorm(count={self.count}, mean={self.mean:.6g}, std={self.std:.6g})"


def make(normalize: Any, standardization: Any) -> "RunningNorm | None":
    """The wrappers' ``normalize`` argument as a RunningNorm (or None)."""
    if normalize is None or normalize is False:
        return None
    if standardization is not None:
        raise ValueError("give standardize= or normalize=, not both")
    if normalize is True:
        return RunningNorm()
    if isinstance(normalize, RunningNorm):
        return normalize
    raise TypeError("normalize: True, False, None or an r4.normalize.RunningNorm")
