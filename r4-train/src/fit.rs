//! One recipe, one fit: the path every front end trains through (`r4
//! train`, `r4 demo`, the studio's Train button and Python's `r4.train`).
//!
//! ```text
//! Recipe { train: TrainConfig, search: Option<Search> }   (Recipe::default(): what r4 ships)
//!   ─validate─> fit(&recipe, &data, test, &observer, &stop)
//!      ├─ check_training    every refusal of the final training, before any work
//!      ├─ Search::run       λ (and the output activation) on validation splits   [search: Some]
//!      ├─ train_with_stop   the ensemble on all of `data`, with the choice applied
//!      └─ finish            the model file's bytes, metrics through the deployment path
//!   ─> Fitted { trained, finished, train (as trained), choice, search_seconds }
//! ```
//!
//! A front end maps its arguments to a [`Recipe`] (with
//! [`Recipe::from_options`] for the λ and output options every front end
//! shares) and passes an [`Observer`] for progress; it never drives the
//! search or the training itself. The same recipe, data, seed and thread
//! count give the same model bytes through every front end.
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use r4_train::fit::{Recipe, fit};
//! use r4_train::train::TrainConfig;
//! let (data, _) = r4_train::sim::arm::generate(60, 3, 0);
//! let mut recipe = Recipe::default();
//! recipe.train = TrainConfig { steps: 20, hidden: vec![8], ensemble: 2, ..recipe.train };
//! recipe.validate()?;
//! let fitted = fit(&recipe, &data, None, &(), &AtomicBool::new(false))?;
//! let choice = fitted.choice.as_ref().unwrap();
//! assert_eq!(fitted.train.l2, choice.l2);
//! assert!(fitted.report()["l2_choice"]["chosen"].is_number());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::num::NonZeroUsize;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use r4_infer::OutputActivation;

use crate::data::Dataset;
use crate::reward_stats::RewardStats;

// The message of an `l2_members` refusal names the limit.
const _: () = assert!(r4_infer::MAX_MEMBERS == 256);
use crate::train::{
    Choice, ConfigError, DEFAULT_L2_MEMBERS, Finished, Scored, Search, SearchError, TrainConfig,
    TrainError, Trained, check_training, finish, report_json, train_with_stop, valid_l2_grid,
    valid_outputs, valid_search_members,
};

/// Everything a fit needs: the training's settings (loss, network,
/// optimiser, ensemble, λ and output when fixed) and, when λ is chosen, the
/// search.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// The training's settings; with a search, its λ and (when the search
    /// chooses one) output activation are replaced by the choice.
    pub train: TrainConfig,
    /// The λ (and output) search; `None` trains `train` as it is.
    pub search: Option<Search>,
}

impl Default for Recipe {
    /// What `r4 train` does with no options: [`TrainConfig::recommended`]
    /// (R4 with a Bradley–Terry term, 4 members) with λ and the output
    /// activation chosen by [`Search::default`].
    ///
    /// ```
    /// use r4_train::fit::Recipe;
    /// use r4_train::train::{Loss, Search};
    /// let r = Recipe::default();
    /// assert_eq!((r.train.loss, r.search), (Loss::RmseBt, Some(Search::default())));
    /// ```
    fn default() -> Self {
        let train = TrainConfig::recommended();
        Self {
            search: Some(Search::default_for(&train, false)),
            train,
        }
    }
}

/// The λ and output options every front end shares, as given (`None`: not
/// given). Their names are the library's field names, which front ends
/// spell their own way (`l2_choose` is `--l2-choose` on the command line).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchOptions {
    /// A fixed L2 penalty λ: no search.
    pub l2: Option<f64>,
    /// The λ candidates of the search (default [`crate::train::DEFAULT_L2_GRID`]).
    pub l2_choose: Option<Vec<f64>>,
    /// Validation splits that score each candidate.
    pub l2_splits: Option<usize>,
    /// Ensemble members of each validation training.
    pub l2_members: Option<usize>,
    /// Each validation training's share of the steps ([`Search::budget`]).
    pub l2_budget: Option<f64>,
    /// The margin, in standard errors, for leaving the first candidate
    /// ([`Search::margin`]).
    pub l2_margin: Option<f64>,
    /// How many candidates successive halving keeps ([`Search::keep`]; 0:
    /// no halving).
    pub l2_keep: Option<usize>,
    /// A fixed output activation.
    pub output_activation: Option<OutputActivation>,
    /// Output activations to choose from jointly with λ.
    pub output_choose: Option<Vec<OutputActivation>>,
}

