//! The λ search that `r4 train` and Python's `r4.train` run before a
//! training: candidates scored on validation splits of the training data,
//! the best then trained on all of it.

use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;

use crate::data::Dataset;
use crate::train::{Progress, TrainConfig, check_training, stratified_split};

use super::runs::{
    VALIDATION_FRAC, best_of, choice_json, holds_two_classes, search_cfg,
    validation_scores_with_stop,
};
use super::{ExperimentError, Knob};

/// The default λ candidates: the two penalties the per-run searches of
/// `docs/experiments.md` chose most often (from {0, 1e-3, 1e-2, 1e-1}).
pub const DEFAULT_L2_GRID: [f64; 2] = [0.01, 0.1];

/// The default number of validation splits that score each candidate.
pub const DEFAULT_L2_SPLITS: usize = 5;

/// The default ensemble members of each validation training.
pub const DEFAULT_L2_MEMBERS: usize = 1;

/// How λ is chosen before a training: each candidate of `grid` trains on a
/// class-stratified 80% of the data with the seeds `seed .. seed + splits`
/// (split `i` made and trained by seed `seed + i`), with `members` ensemble
/// members, and is scored by pairwise accuracy on the other 20%; the best
/// mean accuracy wins (the first of equals).
///
/// `Default` is the search of `r4-bt-l2-pooled` in `docs/experiments.md`,
/// which `r4 train` and `r4.train` run unless λ is given: {0.01, 0.1}, five
/// splits, single-member validation trainings, and λ = 0.01 (the grid's first)
/// when the data are too small for a validation split.
///
/// ```
/// use r4_train::experiment::L2Search;
/// let s = L2Search::default();
/// assert_eq!((s.grid.as_slice(), s.splits.get(), s.members), (&[0.01, 0.1][..], 5, Some(1)));
/// assert_eq!(s.fallback, Some(0.01));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct L2Search {
    /// The candidates (see [`valid_l2_grid`](super::valid_l2_grid)).
    pub grid: Vec<f64>,
    /// How many validation splits score each candidate.
    pub splits: NonZeroUsize,
    /// Ensemble members of each validation training (`None`: the
    /// training's own).
    pub members: Option<usize>,
    /// The λ to train with when the data cannot give a validation split
    /// (`None`: refuse with [`ExperimentError::NoValidation`]).
    pub fallback: Option<f64>,
}

impl L2Search {
    /// The ensemble members of each validation training of `cfg`.
    ///
    /// ```
    /// use r4_train::experiment::L2Search;
    /// use r4_train::train::TrainConfig;
    /// let own = L2Search { members: None, ..L2Search::default() };
    /// assert_eq!((L2Search::default().members_of(&TrainConfig::default()), own.members_of(&TrainConfig::default())), (1, 4));
    /// ```
    pub fn members_of(&self, cfg: &TrainConfig) -> usize {
        self.members.unwrap_or(cfg.ensemble)
    }

    /// How many validation trainings the search runs on `data`: one per
    /// candidate and split, or none when the data are too small for a
    /// validation split (then it falls back, or refuses).
    ///
    /// ```
    /// use r4_train::experiment::L2Search;
    /// let s = L2Search::default();
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 10);
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(6, 3, 0).0), 0);
    /// ```
    pub fn trainings(&self, data: &Dataset) -> usize {
        let (_, val) = stratified_split(data, VALIDATION_FRAC, 0);
        if holds_two_classes(&data.subset(&val)) {
            self.grid.len() * self.splits.get()
        } else {
            0
        }
    }

    /// The optimiser steps the search's trainings take in all on `data`
    /// before the training `cfg` (each validation training reports one
    /// progress call per step of each member): what front ends count
    /// progress against.
    ///
    /// ```
    /// use r4_train::experiment::L2Search;
    /// use r4_train::train::TrainConfig;
    /// let cfg = TrainConfig { steps: 100, ..TrainConfig::recommended() };
    /// let data = r4_train::sim::arm::generate(60, 3, 0).0;
    /// assert_eq!(L2Search::default().steps(&cfg, &data), 10 * 100);
    /// ```
    pub fn steps(&self, cfg: &TrainConfig, data: &Dataset) -> usize {
        self.trainings(data) * self.members_of(cfg) * cfg.steps
    }
}

impl Default for L2Search {
    fn default() -> Self {
        Self {
            grid: DEFAULT_L2_GRID.to_vec(),
            splits: NonZeroUsize::new(DEFAULT_L2_SPLITS).unwrap_or(NonZeroUsize::MIN),
            members: Some(DEFAULT_L2_MEMBERS),
            fallback: Some(DEFAULT_L2_GRID[0]),
        }
    }
}

