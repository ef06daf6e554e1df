//! Validation splits and the one scorer every search uses: a candidate
//! setting trains on a class-stratified 80% of the training data and is
//! scored by pairwise accuracy on the other 20%, over one split or several.
//! [`Search`](super::Search) (what `r4 train` runs) and the experiments'
//! sweeps both score through [`validation_scores`].

use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;

use super::error::SearchError;
use super::{
    Progress, TrainConfig, Trained, inputs, predict_returns, stratified_split, train_with_stop,
};
use crate::data::Dataset;
use crate::metrics::pairwise_accuracy;

/// A training setting a search chooses on validation splits of the
/// training data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Knob {
    /// The soft-rank strength ε ([`TrainConfig::eps`]).
    Eps,
    /// The L2 penalty on the parameters ([`TrainConfig::l2`]: `2λp` added to
    /// each gradient, PyTorch's `weight_decay` up to the factor 2).
    L2,
    /// The weight of the pairwise term of `rmse-bt` and `rmse-logistic`
    /// ([`TrainConfig::pair_weight`]).
    PairWeight,
}

impl Knob {
    /// `cfg` with this setting at `value`.
    ///
    /// ```
    /// use r4_train::train::Knob;
    /// use r4_train::train::TrainConfig;
    /// let c = Knob::L2.set(&TrainConfig::paper(), 1e-3);
    /// assert_eq!(c.l2, 1e-3);
    /// ```
    pub fn set(self, cfg: &TrainConfig, value: f64) -> TrainConfig {
        let mut c = cfg.clone();
        match self {
            Self::Eps => c.eps = value,
            Self::L2 => c.l2 = value,
            Self::PairWeight => c.pair_weight = value,
        }
        c
    }

    /// The setting's symbol, as progress lines and reports write it.
    ///
    /// ```
    /// assert_eq!(r4_train::train::Knob::L2.symbol(), "λ");
    /// ```
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Eps => "ε",
            Self::L2 => "λ",
            Self::PairWeight => "w",
        }
    }

    /// The setting's name as a CSV column: `eps`, `l2` or `pair_weight` (the
    /// runs CSV's columns for a chosen ε or λ are the first two).
    ///
    /// ```
    /// assert_eq!(r4_train::train::Knob::Eps.name(), "eps");
    /// ```
    pub fn name(self) -> &'static str {
        match self {
            Self::Eps => "eps",
            Self::L2 => "l2",
            Self::PairWeight => "pair_weight",
        }
    }
}

/// Share of each class a validation split holds out.
pub const VALIDATION_FRAC: f64 = 0.2;

