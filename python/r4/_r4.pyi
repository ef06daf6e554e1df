"""Type stubs of the native module r4._r4 (re-exported by the r4 package)."""

from os import PathLike
from typing import (
    Any,
    Callable,
    Dict,
    List,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    TypedDict,
    Union,
    final,
    type_check_only,
)

from typing_extensions import Unpack

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Floats = npt.ArrayLike
_Ints = npt.ArrayLike

__version__: str
@type_check_only
class _TrainKeys(TypedDict, total=False):
    # The training keywords (python/src/options.rs TRAIN_KEYS; named settings
    # are strings, as `r4 train` spells them, `_` read as `-`).
    loss: str
    pair_weight: float
    steps: int
    batch: int
    lr: float
    lr_decay: bool
    hidden: Sequence[int]
    linear: bool
    activation: str
    output_activation: str
    l2: float
    soft_rank: str
    eps: Optional[float]
    zscore: bool
    per_class: int
    within_class: str
    gamma: float
    state_only: bool
    normalize: bool
    ensemble: int
    bootstrap: bool
    seed: int
    threads: int
    val_frac: float
    eval_every: int
    patience: Optional[int]

@type_check_only
class TrainOptions(_TrainKeys, total=False):
    """r4.train's keywords: the training ones and the search's."""

    l2_choose: Sequence[float]
    l2_splits: int
    l2_members: int
    l2_budget: float
    l2_margin: float
    l2_keep: int
    output_choose: Sequence[str]

@type_check_only
class OnlineOptions(_TrainKeys, total=False):
    """r4.OnlineLearner's keywords: the training ones and the online loop's."""

    segment_len: int
    recent: int
    low_fraction: float
    low_share: float
    best_window: float
    strategy: str

__all__ = [
    "__version__", "Error", "DataError", "ModelError", "ConfigError", "CertifyError", "TrainError",
    "FileError", "MissingFileError", "FilePermissionError", "Model", "Dataset", "TrainedModel",
    "OnlineLearner", "FeedbackSchedule", "train", "certify", "tau_b", "pairwise_accuracy", "_reward_loop",
]

class Error(Exception):
    """Base class of every error r4 raises."""

class DataError(Error, ValueError):
    """Input data refused: wrong shape, dtype or length, NaN or infinite values, a bad file."""

class ModelError(Error, ValueError):
    """A model file or byte string that is not a valid r4 model."""

class ConfigError(Error, ValueError):
    """A setting out of range or in conflict with another."""

class CertifyError(Error, ValueError):
    """The certificate could not be computed for this input."""

class TrainError(Error, RuntimeError):
    """Training failed on valid input (divergence, memory)."""

class FileError(Error, OSError):
    """A file could not be read or written (an OSError: errno and message as the OS gave them)."""

class MissingFileError(FileError, FileNotFoundError):
    """A file that does not exist (also a FileNotFoundError)."""

class FilePermissionError(FileError, PermissionError):
    """A file r4 may not read or write (also a PermissionError)."""

@final
class Model:
    """A reward model (a .r4 file), immutable and safe to share between threads."""

    @staticmethod
    def load(path: _Path) -> Model:
        """Loads a model file (OSError if unreadable, ModelError if invalid)."""
    @staticmethod
    def from_bytes(b: bytes) -> Model:
        """A model from the bytes of a model file."""
    def to_bytes(self) -> bytes:
        """The model file's bytes."""
    def save(self, path: _Path) -> None:
        """Writes the model file atomically."""
    @property
    def info(self) -> Dict[str, Any]:
        """obs_dim, act_dim, state_only, hidden, activation, output_activation, members, classes, gamma,
        output_scale, output_shift, soft_rank, eps, zscore, steps, batch, lr, l2, seed,
        trajectories; loss (the loss's name) and reward_stats (mean, std, fraction_positive,
        return_length_corr of the per-step reward on the training data), None in files older
        than format version 4."""
    def reward(
        self,
        obs: _Floats,
        act: Optional[_Floats] = None,
        lengths: Optional[_Ints] = None,
        fast: bool = False,
        threads: Optional[int] = None,
    ) -> Union[np.float32, npt.NDArray[np.float32]]:
        """Per-step rewards: obs [D], [N, D] or [N, H, D] gives float32 of shape [], [N] or
        [N, H]; act matches obs with the action size last (ignored by state-only models).
        With lengths ([N, H, D] only), steps past each length are 0 and are not read.
        float32 and float64 in any memory layout; the GIL is released for batches."""
    def reward_ensemble(
        self, obs: _Floats, act: Optional[_Floats] = None
    ) -> Tuple[Union[np.float32, npt.NDArray[np.float32]], Union[np.float32, npt.NDArray[np.float32]]]:
        """Ensemble mean and standard deviation, each shaped like reward()'s result."""
    def returns(
        self, obs: _Floats, act: Optional[_Floats] = None, lengths: Optional[_Ints] = None
    ) -> Union[float, npt.NDArray[np.float64]]:
        """Predicted returns sum_t gamma^t r_t (float64) of obs [N, H, D] ([H, D]: one,
        giving a float), each lengths[i] steps long (default H)."""

    def weights(self) -> Dict[str, Any]:
        """mean, inv_std, output_scale, output_shift and members: per member a list of
        (W [fan_in, fan_out], b [fan_out]) float32 layers, the hidden activation
        (info["activation"]: ReLU or leaky ReLU) between them and the output activation
        tau (info["output_activation"]: linear, tanh or softplus) on the last;
        r = mean_k(output_scale * tau(f_k((x - mean) * inv_std))) + output_shift."""

