//! Why training could not run.

use super::config::ConfigError;

/// Why training could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A setting is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Test data whose step sizes differ from the training data's.
    #[error("test data has {found} {what} values per step, training data {expected}")]
    TestDims {
        /// `observation` or `action`.
        what: &'static str,
        /// The training data's size.
        expected: usize,
        /// The test data's size.
        found: usize,
    },
    /// The data has no ratings to learn from.
    #[error(
        "the training data is unrated: give ratings (a \"rating\" array or column, or a ratings file)"
    )]
    Unrated,
    /// Actions are inputs but the data has none.
    #[error("the data has no actions: train on the state only (`state_only`)")]
    NoActions,
    /// More network inputs than a layer may have.
    #[error("{inputs} network inputs exceed the maximum of {max}")]
    TooManyInputs {
        /// Inputs per step.
        inputs: usize,
        /// The limit.
        max: usize,
    },
    /// Classes × trajectories per class exceed the soft-rank workspace.
    #[error("a group of {classes} classes × {per_class} per class exceeds {max} trajectories")]
    GroupTooLarge {
        /// Rating classes.
        classes: usize,
        /// `per_class`.
        per_class: usize,
        /// The limit.
        max: usize,
    },
    /// The optimisation diverged: a non-finite loss or weight (lower `lr`).
    #[error("member {member} diverged at step {step}: non-finite {what} (try a smaller `lr`)")]
    Diverged {
        /// The member.
        member: usize,
        /// The step (1-based) at which it happened.
        step: usize,
        /// `loss` or `weights`.
        what: &'static str,
    },
    /// Stopped from outside ([`train_with_stop`](crate::train::train_with_stop)).
    #[error("training stopped at step {step} of member {member}")]
    Cancelled {
        /// The first member that saw the stop.
        member: usize,
        /// The step (1-based) it did not take.
        step: usize,
    },
    /// The trained model could not be evaluated through the deployment path.
    #[error("evaluating the trained model: {0}")]
    Eval(#[from] crate::eval::EvalError),
    /// The job needs more memory than the machine has available.
    #[error(transparent)]
    Memory(#[from] crate::mem::MemoryError),
    /// The network shape is invalid.
    #[error("network shape: {0}")]
    Shape(#[from] r4_core::MlpError),
    /// The soft-rank operator rejected its settings.
    #[error("soft rank: {0}")]
    SoftRank(#[from] r4_core::SoftRankError),
    /// The trained model cannot be described by a model file.
    #[error("model spec: {0}")]
    Spec(#[from] r4_infer::InferError),
}

/// Why a search could not choose.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SearchError {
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
    /// A training (of the search or the final one) failed or was cancelled.
    #[error(transparent)]
    Train(#[from] TrainError),
}