impl Recipe {
    /// `train` as it is, with no search.
    pub fn fixed(train: TrainConfig) -> Self {
        Self {
            train,
            search: None,
        }
    }

    /// The recipe `train` and the shared options `o` describe: a fixed λ
    /// (`o.l2`, with a linear output unless one is given) trains at once;
    /// without one λ is chosen, from `o.l2_choose` (refused on data too small
    /// for a validation split) or from the default grid (which falls back to
    /// its first value there), and the output activation with it unless it
    /// was given or the reward is linear. `train`'s own λ and output are
    /// replaced. Conflicting or invalid options are refused, by field name.
    ///
    /// ```
    /// use r4_infer::OutputActivation;
    /// use r4_train::fit::{Recipe, SearchOptions};
    /// use r4_train::train::TrainConfig;
    /// let cfg = TrainConfig::recommended();
    /// assert_eq!(Recipe::from_options(cfg.clone(), &SearchOptions::default())?, Recipe::default());
    /// let fixed = Recipe::from_options(cfg.clone(), &SearchOptions { l2: Some(0.1), ..Default::default() })?;
    /// assert_eq!((fixed.search, fixed.train.l2, fixed.train.output_activation), (None, 0.1, OutputActivation::Linear));
    /// let both = SearchOptions { l2: Some(0.1), l2_choose: Some(vec![0.0]), ..Default::default() };
    /// let e = Recipe::from_options(cfg, &both).unwrap_err();
    /// assert_eq!(e.to_string(), "give `l2` (a fixed λ) or `l2_choose` (a search for λ), not both");
    /// # Ok::<(), r4_train::train::ConfigError>(())
    /// ```
    pub fn from_options(mut train: TrainConfig, o: &SearchOptions) -> Result<Self, ConfigError> {
        if o.l2.is_some() {
            for (given, field) in [
                (o.l2_choose.is_some(), "l2_choose"),
                (o.l2_splits.is_some(), "l2_splits"),
                (o.l2_members.is_some(), "l2_members"),
                (o.l2_budget.is_some(), "l2_budget"),
                (o.l2_margin.is_some(), "l2_margin"),
                (o.l2_keep.is_some(), "l2_keep"),
                (o.output_choose.is_some(), "output_choose"),
            ] {
                if given {
                    return Err(ConfigError::Conflict {
                        fixed: "l2",
                        fixed_is: "a fixed λ",
                        search: field,
                        search_is: "a search for λ",
                    });
                }
            }
        }
        if o.output_choose.as_ref().is_some_and(Vec::is_empty) {
            return Err(ConfigError::Search {
                field: "output_choose",
                why: "must list at least one output activation",
            });
        }
        if o.output_activation.is_some() && o.output_choose.is_some() {
            return Err(ConfigError::Conflict {
                fixed: "output_activation",
                fixed_is: "a fixed output",
                search: "output_choose",
                search_is: "a search for it",
            });
        }
        train.output_activation = o.output_activation.unwrap_or(OutputActivation::Linear);
        if let Some(l2) = o.l2 {
            train.l2 = l2;
            return Ok(Self::fixed(train));
        }
        train.l2 = 0.0;
        let d = Search::default();
        let splits = match o.l2_splits {
            None => d.splits,
            Some(n) => NonZeroUsize::new(n).ok_or(ConfigError::OutOfRange {
                field: "l2_splits",
                value: n as f64,
                expected: "at least 1",
            })?,
        };
        let search = Search {
            fallback: if o.l2_choose.is_some() {
                None
            } else {
                d.fallback
            },
            grid: o.l2_choose.clone().unwrap_or(d.grid),
            splits,
            members: Some(o.l2_members.unwrap_or(DEFAULT_L2_MEMBERS)),
            outputs: match &o.output_choose {
                Some(list) => list.clone(),
                None => Search::default_for(&train, o.output_activation.is_some()).outputs,
            },
            budget: o.l2_budget.unwrap_or(d.budget),
            margin: o.l2_margin.unwrap_or(d.margin),
            keep: o.l2_keep.unwrap_or(d.keep),
            // Outputs the caller listed are scored whatever the lengths.
            outputs_on_equal_lengths: o.output_choose.is_some(),
        };
        Ok(Self {
            train,
            search: Some(search),
        })
    }

