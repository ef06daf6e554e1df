//! Online feedback: learn from ratings gathered while a policy trains.
//!
//! ```text
//! policy ─> episodes ─> OnlineLearner::select_queries ─> teacher rates ─> OnlineLearner::add
//!    ^                                                                          │
//!    └──── relabel(replay buffer) <── OnlineLearner::train(steps) <─────────────┘
//!                     (FeedbackSchedule says when and how many to ask)
//! ```
//!
//! * **Incremental.** Rated (sub-)trajectories are added at any time. Only
//!   the classes rated so far take part, re-indexed in order: with ratings
//!   `{0, 2}` only, class 2 is the second of two. Network weights and the
//!   Adam state carry over between `train` calls. Input normalisation is
//!   computed from the labels at the first `train` call and then frozen, so
//!   the function a member computes never changes under it.
//! * **Query selection** ([`QueryStrategy::Stratified`], the R4 paper's). It
//!   looks at the most recent episodes (default 50) and sorts them by
//!   predicted return. About a third of the queries come from the
//!   lowest-predicted 30% and the rest from the top 70%. Within an episode it
//!   takes the highest-predicted window with probability 0.5 and a uniform
//!   window otherwise (length a parameter, default 50).
//!   [`QueryStrategy::Disagreement`] ranks candidate windows by the std of
//!   the ensemble members' returns instead.
//! * **Schedule** ([`FeedbackSchedule`]). It asks for labels at step 0, then
//!   after each gap of a list (the last gap repeats), until a total budget is
//!   spent.
//!
//! ```
//! use r4_train::online::{Episode, FeedbackSchedule, OnlineConfig, OnlineLearner};
//! use r4_train::train::TrainConfig;
//!
//! let cfg = OnlineConfig {
//!     train: TrainConfig { hidden: vec![8], ensemble: 2, batch: 4, ..TrainConfig::default() },
//!     segment_len: 5,
//!     ..OnlineConfig::default()
//! };
//! let mut learner = OnlineLearner::new(1, 1, cfg).unwrap();
//! let mut schedule = FeedbackSchedule::new(vec![10, 20], 4, 12).unwrap();
//! // Episodes of 10 steps whose reward is the observation.
//! let episodes: Vec<(Vec<f32>, Vec<f32>)> = (0..6)
//!     .map(|e| ((0..10).map(|t| (e * t) as f32 / 50.0).collect(), vec![0.0; 10]))
//!     .collect();
//! for step in 0..40 {
//!     let n = schedule.due(step);
//!     if n == 0 { continue; }
//!     let eps: Vec<Episode> = episodes.iter().map(|(o, a)| Episode { obs: o, act: a }).collect();
//!     for q in learner.select_queries(&eps, n) {
//!         let (o, a) = &episodes[q.episode];
//!         let seg = &o[q.start..q.start + q.len];
//!         let rating = if seg.iter().sum::<f32>() > 0.5 { 1 } else { 0 };
//!         learner.add(seg, &a[q.start..q.start + q.len], rating).unwrap();
//!     }
//!     learner.train(20).unwrap();
//! }
//! assert_eq!(learner.labels(), 12);
//! let mut rewards = vec![0.0; 10];
//! learner.relabel(&episodes[0].0, &episodes[0].1, &mut rewards).unwrap();
//! ```

use r4_core::MlpShape;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::adam::Adam;
use crate::data::Dataset;
use crate::net;
use crate::sampler::Sampler;
use crate::train::{
    StepEngine, TrainConfig, TrainError, Trained, inputs, model_spec, normalization, sample_picks,
    step_inputs,
};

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

/// What can go wrong in the online loop.
#[derive(Debug, Clone, PartialEq)]
pub enum OnlineError {
    /// A setting is out of range.
    Config(String),
    /// A segment has the wrong number of values or a non-finite one.
    Segment(String),
    /// Training failed.
    Train(String),
}

impl std::fmt::Display for OnlineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Config(m) => write!(f, "online config: {m}"),
            Self::Segment(m) => write!(f, "segment: {m}"),
            Self::Train(m) => write!(f, "training: {m}"),
        }
    }
}

