//! What training recorded about a model beyond its settings: the loss that
//! trained it and what its per-step reward looked like on the training data
//! (format version 4; informational, never used at inference).
//!
//! ```
//! use r4_infer::notes::{StepRewardStats, TrainNotes};
//! let mut notes = TrainNotes::with_loss("rmse-bt").unwrap();
//! notes.reward = Some(StepRewardStats {
//!     mean: -0.5,
//!     std: 0.25,
//!     fraction_positive: 0.1,
//!     return_length_corr: None,
//! });
//! assert_eq!(notes.loss(), Some("rmse-bt"));
//! assert!(notes.validate().is_ok());
//! assert!(TrainNotes::with_loss("Not A Loss").is_err());
//! assert_eq!(TrainNotes::default().loss(), None);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::InferError;

/// Bytes of a recorded loss name.
pub const LOSS_NAME_LEN: usize = 24;

/// A learned per-step reward on the data it was trained on (`f32`: a
/// record).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRewardStats {
    /// Mean per-step reward over every step.
    pub mean: f32,
    /// Population standard deviation of the per-step reward.
    pub std: f32,
    /// Share of steps with a positive reward, in `[0, 1]`.
    pub fraction_positive: f32,
    /// Pearson correlation of each trajectory's return with its length, in
    /// `[-1, 1]`; `None` when every trajectory is as long.
    pub return_length_corr: Option<f32>,
}

/// What training recorded about the model; the default records nothing
/// (and keeps a model in the oldest format version that holds it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainNotes {
    /// The loss's name (as `r4 train --loss` spells it: lower-case ASCII
    /// letters, digits and `-`), NUL-padded; all NUL when not recorded.
    pub loss: [u8; LOSS_NAME_LEN],
    /// The learned per-step reward on the training data, when measured.
    pub reward: Option<StepRewardStats>,
}

fn valid_name(name: &[u8]) -> bool {
    !name.is_empty()
        && name
            .iter()
            .all(|&b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
}

impl TrainNotes {
    /// Notes that record the loss `name` (at most [`LOSS_NAME_LEN`] bytes of
    /// lower-case ASCII letters, digits and `-`).
    pub fn with_loss(name: &str) -> Result<Self, InferError> {
        let b = name.as_bytes();
        if b.len() > LOSS_NAME_LEN || !valid_name(b) {
            return Err(InferError::InvalidSpec(
                "a loss name is 1-24 lower-case letters, digits or '-'",
            ));
        }
        let mut loss = [0u8; LOSS_NAME_LEN];
        loss[..b.len()].copy_from_slice(b);
        Ok(Self { loss, reward: None })
    }

    /// The recorded loss's name, if any.
    pub fn loss(&self) -> Option<&str> {
        let end = self
            .loss
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(LOSS_NAME_LEN);
        if end == 0 {
            return None;
        }
        core::str::from_utf8(&self.loss[..end]).ok()
    }

    /// Whether anything is recorded.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// Checks the name's bytes (a name, then only NUL) and that the
    /// statistics are finite and in range.
    pub fn validate(&self) -> Result<(), InferError> {
        let end = self
            .loss
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(LOSS_NAME_LEN);
        if (end > 0 && !valid_name(&self.loss[..end])) || self.loss[end..].iter().any(|&b| b != 0) {
            return Err(InferError::InvalidSpec(
                "the recorded loss name is not a name",
            ));
        }
        if let Some(s) = self.reward {
            let corr_ok = s
                .return_length_corr
                .is_none_or(|c| c.is_finite() && (-1.0..=1.0).contains(&c));
            if !(s.mean.is_finite()
                && s.std.is_finite()
                && s.std >= 0.0
                && (0.0..=1.0).contains(&s.fraction_positive)
                && corr_ok)
            {
                return Err(InferError::InvalidSpec(
                    "the recorded reward statistics are out of range",
                ));
            }
        }
        Ok(())
    }
}