    /// Checks every setting before any work: the training's
    /// ([`TrainConfig::validate`]) and the search's, each refusal naming its
    /// field (`l2_choose`, `l2_members`, `output_choose`).
    ///
    /// ```
    /// use r4_train::fit::Recipe;
    /// let mut r = Recipe::default();
    /// assert!(r.validate().is_ok());
    /// r.search.as_mut().unwrap().grid = vec![-1.0];
    /// assert!(r.validate().unwrap_err().to_string().contains("`l2_choose`"));
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.train.validate()?;
        let Some(s) = &self.search else {
            return Ok(());
        };
        if !valid_l2_grid(&s.grid) {
            return Err(ConfigError::Search {
                field: "l2_choose",
                why: "must list finite penalties >= 0, at least one",
            });
        }
        if !(s.budget > 0.0 && s.budget <= 1.0) {
            return Err(ConfigError::OutOfRange {
                field: "l2_budget",
                value: s.budget,
                expected: "a share of the steps in (0, 1]",
            });
        }
        if !(s.margin.is_finite() && s.margin >= 0.0) {
            return Err(ConfigError::OutOfRange {
                field: "l2_margin",
                value: s.margin,
                expected: "a finite number of standard errors >= 0",
            });
        }
        if !valid_outputs(&s.outputs) {
            return Err(ConfigError::Search {
                field: "output_choose",
                why: "lists an output twice",
            });
        }
        if let Some(m) = s.members
            && !valid_search_members(m)
        {
            return Err(ConfigError::OutOfRange {
                field: "l2_members",
                value: m as f64,
                expected: "1 to 256 (r4_infer::MAX_MEMBERS)",
            });
        }
        Ok(())
    }

    /// The optimiser steps a fit of this recipe on `data` reports in all
    /// (the search's trainings, then the final one): what progress counts
    /// against.
    ///
    /// ```
    /// use r4_train::fit::Recipe;
    /// let data = r4_train::sim::arm::generate(60, 3, 0).0;
    /// let r = Recipe::default();
    /// // The arm's rollouts all have one length: λ alone (a linear output),
    /// // 2 λ × 2 splits of one member and 750 steps, then 4 members of 1500.
    /// assert_eq!(r.total_steps(&data), 4 * 750 + 4 * 1500);
    /// ```
    pub fn total_steps(&self, data: &Dataset) -> usize {
        self.search_steps(data) + self.train.steps * self.train.ensemble
    }

    /// The optimiser steps the search takes on `data` (0 without one, or on
    /// data too small for a validation split).
    pub fn search_steps(&self, data: &Dataset) -> usize {
        self.search
            .as_ref()
            .map_or(0, |s| s.steps(&self.train, data))
    }
}

