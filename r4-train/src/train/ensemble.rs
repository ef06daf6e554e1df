//! The batch trainer: splits, normalisation, members in parallel, export.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::config::{MAX_GROUP, TrainConfig};
use super::error::TrainError;
use super::export::{SpecInputs, Trained, model_spec};
use super::inputs::{inputs, normalization};
use super::member::{MemberOut, MemberRun, Progress, Shared};
use super::split::{bootstrap, stratified_split};
use crate::data::Dataset;

/// Trains a reward model on `data`; `test` (same dimensions) is evaluated for
/// the record only and never used for selection.
///
/// ```
/// use r4_train::train::{TrainConfig, train};
/// let (data, _) = r4_train::sim::arm::generate(40, 4, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 2, ..TrainConfig::default() };
/// let model = train(&cfg, &data, None, &|_, _, _| {})?;
/// assert_eq!(model.spec.members, 2);
/// # Ok::<(), r4_train::train::TrainError>(())
/// ```
pub fn train(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
    progress: Progress<'_>,
) -> Result<Trained, TrainError> {
    train_with_stop(cfg, data, test, progress, &AtomicBool::new(false))
}

/// Everything [`train_with_stop`] refuses before its first step, without
/// training: the settings ([`TrainConfig::validate`]), a `test` set whose
/// dimensions differ from `data`'s, unrated data, a model that needs actions
/// the data lack, a group or input layer too large, and a run that would not
/// fit in the memory available. A search that trains other settings first
/// calls it for the final training, so that it refuses before any work.
///
/// ```
/// use r4_train::train::{TrainConfig, TrainError, check_training};
/// let (data, _) = r4_train::sim::arm::generate(40, 4, 0);
/// assert!(check_training(&TrainConfig::default(), &data, None).is_ok());
/// let big_groups = TrainConfig { per_class: 100, ..TrainConfig::default() };
/// assert!(matches!(check_training(&big_groups, &data, None), Err(TrainError::GroupTooLarge { .. })));
/// ```
pub fn check_training(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
) -> Result<(), TrainError> {
    cfg.validate()?;
    if let Some(t) = test {
        if t.obs_dim != data.obs_dim {
            return Err(TrainError::TestDims {
                what: "observation",
                expected: data.obs_dim,
                found: t.obs_dim,
            });
        }
        if !cfg.state_only && t.act_dim != data.act_dim {
            return Err(TrainError::TestDims {
                what: "action",
                expected: data.act_dim,
                found: t.act_dim,
            });
        }
    }
    if !data.is_rated() {
        return Err(TrainError::Unrated);
    }
    if !cfg.state_only && data.act_dim == 0 {
        return Err(TrainError::NoActions);
    }
    if data.num_classes * cfg.per_class > MAX_GROUP {
        return Err(TrainError::GroupTooLarge {
            classes: data.num_classes,
            per_class: cfg.per_class,
            max: MAX_GROUP,
        });
    }
    let d = data.obs_dim + if cfg.state_only { 0 } else { data.act_dim };
    if d > r4_core::mlp::MAX_WIDTH {
        return Err(TrainError::TooManyInputs {
            inputs: d,
            max: r4_core::mlp::MAX_WIDTH,
        });
    }
    crate::mem::check(
        &format!(
            "training {} member(s) of {:?} hidden units on {} steps",
            cfg.ensemble,
            cfg.hidden,
            data.total_steps()
        ),
        cfg.memory_estimate(data),
    )?;
    Ok(())
}

/// [`train`] that another thread can stop: once `stop` is set, every member
/// returns before its next step and the result is [`TrainError::Cancelled`]
/// (a front end sets it on Ctrl-C). The flag is only read, so an unset flag
/// gives exactly the model [`train`] gives.
///
/// ```
/// use std::sync::atomic::AtomicBool;
/// use r4_train::train::{TrainConfig, TrainError, train_with_stop};
/// let (data, _) = r4_train::sim::arm::generate(40, 4, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 1, ..TrainConfig::default() };
/// let stopped = train_with_stop(&cfg, &data, None, &|_, _, _| {}, &AtomicBool::new(true));
/// assert!(matches!(stopped, Err(TrainError::Cancelled { step: 1, .. })));
/// ```
pub fn train_with_stop(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
    progress: Progress<'_>,
    stop: &AtomicBool,
) -> Result<Trained, TrainError> {
    let mut t = Staged::new(cfg, data, test, stop)?;
    t.advance(cfg.steps, progress)?;
    t.trained()
}

