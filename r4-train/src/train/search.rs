//! The search that `r4 train`, the studio and Python's `r4.train` run
//! before a training: candidates (λ, and optionally the output activation)
//! scored on validation splits of the training data
//! ([`validation_scores`]), the best then trained on all of it.

use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;

use r4_infer::OutputActivation;

use super::compare::{OutputScores, best_pair, paired_margin, runner_up};
use super::error::SearchError;
use super::validation::{
    Knob, VALIDATION_FRAC, choice_json, holds_two_classes, search_cfg, validation_scores,
};
use super::{Progress, TrainConfig, check_training, stratified_split};
use crate::data::Dataset;

/// The default λ candidates: the two penalties the per-run searches of
/// `docs/experiments.md` chose most often (from {0, 1e-3, 1e-2, 1e-1}).
pub const DEFAULT_L2_GRID: [f64; 2] = [0.01, 0.1];

/// The default number of validation splits that score each candidate: two
/// (five until the shorter search measured in `bench/results/search_cost/`:
/// on nine training sets its choices scored within 0.015 of the five-split,
/// full-budget search's own five-split scores, at a fifth of its cost).
pub const DEFAULT_L2_SPLITS: usize = 2;

/// The default ensemble members of each validation training.
pub const DEFAULT_L2_MEMBERS: usize = 1;

/// The default share of the training's steps each validation training takes:
/// a half (the whole training's until the shorter search; see
/// [`DEFAULT_L2_SPLITS`]; a quarter chose worse on a small imbalanced set).
pub const DEFAULT_BUDGET: f64 = 0.5;

/// The default margin, in standard errors, by which a candidate must beat
/// the first before a search leaves it.
pub const DEFAULT_MARGIN: f64 = 0.0;

/// The output activations a search may choose from jointly with λ, in the
/// order ties are broken (`--output-choose linear,softplus`): the linear
/// output, and softplus, whose per-step rewards are all positive.
pub const OUTPUT_CHOICES: [OutputActivation; 2] =
    [OutputActivation::Linear, OutputActivation::Softplus];

/// How λ is chosen before a training: each candidate of `grid` trains on a
/// class-stratified 80% of the data with the seeds `seed .. seed + splits`
/// (split `i` made and trained by seed `seed + i`), with `members` ensemble
/// members, and is scored by pairwise accuracy on the other 20%; the best
/// mean accuracy wins (the first of equals).
///
/// With `outputs` given, every (output activation, λ) pair is a candidate:
/// the grid is scored once per output, and the first of equals is the
/// earlier output, then the earlier λ. Empty `outputs` keeps the training's
/// own output activation and chooses λ alone.
///
/// `Default` is the search `r4 train` and `r4.train` run unless λ is given:
/// {0.01, 0.1}, two splits, single-member validation trainings of half
/// the training's steps, the best mean taken, λ = 0.01
/// (the grid's first) when the data are too small for a validation split,
/// and the output activation chosen from [`OUTPUT_CHOICES`] with it (the
/// joint choice of `r4-bt-joint` in `docs/experiments.md`, "A positive
/// per-step reward"). [`Search::default_for`] leaves the output alone
/// where it was given, or where the reward is linear.
///
/// ```
/// use r4_train::train::{Search, OUTPUT_CHOICES};
/// let s = Search::default();
/// assert_eq!((s.grid.as_slice(), s.splits.get(), s.members), (&[0.01, 0.1][..], 2, Some(1)));
/// assert_eq!((s.budget, s.margin), (0.5, 0.0));
/// assert_eq!(s.fallback, Some(0.01));
/// assert_eq!(s.outputs, OUTPUT_CHOICES);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    /// The candidates (see [`valid_l2_grid`](super::valid_l2_grid)).
    pub grid: Vec<f64>,
    /// How many validation splits score each candidate.
    pub splits: NonZeroUsize,
    /// Ensemble members of each validation training (`None`: the
    /// training's own).
    pub members: Option<usize>,
    /// The λ to train with when the data cannot give a validation split
    /// (`None`: refuse with [`SearchError::NoValidation`]).
    pub fallback: Option<f64>,
    /// Output activations to choose from jointly with λ, earlier ones
    /// preferred on ties (the first is also the one a fallback trains
    /// with); empty: the training's own, not searched.
    pub outputs: Vec<OutputActivation>,
    /// Each validation training's share of the training's steps, in (0, 1]
    /// (at least one step): a short search ranks candidates at a fraction
    /// of the cost.
    pub budget: f64,
    /// How sure a search must be before it leaves the first candidate (the
    /// first output with the first λ): another is chosen only when its mean
    /// paired advantage over the splits exceeds `margin` standard errors of
    /// that advantage. 0 takes the best mean, as does a search of one split.
    pub margin: f64,
}

