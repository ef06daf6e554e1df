//! Online settings.

use crate::train::{ConfigError, TrainConfig, check};

/// How queries are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueryStrategy {
    /// By predicted return: a share from the lowest-predicted episodes, the
    /// rest from the others; best or uniform windows.
    Stratified,
    /// The windows on which the ensemble members disagree most (std of their
    /// returns).
    Disagreement,
}

r4_infer::impl_names!(QueryStrategy, "query strategy", [
    Stratified => "stratified": "by predicted return: a share from the lowest-predicted episodes, best or uniform windows",
    Disagreement => "disagreement": "the windows on which the ensemble members disagree most",
]);

/// Online settings.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineConfig {
    /// Network, loss, optimiser, ensemble and seed. `steps`, `val_frac`,
    /// `patience` and `bootstrap` are not used (`train` takes its steps).
    pub train: TrainConfig,
    /// Length of a queried window (sub-trajectory). Default 50.
    pub segment_len: usize,
    /// Episodes considered for queries (the most recent). Default 50.
    pub recent: usize,
    /// Fraction of episodes that counts as "lowest predicted". Default 0.3.
    pub low_fraction: f64,
    /// Share of queries taken from them. Default 1/3.
    pub low_share: f64,
    /// Probability of the highest-predicted window (else uniform). Default 0.5.
    pub best_window: f64,
    /// Query strategy. Default stratified.
    pub strategy: QueryStrategy,
}

impl Default for OnlineConfig {
    fn default() -> Self {
        Self {
            train: TrainConfig::paper(),
            segment_len: 50,
            recent: 50,
            low_fraction: 0.3,
            low_share: 1.0 / 3.0,
            best_window: 0.5,
            strategy: QueryStrategy::Stratified,
        }
    }
}

impl OnlineConfig {
    /// Checks every setting, the training settings included (of which
    /// `steps`, `val_frac`, `patience` and `bootstrap` must be valid but are
    /// not used).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.train.validate()?;
        if self.train.lr_decay {
            // The online learner trains in increments with no last step.
            return Err(ConfigError::Requires {
                field: "lr_decay",
                needs: "a fixed number of steps (batch training, not the online learner)",
            });
        }
        check(
            self.segment_len >= 1,
            "segment_len",
            self.segment_len as f64,
            "at least 1",
        )?;
        check(self.recent >= 1, "recent", self.recent as f64, "at least 1")?;
        for (field, v) in [
            ("low_fraction", self.low_fraction),
            ("low_share", self.low_share),
            ("best_window", self.best_window),
        ] {
            check((0.0..=1.0).contains(&v), field, v, "in [0, 1]")?;
        }
        Ok(())
    }
}