/// A training prepared once and stepped in stages: the split,
/// normalisation and inputs of [`train_with_stop`], its members, and how far
/// they have come. Advancing to `cfg.steps` at once or in several calls
/// gives the same model bit for bit; a search's successive halving resumes
/// the candidates it keeps from where the first rung left them.
pub(crate) struct Staged<'a> {
    cfg: TrainConfig,
    data: &'a Dataset,
    train_ds: std::borrow::Cow<'a, Dataset>,
    val_ds: Option<Dataset>,
    test: Option<&'a Dataset>,
    mean: Vec<f32>,
    inv_std: Vec<f32>,
    x_train: Vec<f32>,
    x_val: Option<Vec<f32>>,
    x_test: Option<Vec<f32>>,
    shape: r4_core::MlpShape,
    threads: usize,
    member_indices: Vec<Vec<usize>>,
    runs: Vec<MemberRun>,
    stop: &'a AtomicBool,
    seconds: f64,
}

impl<'a> Staged<'a> {
    /// The training `cfg` on `data` (and `test`, for the record), checked
    /// ([`check_training`]) and prepared, before its first step.
    pub fn new(
        cfg: &TrainConfig,
        data: &'a Dataset,
        test: Option<&'a Dataset>,
        stop: &'a AtomicBool,
    ) -> Result<Self, TrainError> {
        check_training(cfg, data, test)?;
        let d = data.obs_dim + if cfg.state_only { 0 } else { data.act_dim };
        let (train_idx, val_idx) = if cfg.val_frac > 0.0 {
            stratified_split(data, cfg.val_frac, cfg.seed)
        } else {
            ((0..data.len()).collect(), Vec::new())
        };
        // Without a held-out split the training set is the data itself: no copy.
        let train_ds: std::borrow::Cow<'a, Dataset> = if val_idx.is_empty() {
            std::borrow::Cow::Borrowed(data)
        } else {
            std::borrow::Cow::Owned(data.subset(&train_idx))
        };
        let val_ds = (!val_idx.is_empty()).then(|| data.subset(&val_idx));
        let (mean, inv_std) = if cfg.normalize {
            normalization(&train_ds, cfg.state_only)
        } else {
            (vec![0.0; d], vec![1.0; d])
        };
        let x_train = inputs(&train_ds, cfg.state_only, &mean, &inv_std);
        let x_val = val_ds
            .as_ref()
            .map(|v| inputs(v, cfg.state_only, &mean, &inv_std));
        let x_test = test.map(|t| inputs(t, cfg.state_only, &mean, &inv_std));
        let shape = cfg.shape(d)?;
        let threads = crate::par::threads_or_all(cfg.threads);
        let member_indices: Vec<Vec<usize>> = (0..cfg.ensemble)
            .map(|m| {
                if cfg.ensemble > 1 && cfg.bootstrap {
                    let mut rng = ChaCha8Rng::seed_from_u64(
                        cfg.seed ^ (0xB007_5742_u64.wrapping_mul(m as u64 + 1)),
                    );
                    bootstrap(&train_ds, &mut rng)
                } else {
                    (0..train_ds.len()).collect()
                }
            })
            .collect();
        let mut t = Self {
            cfg: cfg.clone(),
            data,
            train_ds,
            val_ds,
            test,
            mean,
            inv_std,
            x_train,
            x_val,
            x_test,
            shape,
            threads,
            member_indices,
            runs: Vec::new(),
            stop,
            seconds: 0.0,
        };
        let runs = (0..cfg.ensemble)
            .map(|m| MemberRun::new(&t.shared(), m))
            .collect();
        t.runs = runs;
        Ok(t)
    }

    fn shared(&self) -> Shared<'_> {
        Shared {
            cfg: &self.cfg,
            shape: self.shape,
            train: &self.train_ds,
            x_train: &self.x_train,
            val: self.val_ds.as_ref().zip(self.x_val.as_deref()),
            test: self.test.zip(self.x_test.as_deref()),
            stop: self.stop,
        }
    }

    /// Steps every member to step `to` (at most `cfg.steps`), reporting to
    /// `progress`; the first member's error, in member order, if any.
    pub fn advance(&mut self, to: usize, progress: Progress<'_>) -> Result<(), TrainError> {
        let start = Instant::now();
        let mut runs = std::mem::take(&mut self.runs);
        let result = {
            let sh = self.shared();
            let idx = &self.member_indices;
            // One member: all threads inside its steps. Several: members in
            // parallel, one thread each.
            if runs.len() == 1 {
                runs[0].advance(&sh, &idx[0], self.threads, to, progress)
            } else {
                let mut out: Vec<Result<(), TrainError>> = runs.iter().map(|_| Ok(())).collect();
                let mut pairs: Vec<(&mut MemberRun, &mut Result<(), TrainError>)> =
                    runs.iter_mut().zip(out.iter_mut()).collect();
                crate::par::for_each_mut(&mut pairs, self.threads, |m, (run, res)| {
                    **res = run.advance(&sh, &idx[m], 1, to, progress);
                });
                drop(pairs);
                out.into_iter().collect()
            }
        };
        self.runs = runs;
        self.seconds += start.elapsed().as_secs_f64();
        result
    }

    /// The model the members make as they stand (their best checkpoints
    /// where the training holds out a split).
    pub fn trained(&self) -> Result<Trained, TrainError> {
        let cfg = &self.cfg;
        let sh = self.shared();
        let mut params = Vec::new();
        let mut history = Vec::new();
        let mut best_step = Vec::new();
        let mut total_steps = 0;
        for run in &self.runs {
            let o: MemberOut = run.out(&sh);
            params.extend_from_slice(&o.params);
            history.extend(o.history);
            best_step.push(o.best_step);
            total_steps += o.steps_taken;
        }
        let train_ds: &Dataset = &self.train_ds;
        let spec = model_spec(
            &SpecInputs {
                cfg,
                data: self.data,
                shape: &self.shape,
                x: &self.x_train,
                rows: train_ds.total_steps(),
                steps: best_step.iter().copied().max().unwrap_or(0),
                trajectories: train_ds.len(),
            },
            &params,
        )?;
        Ok(Trained {
            spec,
            input_mean: self.mean.clone(),
            input_inv_std: self.inv_std.clone(),
            params,
            config: cfg.clone(),
            history,
            best_step,
            train_trajectories: train_ds.len(),
            val_trajectories: self.val_ds.as_ref().map_or(0, Dataset::len),
            seconds: self.seconds,
            seconds_per_step: self.seconds / total_steps.max(1) as f64,
            threads: self.threads,
            shape: self.shape,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_training_resumed_from_a_stage_is_the_one_shot_training() {
        let (data, _) = crate::sim::arm::generate(40, 4, 0);
        let never = AtomicBool::new(false);
        for (ensemble, val_frac) in [(1, 0.0), (3, 0.0), (2, 0.2)] {
            let cfg = TrainConfig {
                steps: 24,
                eval_every: 5,
                hidden: vec![8],
                ensemble,
                val_frac,
                threads: 2,
                ..TrainConfig::default()
            };
            let once = train_with_stop(&cfg, &data, None, &|_, _, _| {}, &never).unwrap();
            let mut t = Staged::new(&cfg, &data, None, &never).unwrap();
            for to in [7, 7, 12, 100] {
                t.advance(to, &|_, _, _| {}).unwrap();
            }
            let staged = t.trained().unwrap();
            assert_eq!(staged.params, once.params, "{ensemble} members");
            assert_eq!(staged.best_step, once.best_step);
            assert_eq!(staged.history.len(), once.history.len());
            assert_eq!(staged.spec, once.spec);
        }
    }
}
