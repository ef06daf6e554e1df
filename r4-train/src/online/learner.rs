//! The incremental learner: labels, training that carries over, relabelling
//! and export.

use std::path::Path;

use r4_core::MlpShape;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{OnlineConfig, OnlineError, SegmentError};
use crate::data::Dataset;
use crate::sampler::Sampler;
use crate::train::{
    MAX_GROUP, MemberState, SpecInputs, StepEngine, TrainConfig, TrainError, Trained, check,
    inputs, model_spec, net, normalization, step_inputs, unit_std_scale,
};

/// The incremental learner.
pub struct OnlineLearner {
    pub(super) cfg: OnlineConfig,
    pub(super) obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    offsets: Vec<usize>,
    ratings: Vec<u32>,
    shape: MlpShape,
    members: Vec<MemberState>,
    norm: Option<(Vec<f32>, Vec<f32>)>,
    pub(super) rng: ChaCha8Rng,
    pub(super) steps_done: usize,
    /// What [`Self::relabel`] multiplies the ensemble mean by: the saved
    /// model's output scale as of the last `train` call (1 before it).
    output_scale: f32,
}

fn check_finite<'a>(values: impl Iterator<Item = &'a f32>) -> Result<(), SegmentError> {
    let mut values = values;
    match values.position(|v| !v.is_finite()) {
        Some(index) => Err(SegmentError::NonFinite { index }),
        None => Ok(()),
    }
}