def _reward_loop(model: Model, obs: _Floats, act: Optional[_Floats], n: int) -> float:
    """Benchmark helper: seconds for n single-step rewards in a Rust loop."""

@final
class Dataset:
    """Rated trajectories."""

    def __new__(
        cls,
        obs: _Floats,
        act: Optional[_Floats],
        ratings: _Ints,
        lengths: Optional[_Ints] = None,
        true_return: Optional[_Floats] = None,
        rating_base: int = 0,
    ) -> Dataset:
        """obs [N, H, D], act [N, H, A] or None (floats, integers or booleans), ratings [N]
        (classes rating_base..rating_base+K-1, higher is
        better), lengths [N] (default H), true_return [N] (evaluation only)."""
    @staticmethod
    def load(
        path: _Path,
        max_input_bytes: Optional[int] = None,
        ratings: Optional[_Path] = None,
        rating_base: int = 0,
        strict: bool = False,
        require_ratings: bool = True,
    ) -> Dataset:
        """Reads an .npz or .csv file as r4 train --data does."""
    def save(self, path: _Path) -> None:
        """Writes an .npz file that r4 and Dataset.load read back unchanged (unrated data
        without a rating array, so it loads back unrated with require_ratings=False)."""
    def __len__(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def num_classes(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def total_steps(self) -> int: ...
    @property
    def class_counts(self) -> List[int]: ...
    @property
    def ratings(self) -> npt.NDArray[np.int64]: ...
    @property
    def lengths(self) -> npt.NDArray[np.int64]: ...
    @property
    def true_return(self) -> Optional[npt.NDArray[np.float64]]: ...
    def to_arrays(self) -> Dict[str, Any]:
        """obs, act (float32, zero-padded), ratings, lengths, true_return."""
    def subset(self, indices: _Ints) -> Dataset:
        """The trajectories at indices, in that order."""

@final
class TrainedModel:
    """A trained model with its report."""

    @property
    def model(self) -> Model: ...
    @property
    def report(self) -> Dict[str, Any]:
        """The report of r4 train (<model>.report.json)."""
    def to_bytes(self) -> bytes: ...
    def save(self, path: _Path, report: Optional[_Path] = None) -> None:
        """Writes the model (and, first, the report) atomically."""

def train(
    dataset: Dataset,
    test: Optional[Dataset] = None,
    options: Optional[Mapping[str, Any]] = None,
    progress: Optional[Callable[[int, int, str], None]] = None,
) -> TrainedModel:
    """The native trainer; use r4.train, which takes the options as keywords."""

def certify(
    dataset: Dataset,
    state_only: bool = False,
    constant: bool = False,
    gamma: float = 1.0,
    model: Optional[Model] = None,
    soft: bool = True,
    soft_margin: float = 1e-3,
    tolerance: float = 1e-6,
) -> Dict[str, Any]:
    """The feasible-set certificate for linear rewards: the keys of r4 certify --json."""

def tau_b(pred: _Floats, true: _Floats) -> Optional[float]:
    """Kendall's tau-b (scipy's tie handling); None when undefined."""

def pairwise_accuracy(pred: _Floats, ratings: _Ints) -> Optional[float]:
    """Fraction of cross-class pairs ordered like their ratings (ties half)."""

@final
class OnlineLearner:
    """Learns a reward while ratings arrive."""

    def __new__(cls, obs_dim: int, act_dim: int, **options: Unpack[OnlineOptions]) -> OnlineLearner:
        """Keywords as r4.train (default: the paper's single-member recipe) plus
        segment_len, recent, low_fraction, low_share, best_window, strategy."""
    def add(self, obs: _Floats, act: Optional[_Floats], rating: int) -> None:
        """Adds a rated segment obs [T, D], act [T, A]."""
    def train(self, steps: int) -> Optional[float]:
        """steps optimiser steps; the last mean loss, or None before two classes."""
    def reset_optimizer(self) -> None:
        """A fresh Adam optimiser for every member (weights kept)."""
    def select_queries(
        self, episodes: Sequence[Tuple[_Floats, Optional[_Floats]]], n: int
    ) -> List[Tuple[int, int, int]]:
        """n windows (episode, start, length) to ask a rater about."""
    def relabel(self, obs: _Floats, act: Optional[_Floats] = None) -> npt.NDArray[np.float32]:
        """Rewards of rows obs [N, D], act [N, A]: the ensemble mean times the output scale
        to_model() would give (unit std over the labelled steps as of the last train), so
        they agree with that model's rewards."""
    @property
    def labels(self) -> int: ...
    @property
    def classes(self) -> List[int]: ...
    @property
    def ratings(self) -> List[int]:
        """The rating of every segment so far, in the order they were added."""
    def set_ratings(self, ratings: List[int]) -> None:
        """Replaces every segment's rating (one each), keeping the weights."""
    @property
    def steps_done(self) -> int: ...
    def dataset(self) -> Optional[Dataset]: ...
    def to_model(self) -> Optional[Model]: ...

@final
class FeedbackSchedule:
    """When to ask for feedback: per_round queries after each gap, budget in all."""

    def __new__(cls, gaps: List[int], per_round: int, budget: int) -> FeedbackSchedule: ...
    def due(self, step: int) -> int: ...
    @property
    def used(self) -> int: ...
    @property
    def remaining(self) -> int: ...