impl Search {
    /// The default search for the training `cfg`: [`Default`], without the
    /// output choice when `output_given` (the caller fixed the output
    /// activation) or when `cfg` is a linear reward (no hidden layer: the
    /// certificate's model class, which only a linear output keeps).
    ///
    /// ```
    /// use r4_train::train::Search;
    /// use r4_train::train::TrainConfig;
    /// let net = TrainConfig::recommended();
    /// let linear = TrainConfig { hidden: vec![], ..net.clone() };
    /// assert_eq!(Search::default_for(&net, false), Search::default());
    /// assert!(Search::default_for(&net, true).outputs.is_empty());
    /// assert!(Search::default_for(&linear, false).outputs.is_empty());
    /// ```
    pub fn default_for(cfg: &TrainConfig, output_given: bool) -> Self {
        let mut s = Self::default();
        if output_given || cfg.hidden.is_empty() {
            s.outputs.clear();
        }
        s
    }

    /// Runs the search for the training `cfg` on `data`: every validation
    /// training reports its steps to `progress`, `each` is called with each
    /// [`Scored`] as it is scored, and a set `stop` cancels the search. What
    /// training `cfg` on `data` would refuse ([`check_training`]) is refused
    /// first, before any validation training; so is an output activation the
    /// training refuses.
    ///
    /// ```
    /// use std::sync::atomic::AtomicBool;
    /// use r4_train::train::{OUTPUT_CHOICES, Search};
    /// use r4_train::train::TrainConfig;
    /// let cfg = TrainConfig { steps: 20, hidden: vec![8], ..TrainConfig::default() };
    /// let never = AtomicBool::new(false);
    /// let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
    /// // λ alone, on 5 splits.
    /// let l2_only = Search { outputs: vec![], splits: std::num::NonZeroUsize::new(5).unwrap(), ..Search::default() };
    /// let c = l2_only.run(&cfg, &ds, &|_, _, _| {}, &mut |_| {}, &never).unwrap();
    /// assert!(c.l2 == 0.01 || c.l2 == 0.1);
    /// assert_eq!((c.report["splits"].as_u64(), c.output), (Some(5), None));
    /// // The default: the output chosen with λ, 2 × 2 candidates on 2 splits,
    /// // each training half the steps.
    /// let mut n = 0;
    /// let c = Search::default().run(&cfg, &ds, &|_, _, _| {}, &mut |_| n += 1, &never).unwrap();
    /// assert_eq!((n, OUTPUT_CHOICES.contains(&c.output.unwrap())), (8, true));
    /// assert_eq!(c.report["validation_steps"].as_u64(), Some(10));
    /// // How decisive it was: the chosen candidate's lead over the next best.
    /// let next = &c.report["runner_up"];
    /// let lead = c.accuracy.unwrap() - next["accuracy"].as_f64().unwrap();
    /// assert!(lead >= 0.0 && (next["lead"].as_f64().unwrap() - lead).abs() < 1e-12);
    /// assert_eq!(c.apply(&cfg).output_activation, c.output.unwrap());
    /// // Two trajectories a class leave none for a validation split: the fallback.
    /// let (tiny, _) = r4_train::sim::arm::generate(6, 3, 0);
    /// let c = Search::default().run(&cfg, &tiny, &|_, _, _| {}, &mut |_| {}, &never).unwrap();
    /// assert_eq!((c.l2, c.output, c.skipped.is_some()), (0.01, Some(OUTPUT_CHOICES[0]), true));
    /// let strict = Search { fallback: None, ..Search::default() };
    /// assert!(strict.run(&cfg, &tiny, &|_, _, _| {}, &mut |_| {}, &never).is_err());
    /// ```
    pub fn run(
        &self,
        cfg: &TrainConfig,
        data: &Dataset,
        progress: Progress<'_>,
        each: &mut dyn FnMut(&Scored),
        stop: &AtomicBool,
    ) -> Result<Choice, SearchError> {
        let search = self;
        // The final training's own refusals come before any search training.
        check_training(cfg, data, None)?;
        let candidates = output_candidates(&search.outputs);
        let with = |o: Option<OutputActivation>| with_output(cfg, o);
        for &o in &candidates {
            check_training(&with(o), data, None)?;
        }
        let members = search.members_of(cfg);
        if search.single() {
            let why = SingleCandidate { l2: search.grid[0] }.to_string();
            return Ok(skipped(search, members, candidates[0], search.grid[0], why));
        }
        // Each output's (λ, mean accuracy) over the grid, and each
        // candidate's accuracy on every split (row, λ index, split).
        let mut rows: Vec<OutputScores> = Vec::new();
        let (k, g) = (search.splits.get(), search.grid.len());
        let mut by_split = vec![0.0f64; candidates.len() * g * k];
        for (row, &o) in candidates.iter().enumerate() {
            let scfg = search.validation_cfg(&with(o));
            let scores = validation_scores(
                &scfg,
                data,
                Knob::L2,
                &search.grid,
                search.splits,
                progress,
                &mut |split, l2, accuracy| {
                    if let Some(j) = search.grid.iter().position(|&x| x == l2) {
                        by_split[(row * g + j) * k + split] = accuracy;
                    }
                    each(&Scored {
                        split,
                        output: o,
                        l2,
                        accuracy,
                    })
                },
                stop,
            );
            match scores {
                Ok(scores) => rows.push((o, scores)),
                Err(e @ SearchError::NoValidation { .. }) => {
                    return fall_back(search, members, candidates[0], e);
                }
                Err(e) => return Err(e),
            }
        }
        let (best_row, best_l2, best_acc) = best_pair(&rows).ok_or(SearchError::EmptyGrid)?;
        let best_j = search.grid.iter().position(|&x| x == best_l2).unwrap_or(0);
        let split_scores =
            |row: usize, j: usize| &by_split[(row * g + j) * k..(row * g + j + 1) * k];
        let margin = paired_margin(split_scores(best_row, best_j), split_scores(0, 0));
        // The first candidate stands unless the best beats it by more than
        // the margin.
        let keep_first = (best_row, best_j) != (0, 0)
            && search.margin > 0.0
            && margin.is_some_and(|(adv, se)| adv <= search.margin * se);
        let (row, l2, acc) = if keep_first {
            (0, search.grid[0], rows[0].1[0].1)
        } else {
            (best_row, best_l2, best_acc)
        };
        let (output, scores) = &rows[row];
        let mut report = choice_json(scores, search.splits, members);
        // `chosen` is what trains, which the margin may have kept first.
        report["chosen"] = serde_json::json!(l2);
        report["validation_steps"] = serde_json::json!(search.validation_steps(cfg.steps));
        report["best_mean"] = serde_json::json!({
            "l2": best_l2,
            "output": rows[best_row].0.map(|o| o.name()),
            "accuracy": best_acc,
        });
        // Every candidate's accuracy on every split: [output][λ][split].
        report["validation_accuracy_by_split"] = serde_json::json!(
            (0..candidates.len())
                .map(|r| (0..g)
                    .map(|j| split_scores(r, j).to_vec())
                    .collect::<Vec<_>>())
                .collect::<Vec<_>>()
        );
        if let Some((r, l2_next, acc_next)) = runner_up(&rows, row, l2) {
            report["runner_up"] = serde_json::json!({
                "l2": l2_next,
                "output": rows[r].0.map(|o| o.name()),
                "accuracy": acc_next,
                "lead": acc - acc_next,
            });
        }
        if let Some((adv, se)) = margin {
            report["margin"] = serde_json::json!({
                "z": search.margin,
                "advantage": adv,
                "standard_error": se,
                "kept_first": keep_first,
            });
        }
        if let Some(o) = output {
            output_json(&mut report, search, *o);
            let by: serde_json::Map<String, serde_json::Value> = rows
                .iter()
                .filter_map(|(o, s)| {
                    o.map(|o| {
                        (
                            o.name().to_string(),
                            serde_json::json!(s.iter().map(|s| s.1).collect::<Vec<_>>()),
                        )
                    })
                })
                .collect();
            report["validation_accuracy_by_output"] = serde_json::Value::Object(by);
        }
        Ok(Choice {
            l2,
            output: *output,
            accuracy: Some(acc),
            report,
            skipped: None,
        })
    }

