//! The search that `r4 train`, the studio and Python's `r4.train` run
//! before a training: candidates (λ, and optionally the output activation)
//! scored on validation splits of the training data
//! ([`validation_scores`](super::validation_scores)), halved over two rungs
//! (`halving.rs`), the best then trained on all of it.

use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;

use r4_infer::OutputActivation;

use super::choice::{
    Choice, Scored, SingleCandidate, fall_back, output_candidates, output_json, skipped,
    with_output,
};
use super::compare::{OutputScores, best_pair, paired_margin, runner_up};
use super::error::SearchError;
use super::halving::{first_rung, halving_scores, mean};
use super::validation::{
    Knob, VALIDATION_FRAC, choice_json, holds_two_classes, search_cfg, search_workers,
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

/// The default number of candidates successive halving keeps: all of them
/// train half their validation steps, the best two the rest.
pub const DEFAULT_KEEP: usize = 2;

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
/// the training's steps, halved (every candidate to a quarter, the best two
/// on to half, [`Search::keep`]), the best mean taken, λ = 0.01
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
/// assert_eq!((s.budget, s.margin, s.keep), (0.5, 0.0, 2));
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
    /// Successive halving: every candidate trains to half its validation
    /// steps (the first rung), the `keep` best by mean accuracy over the
    /// splits then train on from there to the full steps, and only they are
    /// scored there (a kept candidate's final score is the one it gets
    /// without halving). 0, or at least the number of candidates: no
    /// halving, every candidate trains the full steps.
    pub keep: usize,
    /// Whether `outputs` are scored also on data whose trajectories all have
    /// one length. By default (`false`) they are not: there every output but
    /// the first is dropped ([`Search::on_data`]), because ratings of
    /// trajectories of one length cannot tell a per-step offset apart (it
    /// moves every return alike), and softplus's positivity adds nothing but
    /// one; in the policy grid such offsets trained worse policies
    /// (`docs/experiments.md`, "Softplus on trajectories of one length").
    /// `--output-choose` (Python's `output_choose`) sets it.
    pub outputs_on_equal_lengths: bool,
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

    /// The length every trajectory of `data` has, when they all have one
    /// (`None` for none, or for several lengths).
    ///
    /// ```
    /// use r4_train::train::Search;
    /// let (arm, _) = r4_train::sim::arm::generate(10, 3, 0);
    /// assert_eq!(Search::one_length(&arm), Some(arm.traj_len(0)));
    /// ```
    pub fn one_length(data: &Dataset) -> Option<usize> {
        let first = (!data.is_empty()).then(|| data.traj_len(0))?;
        (1..data.len())
            .all(|i| data.traj_len(i) == first)
            .then_some(first)
    }

    /// Whether this search, on `data`, drops its output choice: it has more
    /// than one output, [`Search::outputs_on_equal_lengths`] is off and every
    /// trajectory of `data` has one length (returned).
    pub fn drops_outputs(&self, data: &Dataset) -> Option<usize> {
        if self.outputs.len() > 1 && !self.outputs_on_equal_lengths {
            Self::one_length(data)
        } else {
            None
        }
    }

    /// The search this one runs on `data`: itself, or, where it drops its
    /// output choice ([`Search::drops_outputs`]), itself with the first
    /// output alone (linear, for the default).
    ///
    /// ```
    /// use r4_infer::OutputActivation;
    /// use r4_train::train::Search;
    /// let (arm, _) = r4_train::sim::arm::generate(60, 3, 0); // 60 trajectories of one length
    /// let s = Search::default().on_data(&arm);
    /// assert_eq!(s.outputs, [OutputActivation::Linear]);
    /// let asked = Search { outputs_on_equal_lengths: true, ..Search::default() };
    /// assert_eq!(asked.on_data(&arm).outputs.len(), 2);
    /// ```
    pub fn on_data(&self, data: &Dataset) -> Search {
        let mut s = self.clone();
        if self.drops_outputs(data).is_some() {
            s.outputs.truncate(1);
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
    /// // The default's output choice (which it scores only where lengths
    /// // differ; the arm's do not): 2 × 2 candidates on 2 splits, halved:
    /// // all 8 trainings to a quarter of the steps, the best 2 candidates'
    /// // 4 on to half of them.
    /// let joint = Search { outputs_on_equal_lengths: true, ..Search::default() };
    /// let mut n = 0;
    /// let c = joint.run(&cfg, &ds, &|_, _, _| {}, &mut |_| n += 1, &never).unwrap();
    /// assert_eq!((n, OUTPUT_CHOICES.contains(&c.output.unwrap())), (12, true));
    /// assert_eq!(c.report["validation_steps"].as_u64(), Some(10));
    /// assert_eq!(c.report["halving"]["rung_steps"], serde_json::json!([5, 10]));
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
        let mut choice = self.on_data(data).run_on(cfg, data, progress, each, stop)?;
        if let Some(length) = self.drops_outputs(data) {
            choice.report["outputs_dropped"] = serde_json::json!({
                "outputs": self.outputs[1..].iter().map(|o| o.name()).collect::<Vec<_>>(),
                "trajectory_length": length,
                "why": format!(
                    "every trajectory has {length} steps: ratings cannot tell a per-step offset apart, which is all a positive output adds (--output-choose scores it anyway)"
                ),
            });
        }
        Ok(choice)
    }

    /// [`Search::run`] with this search's outputs as they are.
    fn run_on(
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
        // Every (output, λ) candidate, output-major; trained on every split,
        // halved when the search keeps fewer than all of them.
        let (k, g) = (search.splits.get(), search.grid.len());
        let cfgs: Vec<TrainConfig> = candidates
            .iter()
            .flat_map(|&o| {
                let scfg = search.validation_cfg(&with(o));
                search.grid.iter().map(move |&l2| Knob::L2.set(&scfg, l2))
            })
            .collect();
        let workers = search_workers(&cfgs[0], data);
        let rung_steps = search.rung_steps(cfg.steps);
        let rungs = halving_scores(
            &cfgs,
            data,
            k,
            &rung_steps,
            search.keep,
            workers,
            g,
            progress,
            &mut |rung, split, c, accuracy| {
                each(&Scored {
                    split,
                    output: candidates[c / g],
                    l2: search.grid[c % g],
                    accuracy,
                    steps: rung_steps[rung],
                })
            },
            stop,
        );
        let rungs = match rungs {
            Ok(r) => r,
            Err(e @ SearchError::NoValidation { .. }) => {
                return fall_back(search, members, candidates[0], e);
            }
            Err(e) => return Err(e),
        };
        // Each output's (λ, mean accuracy at the last rung) over the grid
        // (NaN for a candidate the first rung dropped), and each candidate's
        // accuracy on every split.
        let last = rungs.last();
        let rows: Vec<OutputScores> = candidates
            .iter()
            .enumerate()
            .map(|(row, &o)| {
                let scores = (0..g)
                    .map(|j| (search.grid[j], mean(&last[row * g + j])))
                    .collect();
                (o, scores)
            })
            .collect();
        let (best_row, best_l2, best_acc) = best_pair(&rows).ok_or(SearchError::EmptyGrid)?;
        let best_j = search.grid.iter().position(|&x| x == best_l2).unwrap_or(0);
        let split_scores = |row: usize, j: usize| last[row * g + j].as_slice();
        // The margin over the first candidate, when it reached the last rung.
        let margin = paired_margin(split_scores(best_row, best_j), split_scores(0, 0))
            .filter(|(adv, _)| adv.is_finite());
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
        if rungs.steps.len() > 1 {
            // Every candidate's accuracy on every split at the first rung:
            // [output][λ][split], and which went on.
            let first = &rungs.by_split[0];
            report["halving"] = serde_json::json!({
                "keep": search.keep,
                "rung_steps": rungs.steps,
                "first_rung_accuracy_by_split": (0..candidates.len())
                    .map(|r| (0..g).map(|j| first[r * g + j].clone()).collect::<Vec<_>>())
                    .collect::<Vec<_>>(),
                "kept": (0..candidates.len() * g)
                    .filter(|&c| last[c].iter().all(|a| a.is_finite()))
                    .map(|c| serde_json::json!({
                        "output": candidates[c / g].map(|o| o.name()),
                        "l2": search.grid[c % g],
                    }))
                    .collect::<Vec<_>>(),
            });
        }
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
    /// // 2 outputs × 2 λ × 2 splits (scored although the arm's rollouts
    /// // all have one length).
    /// let s = Search { outputs_on_equal_lengths: true, ..Search::default() };
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 8);
    /// assert_eq!(s.trainings(&r4_train::sim::arm::generate(6, 3, 0).0), 0);
    /// // λ alone: half as many, as the default on rollouts of one length.
    /// let l2_only = Search { outputs: vec![], ..Search::default() };
    /// assert_eq!(l2_only.trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 4);
    /// assert_eq!(Search::default().trainings(&r4_train::sim::arm::generate(60, 3, 0).0), 4);
    /// ```
    pub fn trainings(&self, data: &Dataset) -> usize {
        let s = self.on_data(data);
        let (_, val) = stratified_split(data, VALIDATION_FRAC, 0);
        if !s.single() && holds_two_classes(&data.subset(&val)) {
            s.grid.len() * s.splits.get() * s.outputs.len().max(1)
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
    /// // Both outputs: 8 single-member trainings of a quarter of the 100
    /// // steps, then the best 2 candidates' 4 on to half of them.
    /// let joint = Search { outputs_on_equal_lengths: true, ..Search::default() };
    /// assert_eq!(joint.steps(&cfg, &data), 8 * 25 + 4 * 25);
    /// // Without halving: 8 trainings of half the steps.
    /// assert_eq!(Search { keep: 0, ..joint }.steps(&cfg, &data), 8 * 50);
    /// // The default on rollouts of one length: λ alone, 4 of half.
    /// assert_eq!(Search::default().steps(&cfg, &data), 4 * 50);
    /// ```
    pub fn steps(&self, cfg: &TrainConfig, data: &Dataset) -> usize {
        let s = self.on_data(data);
        let trainings = s.trainings(data);
        let rungs = s.rung_steps(cfg.steps);
        let per = s.members_of(cfg);
        match rungs[..] {
            [first, full] => {
                let kept = trainings / s.candidates() * s.keep;
                per * (trainings * first + kept * (full - first))
            }
            _ => trainings * per * rungs[0],
        }
    }

    /// How many (output, λ) candidates the search scores.
    pub fn candidates(&self) -> usize {
        self.grid.len() * self.outputs.len().max(1)
    }

    /// The validation steps of each rung of the search before a training of
    /// `steps` steps: half of [`Search::validation_steps`] then all of them
    /// when it halves ([`Search::keep`] keeps fewer than all candidates and
    /// a half step exists), else the validation steps alone.
    ///
    /// ```
    /// use r4_train::train::Search;
    /// assert_eq!(Search::default().rung_steps(1500), [375, 750]);
    /// assert_eq!(Search { keep: 4, ..Search::default() }.rung_steps(1500), [750]);
    /// assert_eq!(Search::default().rung_steps(2), [1]);
    /// ```
    pub fn rung_steps(&self, steps: usize) -> Vec<usize> {
        let full = self.validation_steps(steps);
        if self.keep > 0 && self.keep < self.candidates() && first_rung(full) < full {
            vec![first_rung(full), full]
        } else {
            vec![full]
        }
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
            keep: DEFAULT_KEEP,
            outputs_on_equal_lengths: false,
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
