//! What a learned per-step reward looks like on the data it was fitted to:
//! its mean and spread over every step, how many steps it rewards, and how
//! far predicted returns just follow episode length. A reward that is mostly
//! an offset or mostly a length bonus orders trajectories by how long they
//! last, which a policy learns as "survive" (or "end early"), not as the task.
//!
//! ```
//! use r4_train::reward_stats::RewardStats;
//! let s = RewardStats::of(&[1.0, 1.1, 0.9, 1.0], &[2, 2]);
//! assert!((s.mean - 1.0).abs() < 1e-6 && s.fraction_positive == 1.0);
//! assert_eq!(s.return_length_corr, None); // every episode is as long
//! assert_eq!(s.warnings().len(), 1);       // mostly an offset
//! ```

use serde::Serialize;

use crate::data::Dataset;
use crate::eval::{EvalError, step_rewards};

/// A per-step reward's statistics over a dataset's steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RewardStats {
    /// Mean per-step reward.
    pub mean: f64,
    /// Population standard deviation of the per-step reward.
    pub std: f64,
    /// Share of steps with a positive reward.
    pub fraction_positive: f64,
    /// Pearson correlation of each trajectory's (undiscounted) return with
    /// its length; `None` when every trajectory is as long.
    pub return_length_corr: Option<f64>,
}

/// `|mean| / std` above which the reward is called mostly an offset.
pub const OFFSET_RATIO: f64 = 2.0;

/// Return-length correlation above which predicted returns are called
/// mostly a length bonus.
pub const LENGTH_CORR: f64 = 0.9;

impl RewardStats {
    /// The statistics of `rewards` (every step, trajectory after trajectory)
    /// of trajectories of `lengths` steps.
    pub fn of(rewards: &[f32], lengths: &[usize]) -> Self {
        let n = rewards.len().max(1) as f64;
        let mean = rewards.iter().map(|&r| f64::from(r)).sum::<f64>() / n;
        let var = rewards
            .iter()
            .map(|&r| (f64::from(r) - mean).powi(2))
            .sum::<f64>()
            / n;
        let positive = rewards.iter().filter(|&&r| r > 0.0).count() as f64 / n;
        let mut returns = Vec::with_capacity(lengths.len());
        let mut at = 0;
        for &len in lengths {
            let end = (at + len).min(rewards.len());
            returns.push(rewards[at..end].iter().map(|&r| f64::from(r)).sum::<f64>());
            at = end;
        }
        let lens: Vec<f64> = lengths.iter().map(|&l| l as f64).collect();
        Self {
            mean,
            std: var.sqrt(),
            fraction_positive: positive,
            return_length_corr: pearson(&returns, &lens),
        }
    }

    /// The statistics as the model file records them (`f32`, the
    /// correlation clamped to `[-1, 1]` against rounding); `None` when they
    /// do not fit an `f32`.
    pub fn record(&self) -> Option<r4_infer::StepRewardStats> {
        let s = r4_infer::StepRewardStats {
            mean: self.mean as f32,
            std: self.std as f32,
            fraction_positive: self.fraction_positive.clamp(0.0, 1.0) as f32,
            return_length_corr: self.return_length_corr.map(|c| c.clamp(-1.0, 1.0) as f32),
        };
        let finite = s.mean.is_finite() && s.std.is_finite();
        let corr = s.return_length_corr.is_none_or(f32::is_finite);
        (finite && corr).then_some(s)
    }

    /// The statistics of `model`'s reward on every step of `ds`.
    pub fn on(
        model: &r4_infer::Model<'_>,
        ds: &Dataset,
        threads: usize,
    ) -> Result<Self, EvalError> {
        let r = step_rewards(model, ds, threads)?;
        let lengths: Vec<usize> = (0..ds.len()).map(|i| ds.traj_len(i)).collect();
        Ok(Self::of(&r, &lengths))
    }

    /// What a user should hear about this reward before training a policy
    /// on it: mostly an offset (`|mean| > OFFSET_RATIO × std`), or returns
    /// that mostly follow episode length (correlation above `LENGTH_CORR`).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.mean.abs() > OFFSET_RATIO * self.std {
            out.push(format!(
                "the learned per-step reward is mostly an offset (mean {:.3}, std {:.3}, {:.0}% of steps positive): where episodes can end early it rewards {} them, whatever the steps do",
                self.mean,
                self.std,
                100.0 * self.fraction_positive,
                if self.mean > 0.0 { "lengthening" } else { "shortening" }
            ));
        }
        if let Some(c) = self.return_length_corr
            && c.abs() > LENGTH_CORR
        {
            out.push(format!(
                "predicted returns follow episode length (correlation {c:.2}): the reward is mostly a {} per step",
                if c > 0.0 { "bonus" } else { "cost" }
            ));
        }
        out
    }

    /// The report's record: the statistics and their warnings.
    pub fn json(&self) -> serde_json::Value {
        let mut v = serde_json::json!(self);
        v["warnings"] = serde_json::json!(self.warnings());
        v
    }
}

/// Pearson's correlation, `None` when either side is constant.
fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let (ma, mb) = (
        a.iter().sum::<f64>() / n as f64,
        b.iter().sum::<f64>() / n as f64,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_length_bonus_and_an_offset_are_named() {
        // Constant reward, episodes of 1..=4 steps: both warnings.
        let lengths = [1, 2, 3, 4];
        let r = vec![1.0f32; 10];
        let s = RewardStats::of(&r, &lengths);
        assert_eq!(s.return_length_corr.map(|c| (c * 1e9).round()), Some(1e9));
        assert_eq!(s.warnings().len(), 2);
        // A centred reward of the same lengths: neither.
        let r: Vec<f32> = (0..10)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let s = RewardStats::of(&r, &[2, 2, 3, 3]);
        assert!(s.warnings().is_empty(), "{:?}", s.warnings());
        assert_eq!(s.fraction_positive, 0.5);
        assert!((s.std - 1.0).abs() < 1e-12);
    }
}