    /// The steps of each validation training of a training of `steps`
    /// steps: [`Search::budget`] of them, at least one.
    ///
    /// ```
    /// use r4_train::train::Search;
    /// let short = Search { budget: 0.25, ..Search::default() };
    /// assert_eq!((short.validation_steps(1500), short.validation_steps(2)), (375, 1));
    /// ```
    pub fn validation_steps(&self, steps: usize) -> usize {
        ((steps as f64 * self.budget).round() as usize).clamp(1, steps.max(1))
    }

    /// `cfg` as the search's validation trainings train it: its members
    /// and its share of the steps.
    pub fn validation_cfg(&self, cfg: &TrainConfig) -> TrainConfig {
        let mut c = search_cfg(cfg, self.members);
        c.steps = self.validation_steps(cfg.steps);
        c.eval_every = c.eval_every.min(c.steps).max(1);
        c
    }

    /// Whether there is one candidate alone (one λ, at most one output):
    /// then nothing is searched, and the candidate trains at once.
    ///
    /// ```
    /// use r4_train::train::Search;
    /// let one = Search { grid: vec![0.1], outputs: vec![], ..Search::default() };
    /// assert!(one.single() && !Search::default().single());
    /// assert_eq!(one.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 0);
    /// ```
    pub fn single(&self) -> bool {
        self.grid.len() == 1 && self.outputs.len() <= 1
    }