/// The line front ends show as a validation training of a search is scored
/// (`each` of [`choose_l2`]): split `split` (0-based) of `splits`, the
/// candidate λ and its accuracy; the split is left out when there is one.
///
/// ```
/// use r4_train::experiment::score_line;
/// assert_eq!(score_line(1, 5, 0.1, 0.99504), "split 2/5, λ = 0.1: validation pairwise accuracy 0.9950");
/// assert_eq!(score_line(0, 1, 0.01, 1.0), "λ = 0.01: validation pairwise accuracy 1.0000");
/// ```
pub fn score_line(split: usize, splits: usize, l2: f64, accuracy: f64) -> String {
    let which = if splits == 1 {
        String::new()
    } else {
        format!("split {}/{splits}, ", split + 1)
    };
    format!("{which}λ = {l2}: validation pairwise accuracy {accuracy:.4}")
}

/// The outcome of an [`L2Search`]: the λ to train with and its record for the
/// training report.
#[derive(Debug, Clone, PartialEq)]
pub struct L2Choice {
    /// The λ chosen, or the fallback.
    pub l2: f64,
    /// Its mean validation accuracy (`None` when the search fell back).
    pub accuracy: Option<f64>,
    /// [`choice_json`]'s record; when the search fell back, `chosen` is the
    /// fallback, the accuracies are empty and `skipped` says why.
    pub report: serde_json::Value,
    /// Why no search ran (the data were too small), when it fell back.
    pub skipped: Option<String>,
}

/// Runs `search` for the training `cfg` on `data`: every validation
/// training reports its steps to `progress`, `each(split, λ, accuracy)` is
/// called as each is scored, and a set `stop` cancels the search. What
/// training `cfg` on `data` would refuse ([`check_training`]) is refused
/// first, before any validation training.
///
/// ```
/// use std::sync::atomic::AtomicBool;
/// use r4_train::experiment::{L2Search, choose_l2};
/// use r4_train::train::TrainConfig;
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ..TrainConfig::default() };
/// let never = AtomicBool::new(false);
/// let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
/// let c = choose_l2(&cfg, &ds, &L2Search::default(), &|_, _, _| {}, &mut |_, _, _| {}, &never).unwrap();
/// assert!(c.l2 == 0.01 || c.l2 == 0.1);
/// assert_eq!(c.report["splits"], 5);
/// // Two trajectories a class leave none for a validation split: the fallback.
/// let (tiny, _) = r4_train::sim::arm::generate(6, 3, 0);
/// let c = choose_l2(&cfg, &tiny, &L2Search::default(), &|_, _, _| {}, &mut |_, _, _| {}, &never).unwrap();
/// assert_eq!((c.l2, c.skipped.is_some()), (0.01, true));
/// let strict = L2Search { fallback: None, ..L2Search::default() };
/// assert!(choose_l2(&cfg, &tiny, &strict, &|_, _, _| {}, &mut |_, _, _| {}, &never).is_err());
/// ```
pub fn choose_l2(
    cfg: &TrainConfig,
    data: &Dataset,
    search: &L2Search,
    progress: Progress<'_>,
    each: &mut dyn FnMut(usize, f64, f64),
    stop: &AtomicBool,
) -> Result<L2Choice, ExperimentError> {
    // The final training's own refusals come before any search training.
    check_training(cfg, data, None)?;
    let scfg = search_cfg(cfg, search.members);
    let members = search.members_of(cfg);
    match validation_scores_with_stop(
        &scfg,
        data,
        Knob::L2,
        &search.grid,
        search.splits,
        progress,
        each,
        stop,
    ) {
        Ok(scores) => {
            let (l2, acc) = best_of(&scores).ok_or(ExperimentError::EmptyGrid)?;
            Ok(L2Choice {
                l2,
                accuracy: Some(acc),
                report: choice_json(&scores, search.splits, members),
                skipped: None,
            })
        }
        Err(e @ ExperimentError::NoValidation { .. }) => match search.fallback {
            Some(l2) => {
                let why = e.to_string();
                let mut report = choice_json(&[], search.splits, members);
                report["grid"] = serde_json::json!(search.grid);
                report["chosen"] = serde_json::json!(l2);
                report["skipped"] = serde_json::json!(why);
                Ok(L2Choice {
                    l2,
                    accuracy: None,
                    report,
                    skipped: Some(why),
                })
            }
            None => Err(e),
        },
        Err(e) => Err(e),
    }
}
