//! The R4 paper's claims, checkable with one command each (`r4 experiment
//! noise|classes|baselines`).
//!
//! * **Label noise.** `⌊η N⌋` pairs of training labels in neighbouring
//!   classes are swapped, as the R4 paper's code does ([`NoiseModel::Swap`]),
//!   or a fraction `η` of the ratings is moved to a neighbouring class
//!   ([`NoiseModel::Move`]). The test TAC of R4 and of RbRL is measured against
//!   `η`.
//! * **Number of classes.** The same training returns are re-rated into `n`
//!   equally filled classes, and the test TAC is measured against `n`.
//! * **Baselines.** R4 with PAV and with Sinkhorn soft ranks, RbRL and
//!   Bradley–Terry, over seeds.
//!
//! TAC (the Trajectory Alignment Coefficient) is the Kendall tau-b between
//! predicted and true returns on the test set. Every run trains its method's
//! ensemble (one member unless the base settings say otherwise, the same for
//! every method) on one thread, so results do not depend on how many runs go
//! in parallel. The same settings give the same numbers bit for bit.
//!
//! ```
//! use r4_train::experiment::{add_noise, rerate};
//! let (ds, _) = r4_train::sim::arm::generate(40, 4, 1);
//! let noisy = add_noise(&ds, 0.25, 7);
//! let moved = ds.ratings.iter().zip(&noisy.ratings).filter(|(a, b)| a != b).count();
//! assert_eq!(moved, 10);
//! assert_eq!(rerate(&ds, 2).unwrap().num_classes, 2);
//! ```

use std::path::{Path, PathBuf};

use crate::data::DataError;
use crate::train::{SearchError, TrainError};

mod output;
mod perturb;
mod rows;
mod runs;
mod tasks;

pub use output::{
    CSV_HEADER, SEARCH_CSV_HEADER, csv_line, search_csv_line, write_csv, write_summary_csv,
};
pub use perturb::{NoiseModel, add_noise, rerate, swap_noise};
pub use rows::{Event, Report, Row, Summary, summarize};
pub use runs::{baselines, choose, choose_eps, classes, noise, run_one, thread_cpu_seconds};
pub use tasks::{Method, Task};

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A folder holds no `NAME_train.npz` / `NAME_test.npz` pair.
    #[error("{}: no NAME_train.npz / NAME_test.npz pairs", dir.display())]
    NoPairs {
        /// The folder.
        dir: PathBuf,
    },
    /// A dataset was refused.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Training failed.
    #[error(transparent)]
    Train(#[from] TrainError),
    /// The data has no true returns, which `what` needs.
    #[error("{what} needs true returns in the data")]
    NoTrueReturns {
        /// What needed them.
        what: &'static str,
    },
    /// A number of classes outside `2..=trajectories`.
    #[error("{classes} classes for {trajectories} trajectories")]
    Classes {
        /// Classes asked for.
        classes: usize,
        /// Trajectories available.
        trajectories: usize,
    },
    /// Ties in the true returns leave a class empty.
    #[error("the true returns have too many ties for {classes} classes (counts {counts:?})")]
    Ties {
        /// Classes asked for.
        classes: usize,
        /// Trajectories per class.
        counts: Vec<usize>,
    },
    /// A grid of candidate settings is empty.
    #[error("no candidate setting to choose from")]
    EmptyGrid,
    /// The validation split holds no two trajectories of different classes,
    /// so no setting can be chosen on it (a class needs 3 or more ratings to
    /// give one to the split).
    #[error(
        "too few ratings to choose a setting on a validation split (trajectories per class {counts:?}; a class needs 3 or more to give one)"
    )]
    NoValidation {
        /// Trajectories per class of the data split.
        counts: Vec<usize>,
    },
    /// A method's output activations cannot be searched.
    #[error("{method}: {why}")]
    Outputs {
        /// The method.
        method: String,
        /// Why not.
        why: &'static str,
    },
    /// The model's predictions are constant: tau-b is undefined.
    #[error("TAC undefined (constant predictions)")]
    UndefinedTac,
}

impl From<SearchError> for ExperimentError {
    fn from(e: SearchError) -> Self {
        match e {
            SearchError::EmptyGrid => Self::EmptyGrid,
            SearchError::NoValidation { counts } => Self::NoValidation { counts },
            SearchError::Train(t) => Self::Train(t),
        }
    }
}

impl ExperimentError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