    /// The ensemble members of each validation training of `cfg`.
    ///
    /// ```
    /// use r4_train::train::Search;
    /// use r4_train::train::TrainConfig;
    /// let own = Search { members: None, ..Search::default() };
    /// assert_eq!((Search::default().members_of(&TrainConfig::default()), own.members_of(&TrainConfig::default())), (1, 4));
    /// ```
    pub fn members_of(&self, cfg: &TrainConfig) -> usize {
        self.members.unwrap_or(cfg.ensemble)
    }

    /// How many validation trainings the search runs on `data`: one per
    /// candidate and split, or none when the data are too small for a
    /// validation split (then it falls back, or refuses).
    ///
    /// ```
    /// use r4_train::train::Search;
    /// // 2 outputs × 2 λ × 2 splits.
    /// let s = Search::default();
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 8);
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(6, 3, 0).0), 0);
    /// // λ alone: half as many.
    /// let l2_only = Search { outputs: vec![], ..Search::default() };
    /// assert_eq!(l2_only.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 4);
    /// ```
    pub fn trainings(&self, data: &Dataset) -> usize {
        let (_, val) = stratified_split(data, VALIDATION_FRAC, 0);
        if !self.single() && holds_two_classes(&data.subset(&val)) {
            self.grid.len() * self.splits.get() * self.outputs.len().max(1)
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
    /// use r4_train::train::Search;
    /// use r4_train::train::TrainConfig;
    /// let cfg = TrainConfig { steps: 100, ..TrainConfig::recommended() };
    /// let data = r4_train::sim::arm::generate(60, 3, 0).0;
    /// // 8 single-member trainings of half the 100 steps.
    /// assert_eq!(Search::default().steps(&cfg, &data), 8 * 50);
    /// ```
    pub fn steps(&self, cfg: &TrainConfig, data: &Dataset) -> usize {
        self.trainings(data) * self.members_of(cfg) * self.validation_steps(cfg.steps)
    }
}

impl Default for Search {
    fn default() -> Self {
        Self {
            grid: DEFAULT_L2_GRID.to_vec(),
            splits: NonZeroUsize::new(DEFAULT_L2_SPLITS).unwrap_or(NonZeroUsize::MIN),
            members: Some(DEFAULT_L2_MEMBERS),
            fallback: Some(DEFAULT_L2_GRID[0]),
            outputs: OUTPUT_CHOICES.to_vec(),
            budget: DEFAULT_BUDGET,
            margin: DEFAULT_MARGIN,
        }
    }
}

/// Whether `outputs` is a usable list of output activations for a search:
/// none listed twice (what `--output-choose`, `r4 studio --output-choose` and
/// Python's `output_choose` accept; empty means the output is not searched).
///
/// ```
/// use r4_infer::OutputActivation::{Linear, Softplus};
/// use r4_train::train::valid_outputs;
/// assert!(valid_outputs(&[Linear, Softplus]) && valid_outputs(&[]));
/// assert!(!valid_outputs(&[Linear, Softplus, Linear]));
/// ```
pub fn valid_outputs(outputs: &[OutputActivation]) -> bool {
    (1..outputs.len()).all(|i| !outputs[..i].contains(&outputs[i]))
}

/// One validation score of a search, as [`Search::run`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    /// The validation split (0-based).
    pub split: usize,
    /// The candidate output activation (`None` when the search does not
    /// choose one).
    pub output: Option<OutputActivation>,
    /// The candidate λ.
    pub l2: f64,
    /// Its pairwise accuracy on the split's validation part.
    pub accuracy: f64,
}