impl OnlineLearner {
    /// A learner for observations of `obs_dim` and actions of `act_dim`
    /// values (actions are ignored when `cfg.train.state_only`). Every
    /// setting is checked by [`OnlineConfig::validate`].
    pub fn new(obs_dim: usize, act_dim: usize, cfg: OnlineConfig) -> Result<Self, OnlineError> {
        cfg.validate()?;
        let t = &cfg.train;
        check(obs_dim >= 1, "obs_dim", obs_dim as f64, "at least 1")?;
        if !t.state_only && act_dim == 0 {
            return Err(TrainError::NoActions.into());
        }
        let d = obs_dim + if t.state_only { 0 } else { act_dim };
        let shape = t.shape(d).map_err(TrainError::from)?;
        let members = (0..t.ensemble)
            .map(|m| MemberState::new(t, &shape, m))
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
            output_scale: 1.0,
        })
    }

    pub(super) fn act_dim_in(&self) -> usize {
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
            return Err(SegmentError::Observations {
                values: obs.len(),
                obs_dim: self.obs_dim,
            }
            .into());
        }
        let len = obs.len() / self.obs_dim;
        let state_only_without_actions = self.cfg.train.state_only && act.is_empty();
        if !state_only_without_actions && act.len() != len * self.act_dim {
            return Err(SegmentError::Actions {
                values: act.len(),
                steps: len,
                act_dim: self.act_dim,
            }
            .into());
        }
        check_finite(obs.iter().chain(act))?;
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

    /// The rating of each segment so far, in the order they were added.
    pub fn ratings(&self) -> &[u32] {
        &self.ratings
    }

    /// Replaces the rating of every segment so far (one per segment, in the
    /// order they were added); the weights and the optimiser are kept. This
    /// is how a rating scale changes mid-run: the R4 authors' online loop
    /// switches from fine to coarse bins at 40 labels and re-bins the labels
    /// it already has.
    ///
    /// ```
    /// use r4_train::online::{OnlineConfig, OnlineLearner};
    /// let mut l = OnlineLearner::new(1, 1, OnlineConfig::default()).unwrap();
    /// l.add(&[0.0], &[0.0], 0).unwrap();
    /// l.add(&[1.0], &[0.0], 5).unwrap();
    /// l.set_ratings(&[0, 1]).unwrap();
    /// assert_eq!(l.classes(), vec![0, 1]);
    /// assert!(l.set_ratings(&[0]).is_err());
    /// ```
    pub fn set_ratings(&mut self, ratings: &[u32]) -> Result<(), OnlineError> {
        if ratings.len() != self.ratings.len() {
            return Err(SegmentError::Ratings {
                given: ratings.len(),
                labels: self.ratings.len(),
            }
            .into());
        }
        self.ratings.copy_from_slice(ratings);
        Ok(())
    }

    /// The ratings that occur so far, in order (class `k` of training is
    /// `classes()[k]`).
    pub fn classes(&self) -> Vec<u32> {
        let mut c = self.ratings.clone();
        c.sort_unstable();
        c.dedup();
        c
    }

    /// Starts a fresh Adam optimiser for every member (moments and step
    /// count reset; the weights are kept), as the R4 authors' online trainer
    /// does before each reward update.
    pub fn reset_optimizer(&mut self) {
        let t = &self.cfg.train;
        for m in &mut self.members {
            m.adam = crate::train::adam::Adam::new(m.params.len(), t.lr, t.l2);
        }
    }

    /// Optimiser steps taken so far (per member).
    pub fn steps_done(&self) -> usize {
        self.steps_done
    }

    /// The labels as a dataset with classes re-indexed to
    /// `0..classes().len()`; `None` until two classes are rated (there is
    /// nothing to rank before).
    pub fn dataset(&self) -> Option<Dataset> {
        self.labelled().ok().flatten()
    }

    /// [`Self::dataset`], with validation errors reported.
    fn labelled(&self) -> Result<Option<Dataset>, OnlineError> {
        let classes = self.classes();
        if classes.len() < 2 {
            return Ok(None);
        }
        let ratings = self
            .ratings
            .iter()
            .map(|r| classes.partition_point(|c| c < r) as u32)
            .collect();
        Ok(Some(Dataset::from_flat(
            Path::new("online labels"),
            self.obs_dim,
            self.act_dim,
            self.obs.clone(),
            self.act.clone(),
            self.offsets.clone(),
            ratings,
            None,
        )?))
    }

    /// `steps` optimiser steps on every member over the labels so far;
    /// returns the mean loss of the last step over members (`None` when fewer
    /// than two classes have been rated: nothing to rank yet).
    pub fn train(&mut self, steps: usize) -> Result<Option<f64>, OnlineError> {
        let Some(ds) = self.labelled()? else {
            return Ok(None);
        };
        if steps == 0 {
            return Ok(None);
        }
        let cfg = &self.cfg.train;
        if ds.num_classes * cfg.per_class > MAX_GROUP {
            return Err(TrainError::GroupTooLarge {
                classes: ds.num_classes,
                per_class: cfg.per_class,
                max: MAX_GROUP,
            }
            .into());
        }
        if self.norm.is_none() {
            self.norm = Some(if cfg.normalize {
                normalization(&ds, cfg.state_only)
            } else {
                let d = self.shape.inputs();
                (vec![0.0; d], vec![1.0; d])
            });
        }
        let Some((mean, inv)) = self.norm.as_ref() else {
            return Ok(None);
        };
        let x = inputs(&ds, cfg.state_only, mean, inv);
        let sampler = Sampler::new(&ds.ratings, ds.num_classes, cfg.per_class);
        let targets = sampler.targets();
        let shape = self.shape;
        let n = ds.len();
        let mut losses: Vec<Result<f64, TrainError>> = vec![Ok(f64::NAN); self.members.len()];
        let mut work: Vec<(&mut MemberState, &mut Result<f64, TrainError>)> =
            self.members.iter_mut().zip(losses.iter_mut()).collect();
        let threads = crate::par::threads_or_all(cfg.threads);
        crate::par::for_each_mut(&mut work, threads, |_, (m, out)| {
            **out = StepEngine::new(shape, &ds, &x, cfg, targets.clone(), 1).map(|mut engine| {
                let mut picks = Vec::new();
                let mut last = f64::NAN;
                for _ in 0..steps {
                    last = m.step(cfg, &sampler, None, n, &mut engine, &mut picks);
                }
                last
            });
        });
        drop(work);
        let mut sum = 0.0;
        for l in losses {
            sum += l?;
        }
        self.steps_done += steps;
        self.output_scale = unit_std_scale(&shape, &self.all_params(), &x, ds.total_steps());
        Ok(Some(sum / self.members.len() as f64))
    }

    /// Every member's parameters, back to back.
    fn all_params(&self) -> Vec<f32> {
        self.members
            .iter()
            .flat_map(|m| m.params.iter().copied())
            .collect()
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
    pub(super) fn member_rewards(&self, obs: &[f32], act: &[f32], rows: usize) -> Vec<Vec<f32>> {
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

    fn check_rows(&self, obs: &[f32], act: &[f32], rows: usize) -> Result<(), SegmentError> {
        let ad = self.act_dim_in();
        if Some(obs.len()) != rows.checked_mul(self.obs_dim)
            || (ad > 0 && rows.checked_mul(ad).is_none_or(|need| act.len() < need))
        {
            return Err(SegmentError::Rows {
                obs: obs.len(),
                act: act.len(),
                rows,
                obs_dim: self.obs_dim,
                act_dim: self.act_dim,
            });
        }
        check_finite(obs.iter().chain(act))
    }

    /// Relabels a replay buffer: `out[t]` is the reward of step `t` (`obs` is
    /// `out.len() × obs_dim`, `act` `out.len() × act_dim`), computed in
    /// batches: the ensemble mean times the output scale that the model
    /// [`Self::to_trained`] gives would have (unit std over the labelled
    /// steps as of the last [`Self::train`]; 1 before it), so relabelled
    /// rewards keep their scale as training goes on and agree with the saved
    /// model's.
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
                *v = self.output_scale * (ys.iter().map(|y| y[t]).sum::<f32>() / ys.len() as f32);
            }
        }
        Ok(())
    }

    /// The current ensemble as a trained model (for `r4_infer::save`);
    /// `None` before any training.
    pub fn to_trained(&self) -> Result<Option<Trained>, OnlineError> {
        let (Some(ds), Some((mean, inv))) = (self.labelled()?, self.norm.as_ref()) else {
            return Ok(None);
        };
        let cfg = TrainConfig {
            ensemble: self.members.len(),
            steps: self.steps_done.max(1),
            ..self.cfg.train.clone()
        };
        let x = inputs(&ds, cfg.state_only, mean, inv);
        let params = self.all_params();
        let spec = model_spec(
            &SpecInputs {
                cfg: &cfg,
                data: &ds,
                shape: &self.shape,
                x: &x,
                rows: ds.total_steps(),
                steps: self.steps_done,
                trajectories: ds.len(),
            },
            &params,
        )
        .map_err(OnlineError::Train)?;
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
