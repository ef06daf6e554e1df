"""r4: reward models learned from ordinal ratings of trajectories (R4).

Rate rollouts ("bad / ok / good"), train a reward model, and use it where the
policy learns::

    import numpy as np, r4
    data = r4.Dataset(obs, act, ratings, lengths)   # obs [N, H, D], act [N, H, A]
    trained = r4.train(data, steps=1500, ensemble=4, seed=0)
    trained.save("reward.r4")
    model = trained.model
    r = model.reward(obs_t, act_t)                  # one step: a float32 scalar
    rs = model.reward(obs_batch, act_batch)         # [N, D] -> [N]

The numbers come from the Rust crates unchanged: a reward here has the bits
``r4 relabel`` and the C ABI give for the same model and input.

Errors: :class:`DataError` (bad arrays or files), :class:`ModelError` (bad
model bytes), :class:`ConfigError` (bad settings) and :class:`CertifyError`
are ``ValueError`` subclasses; :class:`TrainError` (divergence, memory) is a
``RuntimeError``; a file that cannot be opened or written raises
:class:`FileError` (an ``OSError``), as :class:`MissingFileError` (also a
``FileNotFoundError``) or :class:`FilePermissionError` (also a
``PermissionError``) where that is why; all derive from :class:`Error`.
"""

from __future__ import annotations

import sys
import warnings
from typing import TYPE_CHECKING, Any, Callable, Optional

from . import _r4
from ._r4 import (
    CertifyError,
    ConfigError,
    DataError,
    Dataset,
    Error,
    FeedbackSchedule,
    FileError,
    FilePermissionError,
    MissingFileError,
    Model,
    ModelError,
    OnlineLearner,
    TrainedModel,
    TrainError,
    __version__,
    certify,
)

from . import metrics
from .rollouts import Rollouts, collect

if TYPE_CHECKING:  # for type checkers only: the keywords r4.train and r4.OnlineLearner take
    from typing_extensions import Unpack

    from ._r4 import OnlineOptions as OnlineOptions
    from ._r4 import TrainOptions as TrainOptions

__all__ = [
    "RewardWarning",
    "CertifyError",
    "ConfigError",
    "DataError",
    "Dataset",
    "Error",
    "FeedbackSchedule",
    "FileError",
    "FilePermissionError",
    "MissingFileError",
    "Model",
    "ModelError",
    "OnlineLearner",
    "TrainedModel",
    "TrainError",
    "__version__",
    "certify",
    "collect",
    "Rollouts",
    "from_trajectories",
    "metrics",
    "train",
]


class RewardWarning(UserWarning):
    """A learned reward that may train a policy to do something else than
    the task: mostly an offset per step, or returns that mostly follow
    episode length (``report["reward_stats"]`` has the figures)."""


def _plain_progress() -> Callable[[int, int, str], None]:
    """Progress as plain lines on stderr, one every 5% (as ``r4 train`` prints
    off a terminal), for when tqdm is not installed."""
    state = {"shown": -1}

    def callback(done: int, total: int, message: str) -> None:
        pct = 100 * done // max(total, 1)
        step = pct // 5
        if step > state["shown"]:
            state["shown"] = step
            extra = f" ({message})" if message else ""
            print(f"r4 train: {pct}% ({done}/{total} steps){extra}", file=sys.stderr, flush=True)

    return callback


def _tqdm_progress(bars: list) -> Optional[Callable[[int, int, str], None]]:
    """Progress as a tqdm bar, opened at the first call and appended to
    `bars` (for the caller to close); None when tqdm is not installed."""
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None

    def callback(done: int, total: int, message: str) -> None:
        if not bars:
            bars.append(tqdm(total=total, unit="step", desc="r4 train"))
        b = bars[0]
        b.update(done - b.n)
        if message:
            b.set_postfix_str(message, refresh=False)

    return callback