/// The line front ends show as a validation training of a search is scored
/// (`each` of [`Search::run`]) when the search has `splits` splits: the split
/// (left out when there is one), the candidate output when the search
/// chooses one, λ and the accuracy.
///
/// ```
/// use r4_infer::OutputActivation;
/// use r4_train::train::{Scored, score_line};
/// let s = Scored { split: 1, output: None, l2: 0.1, accuracy: 0.99504 };
/// assert_eq!(score_line(&s, 5), "split 2/5, λ = 0.1: validation pairwise accuracy 0.9950");
/// let s = Scored { split: 0, output: Some(OutputActivation::Softplus), l2: 0.01, accuracy: 1.0 };
/// assert_eq!(score_line(&s, 1), "softplus output, λ = 0.01: validation pairwise accuracy 1.0000");
/// ```
pub fn score_line(s: &Scored, splits: usize) -> String {
    let which = if splits == 1 {
        String::new()
    } else {
        format!("split {}/{splits}, ", s.split + 1)
    };
    let output = match s.output {
        Some(o) => format!("{} output, ", o.name()),
        None => String::new(),
    };
    format!(
        "{which}{output}λ = {}: validation pairwise accuracy {:.4}",
        s.l2, s.accuracy
    )
}

/// The outcome of an [`Search`]: the λ (and output activation) to train
/// with and its record for the training report.
#[derive(Debug, Clone, PartialEq)]
pub struct Choice {
    /// The λ chosen, or the fallback.
    pub l2: f64,
    /// The output activation chosen (the first of the search's `outputs`
    /// when it fell back); `None` when the search does not choose one.
    pub output: Option<OutputActivation>,
    /// Its mean validation accuracy (`None` when the search fell back).
    pub accuracy: Option<f64>,
    /// [`choice_json`]'s record; when the search fell back, `chosen` is the
    /// fallback, the accuracies are empty and `skipped` says why. A search
    /// over outputs adds `outputs` (their names), `chosen_output` and
    /// `validation_accuracy_by_output` (each output's accuracies over
    /// `grid`), and `validation_accuracy` is the chosen output's.
    pub report: serde_json::Value,
    /// Why nothing was scored, when it fell back (the data were too small
    /// for a validation split) or had one candidate alone.
    pub skipped: Option<String>,
}