impl std::error::Error for OnlineError {}

impl From<TrainError> for OnlineError {
    fn from(e: TrainError) -> Self {
        Self::Train(e.0)
    }
}

/// When to ask for labels and how many: at step 0, then after each gap of
/// `gaps` (the last repeats), `per_round` at a time, `budget` in all.
///
/// ```
/// use r4_train::online::FeedbackSchedule;
/// let mut s = FeedbackSchedule::new(vec![2, 5], 3, 8).unwrap();
/// let asked: Vec<usize> = (0..20).map(|t| s.due(t)).collect();
/// // Rounds at steps 0, 2, 7 (then 12, ...), until 8 labels.
/// assert_eq!(&asked[..8], &[3, 0, 3, 0, 0, 0, 0, 2]);
/// assert_eq!(s.used(), 8);
/// assert_eq!(s.due(100), 0);
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FeedbackSchedule {
    gaps: Vec<usize>,
    per_round: usize,
    budget: usize,
    next_at: usize,
    round: usize,
    used: usize,
}

impl FeedbackSchedule {
    /// A schedule; every gap and `per_round` must be positive.
    pub fn new(gaps: Vec<usize>, per_round: usize, budget: usize) -> Result<Self, OnlineError> {
        if gaps.is_empty() || gaps.contains(&0) {
            return Err(OnlineError::Config(
                "feedback gaps must be a non-empty list of positive step counts".into(),
            ));
        }
        if per_round == 0 {
            return Err(OnlineError::Config(
                "labels per round must be positive".into(),
            ));
        }
        Ok(Self {
            gaps,
            per_round,
            budget,
            next_at: 0,
            round: 0,
            used: 0,
        })
    }

    /// Labels to ask for at `step` (0 when no round is due or the budget is
    /// spent). Steps must not decrease; a round missed by skipping steps is
    /// asked at the next call.
    pub fn due(&mut self, step: usize) -> usize {
        if self.used >= self.budget || step < self.next_at {
            return 0;
        }
        let n = self.per_round.min(self.budget - self.used);
        self.used += n;
        let gap = self.gaps[self.round.min(self.gaps.len() - 1)];
        self.round += 1;
        self.next_at = step + gap;
        n
    }

    /// Labels handed out so far.
    pub fn used(&self) -> usize {
        self.used
    }

    /// Labels left in the budget.
    pub fn remaining(&self) -> usize {
        self.budget - self.used
    }
}

/// One episode of a policy: `len × obs_dim` observations, `len × act_dim`
/// actions.
#[derive(Debug, Clone, Copy)]
pub struct Episode<'a> {
    /// Observations, row-major.
    pub obs: &'a [f32],
    /// Actions, row-major (empty when the learner is state-only and the
    /// policy has no actions).
    pub act: &'a [f32],
}

/// A window to rate: steps `start..start + len` of episode `episode` (an
/// index into the slice given to [`OnlineLearner::select_queries`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Query {
    /// Episode index.
    pub episode: usize,
    /// First step.
    pub start: usize,
    /// Steps.
    pub len: usize,
}

struct Member {
    params: Vec<f32>,
    adam: Adam,
    rng: ChaCha8Rng,
}

/// The incremental learner.
pub struct OnlineLearner {
    cfg: OnlineConfig,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    offsets: Vec<usize>,
    ratings: Vec<u32>,
    shape: MlpShape,
    members: Vec<Member>,
    norm: Option<(Vec<f32>, Vec<f32>)>,
    rng: ChaCha8Rng,
    steps_done: usize,
}