def train(
    dataset: Dataset,
    test: Optional[Dataset] = None,
    *,
    progress: Any = True,
    **options: Unpack[TrainOptions],
) -> TrainedModel:
    """Trains a reward model, as ``r4 train`` does, in this process.

    Every ``r4 train`` option is a keyword with the same default: ``loss``
    ("rmse-bt", the default: R4 plus Bradley–Terry; "rmse", the paper's;
    "rmse-logistic", "rmse-scaled", "rbrl", "rbrl-fixed" or "bt"),
    ``pair_weight`` (1: the weight of the pairwise term of "rmse-bt" and
    "rmse-logistic"), ``steps`` (1500), ``batch`` (64), ``lr`` (3e-4), ``lr_decay`` (False: a
    constant rate; True: a half cosine to 0), ``hidden`` ([100, 100]),
    ``linear`` (False: ``hidden=[]``), ``activation`` ("relu" or
    "leaky-relu"), ``output_activation`` ("linear", "tanh" or "softplus", a
    positive per-step reward, so that returns grow with length where steps
    score alike; White et al.'s
    RbRL network is ``loss="rbrl", hidden=[256, 256, 256],
    activation="leaky-relu", output_activation="tanh", ensemble=3``),
    ``l2`` (a fixed L2 penalty; ``l2=0, loss="rmse", ensemble=1`` is the
    paper's recipe), or when ``l2`` is not given a search for it:
    ``l2_choose`` ([0.01, 0.1], as ``--l2-choose``: each penalty trains on
    a class-stratified 80% of ``dataset`` and is scored by pairwise accuracy
    on the other 20%, the best trains the model on all of it, and
    ``report["l2_choice"]`` holds the scores, with ``["runner_up"]`` the
    next best candidate and the chosen one's ``lead`` over it, and
    ``report["search_seconds"]`` its time; on data too small for a
    validation split the default list trains with 0.01 and says so in
    ``report["l2_choice"]["skipped"]``, a given list raises ``DataError``),
    ``l2_splits`` (2, as ``--l2-splits``: each penalty is scored on this
    many splits, split i by seed ``seed + i``, and chosen on the mean),
    ``l2_budget`` (0.5, as ``--l2-budget``: each validation training's
    share of ``steps``), ``l2_margin`` (0, as ``--l2-margin``: leave the
    first candidate only when another's mean paired advantage over the
    splits exceeds this many standard errors; 0 takes the best mean),
    ``l2_keep`` (2, as ``--l2-keep``: successive halving, every candidate
    trains half of its validation steps and this many of the best train on
    to all of them; ``report["l2_choice"]["halving"]`` holds the first
    rung's scores; 0 trains every candidate all its steps),
    ``l2_members`` (1, as ``--l2-members``: the members of each validation
    training, so λ is chosen on single models and the ensemble trains with
    the choice), ``output_choose`` (["linear", "softplus"], as
    ``--output-choose``: the output activation is chosen jointly with λ,
    every output scored with every λ on the same splits, the earlier output
    and then the earlier λ winning ties; the report adds ``outputs``,
    ``chosen_output`` and ``validation_accuracy_by_output``; by default not
    searched on data whose trajectories all have one length, where the
    output stays linear (``report["l2_choice"]["outputs_dropped"]`` says
    why; giving ``output_choose`` scores it on any data); not searched
    when ``output_activation`` is given, or for ``linear=True``, which stays
    linear),
    ``soft_rank`` ("pav-l2", "pav-kl", "sinkhorn",
    "sinkhorn-zscore"), ``eps`` (1, 0.01 for "sinkhorn", 0.1 for
    "sinkhorn-zscore"), ``zscore``, ``per_class`` (1), ``within_class`` ("mid-rank" or
    "predicted"), ``gamma`` (1),
    ``state_only``, ``normalize`` (True; ``--no-normalize`` is
    ``normalize=False``), ``ensemble`` (4), ``bootstrap``, ``seed`` (0),
    ``threads`` (0: all cores), ``val_frac`` (0), ``eval_every`` (100),
    ``patience`` (None).

    The same settings, seed and thread count give the model ``r4 train``
    gives, bit for bit. ``test`` is evaluated for the report only.

    ``progress``: True shows a tqdm bar when tqdm is installed; False shows
    nothing; a callable is called as ``progress(done, total, message)``.
    Calls are made every few milliseconds while steps complete; each result
    of an ``l2_choose`` search (``"λ = 0.01: validation pairwise accuracy
    0.9120 after 750 steps"``, or why the search did not run) is passed in a call of its
    own, so none is skipped.
    Ctrl-C stops training within a few milliseconds and raises
    ``KeyboardInterrupt``.

    >>> import r4
    >>> data = r4.Dataset.load("ratings.npz")            # doctest: +SKIP
    >>> trained = r4.train(data, steps=500, seed=1)      # doctest: +SKIP
    >>> trained.report["final"]["train"]["tau_b"]        # doctest: +SKIP
    0.91
    """
    callback: Any = None
    bars: list = []
    if callable(progress):
        callback = progress
    elif progress:
        callback = _tqdm_progress(bars) or _plain_progress()
    try:
        trained = _r4.train(dataset, test, options, callback)
    finally:
        for b in bars:
            b.close()
    for w in trained.report.get("reward_stats", {}).get("warnings", []):
        warnings.warn(f"r4.train: {w}", RewardWarning, stacklevel=2)
    return trained


def from_trajectories(
    obs: list,
    act: Optional[list],
    ratings: Any,
    true_return: Any = None,
) -> Dataset:
    """A :class:`Dataset` from lists of per-trajectory arrays of any lengths:
    ``obs[i]`` of shape ``[T_i, D]``, ``act[i]`` ``[T_i, A]`` (``[T_i]``:
    one action value per step; or ``act`` None), one rating per trajectory.

    >>> import numpy as np, r4
    >>> obs = [np.zeros((3, 2)), np.ones((5, 2))]
    >>> act = [np.zeros((3, 1)), np.ones((5, 1))]
    >>> ds = r4.from_trajectories(obs, act, [0, 1])
    >>> len(ds), ds.horizon, ds.lengths.tolist()
    (2, 5, [3, 5])
    """
    import numpy as np

    if len(obs) == 0:
        raise DataError("no trajectories")
    if act is not None and len(act) != len(obs):
        raise DataError(f"{len(obs)} observation and {len(act)} action trajectories")
    lengths = []
    for i, o in enumerate(obs):
        o = np.asarray(o)
        if o.ndim != 2:
            raise DataError(f"obs[{i}] has shape {o.shape}; expected [T, D]")
        lengths.append(o.shape[0])
    h = max(lengths)
    d = np.asarray(obs[0]).shape[1]

    def pad(parts: list, width: int, name: str) -> np.ndarray:
        out = np.zeros((len(parts), h, width), dtype=np.float32)
        for i, p in enumerate(parts):
            p = np.asarray(p)
            if name == "act" and p.ndim == 1:
                p = p.reshape(-1, 1)  # one action value per step
            if p.ndim != 2 or p.shape != (lengths[i], width):
                raise DataError(
                    f"{name}[{i}] has shape {p.shape}; expected ({lengths[i]}, {width})"
                )
            if p.dtype.kind != "f":
                raise DataError(f"{name}[{i}] has dtype {p.dtype}; expected floats")
            out[i, : lengths[i]] = p
        return out

    o = pad(obs, d, "obs")
    a = None
    if act is not None:
        first = np.asarray(act[0])
        a = pad(act, first.shape[1] if first.ndim == 2 else 1, "act")
    return Dataset(o, a, ratings, np.asarray(lengths, dtype=np.int64), true_return)