/// What a fit tells its front end as it goes. Every method has an empty
/// default; `()` observes nothing. Steps come from worker threads.
pub trait Observer: Sync {
    /// One optimiser step of one member, of a search training or of the
    /// final training (`message` is non-empty at evaluations).
    fn step(&self, member: usize, step: usize, message: &str) {
        let _ = (member, step, message);
    }
    /// The search starts: `trainings` validation trainings of `members`
    /// members each (0 when the data are too small: it falls back).
    fn search_started(&self, search: &Search, trainings: usize, members: usize) {
        let _ = (search, trainings, members);
    }
    /// A validation training was scored (`splits`: the search's splits).
    fn scored(&self, scored: &Scored, splits: usize) {
        let _ = (scored, splits);
    }
    /// The search's outcome: a choice, or its fallback
    /// ([`Choice::skipped`]).
    fn chosen(&self, choice: &Choice) {
        let _ = choice;
    }
    /// The final training starts with `cfg` (λ and output as chosen).
    fn training_started(&self, cfg: &TrainConfig) {
        let _ = cfg;
    }
}

impl Observer for () {}

/// A finished fit.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The trained ensemble: parameters, spec, history, timings.
    pub trained: Trained,
    /// The model file's bytes and the metrics computed from them.
    pub finished: Finished,
    /// The settings the final training used (λ and output as chosen).
    pub train: TrainConfig,
    /// The search's choice, when the recipe had a search.
    pub choice: Option<Choice>,
    /// Wall-clock seconds of the search, when there was one.
    pub search_seconds: Option<f64>,
    /// The learned per-step reward on `data`: mean, spread, share positive,
    /// correlation of returns with length, and what they warn of.
    pub reward: RewardStats,
}

impl Fitted {
    /// The model file.
    pub fn bytes(&self) -> &[u8] {
        &self.finished.bytes
    }

    /// The report every front end writes ([`report_json`]) with the search's
    /// record (`l2_choice`) and time (`search_seconds`) when there was one,
    /// and the learned reward's statistics (`reward_stats`);
    /// `data`, `test` and `model` are null for front ends with files to
    /// fill in.
    pub fn report(&self) -> serde_json::Value {
        let mut r = report_json(&self.trained, &self.finished);
        if let Some(c) = &self.choice {
            r["l2_choice"] = c.report.clone();
            r["search_seconds"] = serde_json::json!(self.search_seconds);
        }
        r["reward_stats"] = self.reward.json();
        r
    }
}

/// Fits `recipe` to `data`: refusals first (every one the final training
/// would make, so nothing is searched in vain), then the search, then the
/// ensemble on all of `data` with the choice, then the model file and its
/// metrics on `data` and `test` (which is never used for a choice). A set
/// `stop` cancels the fit ([`crate::train::TrainError::Cancelled`]).
pub fn fit(
    recipe: &Recipe,
    data: &Dataset,
    test: Option<&Dataset>,
    observer: &dyn Observer,
    stop: &AtomicBool,
) -> Result<Fitted, SearchError> {
    recipe
        .validate()
        .map_err(|e| SearchError::Train(e.into()))?;
    let cfg = &recipe.train;
    check_training(cfg, data, test)?;
    let progress = |m: usize, s: usize, msg: &str| observer.step(m, s, msg);
    let (train, choice, search_seconds) = match &recipe.search {
        None => (cfg.clone(), None, None),
        Some(search) => {
            let t0 = Instant::now();
            observer.search_started(
                &search.on_data(data),
                search.trainings(data),
                search.members_of(cfg),
            );
            let k = search.splits.get();
            let choice = search.run(cfg, data, &progress, &mut |s| observer.scored(s, k), stop)?;
            observer.chosen(&choice);
            (
                choice.apply(cfg),
                Some(choice),
                Some(t0.elapsed().as_secs_f64()),
            )
        }
    };
    observer.training_started(&train);
    let mut trained = train_with_stop(&train, data, test, &progress, stop)?;
    let mut finished = finish(&trained, data, test)?;
    let model = r4_infer::OwnedModel::from_bytes(&finished.bytes).map_err(TrainError::from)?;
    let reward = RewardStats::on(&model.model(), data, train.threads).map_err(TrainError::from)?;
    // The model file records them too (`r4 inspect`, `Model.info`).
    trained.spec.notes.reward = reward.record();
    finished.bytes = r4_infer::encode(&trained.parts()).map_err(TrainError::from)?;
    Ok(Fitted {
        trained,
        finished,
        train,
        choice,
        search_seconds,
        reward,
    })
}
