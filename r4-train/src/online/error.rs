//! What can go wrong in the online loop.

use crate::data::DataError;
use crate::train::{ConfigError, TrainError};

/// What can go wrong in the online loop.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OnlineError {
    /// A setting is out of range.
    #[error("online config: {0}")]
    Config(#[from] ConfigError),
    /// A segment or a batch of rows has the wrong size or a non-finite value.
    #[error("segment: {0}")]
    Segment(#[from] SegmentError),
    /// The labels do not form a valid dataset.
    #[error("labels: {0}")]
    Data(#[from] DataError),
    /// Training failed.
    #[error("training: {0}")]
    Train(#[from] TrainError),
}

/// Why a segment (or a batch of rows to relabel) was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SegmentError {
    /// Observations that are not a whole, positive number of steps.
    #[error("{values} observation values are not a positive whole number of steps of {obs_dim}")]
    Observations {
        /// Values given.
        values: usize,
        /// Values per step.
        obs_dim: usize,
    },
    /// Actions that do not match the steps.
    #[error("{values} action values for {steps} steps of {act_dim}")]
    Actions {
        /// Values given.
        values: usize,
        /// Steps of the segment.
        steps: usize,
        /// Values per step.
        act_dim: usize,
    },
    /// Rows to relabel that do not match the output length.
    #[error("{obs} observation and {act} action values for {rows} steps of {obs_dim}/{act_dim}")]
    Rows {
        /// Observation values given.
        obs: usize,
        /// Action values given.
        act: usize,
        /// Rows asked for.
        rows: usize,
        /// Observation values per step.
        obs_dim: usize,
        /// Action values per step.
        act_dim: usize,
    },
    /// New ratings for the stored segments that are not one per segment.
    #[error("{given} ratings for {labels} rated segments")]
    Ratings {
        /// Ratings given.
        given: usize,
        /// Segments rated so far.
        labels: usize,
    },
    /// A NaN or infinite value.
    #[error("value {index} is not finite")]
    NonFinite {
        /// Position in observations then actions.
        index: usize,
    },
}