/// The validation accuracy of every candidate in `grid`, in grid order, on
/// one split or several: with `splits` = k, split `i` (0-based) holds out
/// [`VALIDATION_FRAC`] of each class by seed `cfg.seed + i` and trains with
/// that seed, and a candidate's score is its mean accuracy over the k splits
/// (summed in split order, then divided by k), so one lucky split weighs
/// less. Refused before any training when a split would hold fewer than two
/// classes ([`SearchError::NoValidation`]) or the grid is empty.
///
/// Each validation training runs on one thread, up to `cfg.threads` of them
/// at once (0: all cores), so the scores do not depend on the thread count:
/// the candidates of one split, or of several when there are more threads
/// than candidates, train side by side.
///
/// Every training reports its steps to `progress` (as [`train_with_stop`]
/// does, so a search reports `k × grid × steps × ensemble` steps),
/// `each(split, value, accuracy)` is called in split and grid order as the
/// trainings are scored, and a set `stop` ends the search with
/// [`TrainError::Cancelled`](crate::train::TrainError::Cancelled).
///
/// ```
/// use std::num::NonZeroUsize;
/// use std::sync::atomic::AtomicBool;
/// use r4_train::train::{Knob, SearchError, TrainConfig, TrainError, best_of, validation_scores};
/// let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 1, threads: 2, ..TrainConfig::paper() };
/// let never = AtomicBool::new(false);
/// let one = NonZeroUsize::MIN;
/// let three = NonZeroUsize::new(3).unwrap();
/// let mut seen = Vec::new();
/// let pooled = validation_scores(
///     &cfg, &ds, Knob::L2, &[0.0, 0.1], three, &|_, _, _| {},
///     &mut |split, l2, _| seen.push((split, l2)), &never).unwrap();
/// assert_eq!(seen, [(0, 0.0), (0, 0.1), (1, 0.0), (1, 0.1), (2, 0.0), (2, 0.1)]);
/// // The thread count does not change the scores.
/// let serial = TrainConfig { threads: 1, ..cfg.clone() };
/// let single = validation_scores(
///     &cfg, &ds, Knob::L2, &[0.0, 0.1], one, &|_, _, _| {}, &mut |_, _, _| {}, &never).unwrap();
/// assert_eq!(single, validation_scores(
///     &serial, &ds, Knob::L2, &[0.0, 0.1], one, &|_, _, _| {}, &mut |_, _, _| {}, &never).unwrap());
/// assert!(best_of(&single).is_some());
/// let stopped = validation_scores(
///     &cfg, &ds, Knob::L2, &[0.0], one, &|_, _, _| {}, &mut |_, _, _| {}, &AtomicBool::new(true));
/// assert!(matches!(stopped, Err(SearchError::Train(TrainError::Cancelled { .. }))));
/// ```
#[allow(clippy::too_many_arguments)]
pub fn validation_scores(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    knob: Knob,
    grid: &[f64],
    splits: NonZeroUsize,
    progress: Progress<'_>,
    each: &mut dyn FnMut(usize, f64, f64),
    stop: &AtomicBool,
) -> Result<Vec<(f64, f64)>, SearchError> {
    if grid.is_empty() {
        return Err(SearchError::EmptyGrid);
    }
    let k = splits.get();
    // Each training checks its own memory; side by side they need their sum,
    // so no more run at once than the memory available holds (the scores do
    // not depend on how many run at once).
    let workers = search_workers(cfg, train_ds);
    // Whole splits at a time, as many as keep the workers busy.
    let per_wave = (workers / grid.len()).max(1);
    let mut sums: Vec<(f64, f64)> = grid.iter().map(|&v| (v, 0.0)).collect();
    for first in (0..k).step_by(per_wave) {
        let wave: Vec<usize> = (first..(first + per_wave).min(k)).collect();
        let parts = wave
            .iter()
            .map(|&split| {
                let seed = cfg.seed.wrapping_add(split as u64);
                split_sets(train_ds, seed).map(|(fit, val)| (seed, fit, val))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let accs = crate::par::map(parts.len() * grid.len(), workers, |job| {
            let (seed, fit_ds, val_ds) = &parts[job / grid.len()];
            let c = TrainConfig {
                seed: *seed,
                threads: 1,
                val_frac: 0.0,
                ..knob.set(cfg, grid[job % grid.len()])
            };
            let t = train_with_stop(&c, fit_ds, None, progress, stop)?;
            let pred = ensemble_returns(&t, &c, val_ds);
            Ok::<_, SearchError>(pairwise_accuracy(&pred, &val_ds.ratings).unwrap_or(0.0))
        });
        for (job, acc) in accs.into_iter().enumerate() {
            let acc = acc?;
            let g = job % grid.len();
            each(wave[job / grid.len()], grid[g], acc);
            sums[g].1 += acc;
        }
    }
    let k = k as f64;
    Ok(sums.into_iter().map(|(v, sum)| (v, sum / k)).collect())
}

/// How many single-thread validation trainings like `cfg` on `data` run at
/// once: up to `cfg.threads` (0: all cores), as many as the memory
/// available holds side by side.
pub(crate) fn search_workers(cfg: &TrainConfig, data: &Dataset) -> usize {
    let one = TrainConfig {
        threads: 1,
        val_frac: 0.0,
        ..cfg.clone()
    }
    .memory_estimate(data);
    side_by_side(
        crate::par::threads_or_all(cfg.threads).max(1),
        one,
        crate::mem::available(),
    )
}

/// How many trainings of `each` bytes may run at once on `workers` threads
/// when `available` bytes are free (`None`: the system does not say): at
/// least one, which then checks its own memory.
pub(crate) fn side_by_side(workers: usize, each: u64, available: Option<u64>) -> usize {
    match available {
        Some(free) => {
            let fit = usize::try_from(free / each.max(1)).unwrap_or(usize::MAX);
            workers.min(fit).max(1)
        }
        None => workers.max(1),
    }
}

/// Whether `ds` holds trajectories of two classes or more, so that pairwise
/// accuracy on it is defined.
pub(crate) fn holds_two_classes(ds: &Dataset) -> bool {
    ds.class_counts().iter().filter(|&&c| c > 0).count() >= 2
}

/// The fit and validation sets of the split `seed` makes of `train_ds`, or
/// [`SearchError::NoValidation`] when the validation set holds fewer
/// than two classes.
pub(crate) fn split_sets(train_ds: &Dataset, seed: u64) -> Result<(Dataset, Dataset), SearchError> {
    let (fit, val) = stratified_split(train_ds, VALIDATION_FRAC, seed);
    let val_ds = train_ds.subset(&val);
    if !holds_two_classes(&val_ds) {
        return Err(SearchError::NoValidation {
            counts: train_ds.class_counts(),
        });
    }
    Ok((train_ds.subset(&fit), val_ds))
}

/// The record of a choice from `scores` ([`validation_scores`] over
/// `splits` splits): the grid, each
/// candidate's validation accuracy (its mean over the splits), the held-out
/// share, the number of splits, the ensemble members of each validation
/// training and the value chosen ([`best_of`]; `null` for
/// no scores). `r4 train --l2-choose` and Python's `r4.train(l2_choose=...)`
/// put it in the report as `l2_choice`.
///
/// ```
/// let j = r4_train::train::choice_json(&[(0.0, 0.8), (0.1, 0.9)], std::num::NonZeroUsize::MIN, 4);
/// assert_eq!(j["grid"], serde_json::json!([0.0, 0.1]));
/// assert_eq!((j["chosen"].as_f64(), j["splits"].as_u64()), (Some(0.1), Some(1)));
/// assert_eq!(j["members"].as_u64(), Some(4));
/// ```
pub fn choice_json(
    scores: &[(f64, f64)],
    splits: NonZeroUsize,
    members: usize,
) -> serde_json::Value {
    serde_json::json!({
        "grid": scores.iter().map(|s| s.0).collect::<Vec<_>>(),
        "validation_accuracy": scores.iter().map(|s| s.1).collect::<Vec<_>>(),
        "validation_frac": VALIDATION_FRAC,
        "splits": splits.get(),
        "members": members,
        "chosen": best_of(scores).map(|b| b.0),
    })
}

/// `cfg` as a search trains it: with `members` ensemble members in each
/// validation training when given (`None`: `cfg.ensemble`). `r4 train
/// --l2-members`, Python's `l2_members` and the experiments'
/// `Method::search_members` all go through it.
///
/// ```
/// use r4_train::train::{TrainConfig, search_cfg};
/// let cfg = TrainConfig::default();
/// assert_eq!((search_cfg(&cfg, None).ensemble, search_cfg(&cfg, Some(1)).ensemble), (4, 1));
/// ```
pub fn search_cfg(cfg: &TrainConfig, members: Option<usize>) -> TrainConfig {
    TrainConfig {
        ensemble: members.unwrap_or(cfg.ensemble),
        ..cfg.clone()
    }
}

/// Whether `members` is a usable count of ensemble members for the
/// validation trainings of a search (1 to [`r4_infer::MAX_MEMBERS`]; what
/// `--l2-members`, `--search-members` and Python's `l2_members` accept).
///
/// ```
/// use r4_train::train::valid_search_members;
/// assert!(valid_search_members(1) && !valid_search_members(0));
/// assert!(!valid_search_members(r4_infer::MAX_MEMBERS as usize + 1));
/// ```
pub fn valid_search_members(members: usize) -> bool {
    (1..=r4_infer::MAX_MEMBERS as usize).contains(&members)
}

/// Whether `grid` is a usable list of L2 penalties: not empty, every value
/// finite and `>= 0` (what `--l2-grid`, `--l2-choose` and Python's
/// `l2_choose` accept).
///
/// ```
/// use r4_train::train::valid_l2_grid;
/// assert!(valid_l2_grid(&[0.0, 1e-2]));
/// assert!(!valid_l2_grid(&[]) && !valid_l2_grid(&[-1.0]) && !valid_l2_grid(&[f64::NAN]));
/// ```
pub fn valid_l2_grid(grid: &[f64]) -> bool {
    !grid.is_empty() && grid.iter().all(|l| l.is_finite() && *l >= 0.0)
}

/// The (value, accuracy) with the highest accuracy, the first of equals;
/// `None` for no scores. A NaN accuracy (a candidate not scored, such as
/// one a halving search dropped) is never the best.
///
/// ```
/// use r4_train::train::best_of;
/// assert_eq!(best_of(&[(0.0, 0.8), (0.1, 0.9), (1.0, 0.9)]), Some((0.1, 0.9)));
/// assert_eq!(best_of(&[]), None);
/// assert_eq!(best_of(&[(0.0, f64::NAN), (0.1, 0.5)]), Some((0.1, 0.5)));
/// ```
pub fn best_of(scores: &[(f64, f64)]) -> Option<(f64, f64)> {
    let mut best: Option<(f64, f64)> = None;
    for &(v, acc) in scores {
        if !acc.is_nan() && best.is_none_or(|(_, b)| acc > b) {
            best = Some((v, acc));
        }
    }
    best
}

/// Summed member returns of `t` on `ds`.
pub(crate) fn ensemble_returns(t: &Trained, cfg: &TrainConfig, ds: &Dataset) -> Vec<f64> {
    let x = inputs(ds, cfg.state_only, &t.input_mean, &t.input_inv_std);
    let p = t.shape().param_count();
    let mut pred = vec![0.0f64; ds.len()];
    for k in 0..t.spec.members as usize {
        let r = predict_returns(&t.shape(), &t.params[k * p..(k + 1) * p], ds, &x, cfg.gamma);
        pred.iter_mut().zip(r).for_each(|(a, b)| *a += b);
    }
    pred
}

#[cfg(test)]
mod tests {
    use super::side_by_side;

    #[test]
    fn side_by_side_trainings_fit_in_memory() {
        // As many as the threads when memory is plenty, or unknown.
        assert_eq!(side_by_side(4, 100, Some(10_000)), 4);
        assert_eq!(side_by_side(4, 100, None), 4);
        // As many as fit, and never fewer than one (which refuses by itself).
        assert_eq!(side_by_side(4, 100, Some(250)), 2);
        assert_eq!(side_by_side(4, 100, Some(50)), 1);
        assert_eq!(side_by_side(4, 0, Some(0)), 1);
        assert_eq!(side_by_side(0, 100, Some(10_000)), 1);
    }
}