impl OnlineLearner {
    /// A learner for observations of `obs_dim` and actions of `act_dim`
    /// values (actions are ignored when `cfg.train.state_only`).
    pub fn new(obs_dim: usize, act_dim: usize, cfg: OnlineConfig) -> Result<Self, OnlineError> {
        let t = &cfg.train;
        if obs_dim == 0 {
            return Err(OnlineError::Config(
                "observations need at least one value".into(),
            ));
        }
        if !t.state_only && act_dim == 0 {
            return Err(OnlineError::Config(
                "no actions: set train.state_only".into(),
            ));
        }
        if cfg.segment_len == 0 || cfg.recent == 0 {
            return Err(OnlineError::Config(
                "segment length and recent episodes must be positive".into(),
            ));
        }
        for (name, v) in [
            ("low fraction", cfg.low_fraction),
            ("low share", cfg.low_share),
            ("best-window probability", cfg.best_window),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(OnlineError::Config(format!("{name} {v} is not in [0, 1]")));
            }
        }
        if t.batch == 0 || t.ensemble == 0 || t.per_class == 0 || !t.lr.is_finite() || t.lr <= 0.0 {
            return Err(OnlineError::Config(
                "batch, ensemble, per-class and learning rate must be positive".into(),
            ));
        }
        let d = obs_dim + if t.state_only { 0 } else { act_dim };
        let shape = MlpShape::new(d, &t.hidden).map_err(|e| OnlineError::Config(e.to_string()))?;
        let members = (0..t.ensemble)
            .map(|m| {
                let seed = t
                    .seed
                    .wrapping_add((m as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let params = net::init_params(&shape, &mut rng);
                Member {
                    adam: Adam::new(params.len(), t.lr, t.l2),
                    params,
                    rng,
                }
            })
            .collect();
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(t.seed ^ 0x0071_7E5E_1EC7),
            cfg,
            obs_dim,
            act_dim,
            obs: Vec::new(),
            act: Vec::new(),
            offsets: vec![0],
            ratings: Vec::new(),
            shape,
            members,
            norm: None,
            steps_done: 0,
        })
    }

    fn act_dim_in(&self) -> usize {
        if self.cfg.train.state_only {
            0
        } else {
            self.act_dim
        }
    }

    /// Adds one rated segment (`len × obs_dim` observations, `len × act_dim`
    /// actions; actions may be empty for a state-only learner).
    pub fn add(&mut self, obs: &[f32], act: &[f32], rating: u32) -> Result<(), OnlineError> {
        if obs.is_empty() || obs.len() % self.obs_dim != 0 {
            return Err(OnlineError::Segment(format!(
                "{} observation values are not a positive whole number of steps of {}",
                obs.len(),
                self.obs_dim
            )));
        }
        let len = obs.len() / self.obs_dim;
        let state_only_without_actions = self.cfg.train.state_only && act.is_empty();
        if !state_only_without_actions && act.len() != len * self.act_dim {
            return Err(OnlineError::Segment(format!(
                "{} action values for {len} steps of {}",
                act.len(),
                self.act_dim
            )));
        }
        if let Some(i) = obs.iter().chain(act).position(|v| !v.is_finite()) {
            return Err(OnlineError::Segment(format!("value {i} is not finite")));
        }
        self.obs.extend_from_slice(obs);
        if state_only_without_actions {
            self.act
                .extend(std::iter::repeat_n(0.0, len * self.act_dim));
        } else {
            self.act.extend_from_slice(act);
        }
        self.offsets
            .push(self.offsets.last().copied().unwrap_or(0) + len);
        self.ratings.push(rating);
        Ok(())
    }

    /// Rated segments so far.
    pub fn labels(&self) -> usize {
        self.ratings.len()
    }

    /// The ratings that occur so far, in order (class `k` of training is
    /// `classes()[k]`).
    pub fn classes(&self) -> Vec<u32> {
        let mut c = self.ratings.clone();
        c.sort_unstable();
        c.dedup();
        c
    }

    /// Optimiser steps taken so far (per member).
    pub fn steps_done(&self) -> usize {
        self.steps_done
    }

    /// The labels as a dataset with classes re-indexed to `0..classes().len()`.
    pub fn dataset(&self) -> Option<Dataset> {
        if self.ratings.is_empty() {
            return None;
        }
        let classes = self.classes();
        let ratings = self
            .ratings
            .iter()
            .map(|r| classes.partition_point(|c| c < r) as u32)
            .collect();
        let horizon = self
            .offsets
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0);
        Some(Dataset {
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            obs: self.obs.clone(),
            act: self.act.clone(),
            offsets: self.offsets.clone(),
            ratings,
            num_classes: classes.len(),
            true_return: None,
            horizon,
        })
    }

    /// `steps` optimiser steps on every member over the labels so far;
    /// returns the mean loss of the last step over members (`None` when fewer
    /// than two classes have been rated: nothing to rank yet).
    pub fn train(&mut self, steps: usize) -> Result<Option<f64>, OnlineError> {
        let Some(ds) = self.dataset() else {
            return Ok(None);
        };
        if ds.num_classes < 2 || steps == 0 {
            return Ok(None);
        }
        let cfg = &self.cfg.train;
        let n_group = ds.num_classes * cfg.per_class;
        if n_group > crate::train::MAX_GROUP {
            return Err(OnlineError::Train(format!(
                "{} classes × {} per class exceeds {}",
                ds.num_classes,
                cfg.per_class,
                crate::train::MAX_GROUP
            )));
        }
        if self.norm.is_none() {
            self.norm = Some(if cfg.normalize {
                normalization(&ds, cfg.state_only)
            } else {
                let d = self.shape.inputs();
                (vec![0.0; d], vec![1.0; d])
            });
        }
        let (mean, inv) = self.norm.as_ref().expect("set above");
        let x = inputs(&ds, cfg.state_only, mean, inv);
        let sampler = Sampler::new(&ds.ratings, ds.num_classes, cfg.per_class);
        let targets = sampler.targets();
        let shape = self.shape;
        let n = ds.len();
        let run = |m: &mut Member| -> Result<f64, TrainError> {
            let mut engine = StepEngine::new(shape, &ds, &x, cfg, targets.clone(), 1)?;
            let mut picks = Vec::new();
            let mut last = f64::NAN;
            for _ in 0..steps {
                sample_picks(cfg, &sampler, n, &mut m.rng, &mut picks);
                let (loss, grad) = engine.loss_grad(&m.params, &picks);
                m.adam.step(&mut m.params, grad);
                last = loss;
            }
            Ok(last)
        };
        let losses: Vec<Result<f64, TrainError>> = if self.members.len() == 1 {
            vec![run(&mut self.members[0])]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = self
                    .members
                    .iter_mut()
                    .map(|m| s.spawn(|| run(m)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            Err(TrainError("a training thread panicked".into()))
                        })
                    })
                    .collect()
            })
        };
        let mut sum = 0.0;
        for l in losses {
            sum += l?;
        }
        self.steps_done += steps;
        Ok(Some(sum / self.members.len() as f64))
    }

    /// Normalised network inputs for `rows` steps (raw before the first
    /// training call fixes the normalisation).
    fn net_inputs(&self, obs: &[f32], act: &[f32], rows: usize) -> Vec<f32> {
        let d = self.shape.inputs();
        let identity = (vec![0.0; d], vec![1.0; d]);
        let (mean, inv) = self.norm.as_ref().unwrap_or(&identity);
        step_inputs(obs, act, self.obs_dim, self.act_dim_in(), rows, mean, inv)
    }

    /// Per-step rewards of every member: `members × rows`.
    fn member_rewards(&self, obs: &[f32], act: &[f32], rows: usize) -> Vec<Vec<f32>> {
        let x = self.net_inputs(obs, act, rows);
        self.members
            .iter()
            .map(|m| {
                let mut y = vec![0.0f32; rows];
                net::predict(&self.shape, &m.params, &x, rows, &mut y);
                y
            })
            .collect()
    }

    fn check_rows(&self, obs: &[f32], act: &[f32], rows: usize) -> Result<(), OnlineError> {
        let ad = self.act_dim_in();
        if obs.len() != rows * self.obs_dim || (ad > 0 && act.len() < rows * ad) {
            return Err(OnlineError::Segment(format!(
                "{} observation and {} action values for {rows} steps of {}/{}",
                obs.len(),
                act.len(),
                self.obs_dim,
                self.act_dim
            )));
        }
        if let Some(i) = obs.iter().chain(act).position(|v| !v.is_finite()) {
            return Err(OnlineError::Segment(format!("value {i} is not finite")));
        }
        Ok(())
    }

    /// Relabels a replay buffer: `out[t]` is the ensemble-mean reward of step
    /// `t` (`obs` is `out.len() × obs_dim`, `act` `out.len() × act_dim`),
    /// computed in batches.
    pub fn relabel(&self, obs: &[f32], act: &[f32], out: &mut [f32]) -> Result<(), OnlineError> {
        let rows = out.len();
        self.check_rows(obs, act, rows)?;
        const CHUNK: usize = 4096;
        let ad = self.act_dim_in();
        for (c, o) in out.chunks_mut(CHUNK).enumerate() {
            let r0 = c * CHUNK;
            let r = o.len();
            let ob = &obs[r0 * self.obs_dim..(r0 + r) * self.obs_dim];
            let ab = if ad > 0 {
                &act[r0 * ad..(r0 + r) * ad]
            } else {
                &[][..]
            };
            let ys = self.member_rewards(ob, ab, r);
            for (t, v) in o.iter_mut().enumerate() {
                *v = ys.iter().map(|y| y[t]).sum::<f32>() / ys.len() as f32;
            }
        }
        Ok(())
    }

    /// Picks `n` windows to rate among the last `recent` of `episodes` (a
    /// query's `episode` indexes `episodes`). Before any training the choice
    /// is uniform.
    pub fn select_queries(&mut self, episodes: &[Episode<'_>], n: usize) -> Vec<Query> {
        let first = episodes.len().saturating_sub(self.cfg.recent);
        let ad = self.act_dim_in();
        let cand: Vec<usize> = (first..episodes.len())
            .filter(|&e| {
                let ep = &episodes[e];
                let len = ep.obs.len() / self.obs_dim;
                len > 0
                    && ep.obs.len() == len * self.obs_dim
                    && (ad == 0 || ep.act.len() >= len * ad)
                    && ep.obs.iter().chain(ep.act).all(|v| v.is_finite())
            })
            .collect();
        if cand.is_empty() || n == 0 {
            return Vec::new();
        }
        let l = self.cfg.segment_len;
        // Per-step rewards of each member on each candidate.
        let rewards: Vec<Vec<Vec<f32>>> = cand
            .iter()
            .map(|&e| {
                let ep = &episodes[e];
                let rows = ep.obs.len() / self.obs_dim;
                self.member_rewards(ep.obs, ep.act, rows)
            })
            .collect();
        let gamma = self.cfg.train.gamma;
        let window_returns = |k: usize, start: usize, len: usize| -> Vec<f64> {
            rewards[k]
                .iter()
                .map(|y| r4_core::returns::discounted_return(&y[start..start + len], gamma))
                .collect()
        };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let best_start = |k: usize, len: usize, rows: usize| -> usize {
            let score: Vec<f64> = (0..=rows - len)
                .map(|a| mean(&window_returns(k, a, len)))
                .collect();
            (0..score.len())
                .max_by(|&a, &b| score[a].total_cmp(&score[b]).then(b.cmp(&a)))
                .unwrap_or(0)
        };
        let trained = self.steps_done > 0;
        let rows_of = |k: usize| episodes[cand[k]].obs.len() / self.obs_dim;
        match self.cfg.strategy {
            QueryStrategy::Stratified => {
                let mut order: Vec<usize> = (0..cand.len()).collect();
                if trained {
                    let ret: Vec<f64> = (0..cand.len())
                        .map(|k| mean(&window_returns(k, 0, rows_of(k))))
                        .collect();
                    order.sort_by(|&a, &b| ret[a].total_cmp(&ret[b]).then(a.cmp(&b)));
                }
                let n_low_eps = ((cand.len() as f64 * self.cfg.low_fraction).round() as usize)
                    .clamp(usize::from(cand.len() > 1), cand.len());
                let (low, high) = order.split_at(n_low_eps);
                let n_low = if high.is_empty() {
                    n
                } else if low.is_empty() {
                    0
                } else {
                    ((n as f64 * self.cfg.low_share).round() as usize).min(n)
                };
                let mut picks = draw(&mut self.rng, low, n_low);
                picks.extend(draw(
                    &mut self.rng,
                    if high.is_empty() { low } else { high },
                    n - n_low,
                ));
                picks
                    .into_iter()
                    .map(|k| {
                        let rows = rows_of(k);
                        let len = l.min(rows);
                        let start =
                            if trained && self.rng.random_range(0.0..1.0) < self.cfg.best_window {
                                best_start(k, len, rows)
                            } else {
                                self.rng.random_range(0..=rows - len)
                            };
                        Query {
                            episode: cand[k],
                            start,
                            len,
                        }
                    })
                    .collect()
            }
            QueryStrategy::Disagreement => {
                // Candidates: each episode's best window and one uniform one.
                let mut windows: Vec<(f64, usize, usize, usize)> = Vec::new();
                for k in 0..cand.len() {
                    let rows = rows_of(k);
                    let len = l.min(rows);
                    let mut starts = vec![self.rng.random_range(0..=rows - len)];
                    if trained {
                        starts.push(best_start(k, len, rows));
                    }
                    starts.sort_unstable();
                    starts.dedup();
                    for s in starts {
                        let r = window_returns(k, s, len);
                        let m = mean(&r);
                        let sd = (r.iter().map(|v| (v - m) * (v - m)).sum::<f64>()
                            / r.len() as f64)
                            .sqrt();
                        windows.push((sd, k, s, len));
                    }
                }
                windows.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
                // Distinct episodes first, then the rest.
                let mut seen = vec![false; cand.len()];
                let mut out = Vec::with_capacity(n);
                for pass in 0..2 {
                    for &(_, k, s, len) in &windows {
                        if out.len() == n {
                            break;
                        }
                        let q = Query {
                            episode: cand[k],
                            start: s,
                            len,
                        };
                        if (pass == 0 && !seen[k]) || (pass == 1 && !out.contains(&q)) {
                            seen[k] = true;
                            out.push(q);
                        }
                    }
                }
                while out.len() < n {
                    let k = self.rng.random_range(0..cand.len());
                    let rows = rows_of(k);
                    let len = l.min(rows);
                    out.push(Query {
                        episode: cand[k],
                        start: self.rng.random_range(0..=rows - len),
                        len,
                    });
                }
                out
            }
        }
    }

    /// The current ensemble as a trained model (for `r4_infer::save`);
    /// `None` before any training.
    pub fn to_trained(&self) -> Result<Option<Trained>, OnlineError> {
        let (Some(ds), Some((mean, inv))) = (self.dataset(), self.norm.as_ref()) else {
            return Ok(None);
        };
        let cfg = TrainConfig {
            ensemble: self.members.len(),
            steps: self.steps_done.max(1),
            ..self.cfg.train.clone()
        };
        let x = inputs(&ds, cfg.state_only, mean, inv);
        let params: Vec<f32> = self
            .members
            .iter()
            .flat_map(|m| m.params.iter().copied())
            .collect();
        let spec = model_spec(
            &cfg,
            &ds,
            &self.shape,
            &params,
            &x,
            ds.total_steps(),
            self.steps_done,
            ds.len(),
        )?;
        Ok(Some(Trained {
            spec,
            input_mean: mean.clone(),
            input_inv_std: inv.clone(),
            params,
            config: cfg,
            history: Vec::new(),
            best_step: vec![self.steps_done; self.members.len()],
            train_trajectories: ds.len(),
            val_trajectories: 0,
            seconds: 0.0,
            seconds_per_step: 0.0,
            threads: 1,
            shape: self.shape,
        }))
    }
}

/// `m` draws from `pool`: without replacement while it lasts, then again.
fn draw(rng: &mut ChaCha8Rng, pool: &[usize], m: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(m);
    if pool.is_empty() {
        return out;
    }
    while out.len() < m {
        let mut p = pool.to_vec();
        for i in (1..p.len()).rev() {
            p.swap(i, rng.random_range(0..=i));
        }
        out.extend(p.into_iter().take(m - out.len()));
    }
    out
}