impl Choice {
    /// `cfg` with the chosen λ and, when the search chose one, output
    /// activation: what trains on all of the data.
    ///
    /// ```
    /// use r4_infer::OutputActivation;
    /// use r4_train::train::Choice;
    /// use r4_train::train::TrainConfig;
    /// let c = Choice { l2: 0.1, output: Some(OutputActivation::Softplus), accuracy: None, report: serde_json::Value::Null, skipped: None };
    /// let cfg = c.apply(&TrainConfig::recommended());
    /// assert_eq!((cfg.l2, cfg.output_activation), (0.1, OutputActivation::Softplus));
    /// ```
    pub fn apply(&self, cfg: &TrainConfig) -> TrainConfig {
        with_output(&Knob::L2.set(cfg, self.l2), self.output)
    }
}

/// The report's `outputs` (the search's candidates) and `chosen_output`.
fn output_json(report: &mut serde_json::Value, search: &Search, chosen: OutputActivation) {
    report["outputs"] =
        serde_json::json!(search.outputs.iter().map(|o| o.name()).collect::<Vec<_>>());
    report["chosen_output"] = serde_json::json!(chosen.name());
}

/// The output activations a search over `outputs` scores, in order: each of
/// them, or `None` alone (the training's own output) when `outputs` is empty.
pub(crate) fn output_candidates(outputs: &[OutputActivation]) -> Vec<Option<OutputActivation>> {
    if outputs.is_empty() {
        vec![None]
    } else {
        outputs.iter().copied().map(Some).collect()
    }
}

/// `cfg` with the candidate output activation `output` (unchanged for
/// `None`).
pub(crate) fn with_output(cfg: &TrainConfig, output: Option<OutputActivation>) -> TrainConfig {
    let mut c = cfg.clone();
    if let Some(o) = output {
        c.output_activation = o;
    }
    c
}

/// The choice when the data are too small for a validation split: the
/// search's fallback λ (and first output), or the refusal `e` without one.
fn fall_back(
    search: &Search,
    members: usize,
    output: Option<OutputActivation>,
    e: SearchError,
) -> Result<Choice, SearchError> {
    let Some(l2) = search.fallback else {
        return Err(e);
    };
    Ok(skipped(search, members, output, l2, e.to_string()))
}

/// Why a search with one candidate trains it without scoring it.
struct SingleCandidate {
    l2: f64,
}

impl std::fmt::Display for SingleCandidate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "one candidate (λ = {}): nothing to choose, so no validation training",
            self.l2
        )
    }
}

/// The choice of a search that did not score: `l2` (and `output`), with
/// `why` in the report's `skipped`.
fn skipped(
    search: &Search,
    members: usize,
    output: Option<OutputActivation>,
    l2: f64,
    why: String,
) -> Choice {
    let mut report = choice_json(&[], search.splits, members);
    report["grid"] = serde_json::json!(search.grid);
    report["chosen"] = serde_json::json!(l2);
    report["skipped"] = serde_json::json!(why);
    if let Some(o) = output {
        output_json(&mut report, search, o);
    }
    Choice {
        l2,
        output,
        accuracy: None,
        report,
        skipped: Some(why),
    }
}
