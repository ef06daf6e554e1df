//! The batch trainer: splits, normalisation, members in parallel, export.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::config::{MAX_GROUP, TrainConfig};
use super::error::TrainError;
use super::export::{SpecInputs, Trained, model_spec};
use super::inputs::{inputs, normalization};
use super::member::{MemberOut, Progress, Shared, train_member};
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
    check_training(cfg, data, test)?;
    let d = data.obs_dim + if cfg.state_only { 0 } else { data.act_dim };
    let (train_idx, val_idx) = if cfg.val_frac > 0.0 {
        stratified_split(data, cfg.val_frac, cfg.seed)
    } else {
        ((0..data.len()).collect(), Vec::new())
    };
    // Without a held-out split the training set is the data itself: no copy.
    let train_ds: std::borrow::Cow<'_, Dataset> = if val_idx.is_empty() {
        std::borrow::Cow::Borrowed(data)
    } else {
        std::borrow::Cow::Owned(data.subset(&train_idx))
    };
    let train_ds = train_ds.as_ref();
    let val_ds = (!val_idx.is_empty()).then(|| data.subset(&val_idx));
    let (mean, inv_std) = if cfg.normalize {
        normalization(train_ds, cfg.state_only)
    } else {
        (vec![0.0; d], vec![1.0; d])
    };
    let x_train = inputs(train_ds, cfg.state_only, &mean, &inv_std);
    let x_val = val_ds
        .as_ref()
        .map(|v| inputs(v, cfg.state_only, &mean, &inv_std));
    let x_test = test.map(|t| inputs(t, cfg.state_only, &mean, &inv_std));
    let shape = cfg.shape(d)?;
    let threads = crate::par::threads_or_all(cfg.threads);
    let sh = Shared {
        cfg,
        shape,
        train: train_ds,
        x_train: &x_train,
        val: val_ds.as_ref().zip(x_val.as_deref()),
        test: test.zip(x_test.as_deref()),
        stop,
    };
    let member_indices: Vec<Vec<usize>> = (0..cfg.ensemble)
        .map(|m| {
            if cfg.ensemble > 1 && cfg.bootstrap {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    cfg.seed ^ (0xB007_5742_u64.wrapping_mul(m as u64 + 1)),
                );
                bootstrap(train_ds, &mut rng)
            } else {
                (0..train_ds.len()).collect()
            }
        })
        .collect();
    let start = Instant::now();
    // One member: all threads inside its steps. Several: members in
    // parallel, one thread each; results kept in member order.
    let outs: Vec<Result<MemberOut, TrainError>> = if cfg.ensemble == 1 {
        vec![train_member(&sh, 0, &member_indices[0], threads, progress)]
    } else {
        crate::par::map(cfg.ensemble, threads, |m| {
            train_member(&sh, m, &member_indices[m], 1, progress)
        })
    };
    let seconds = start.elapsed().as_secs_f64();
    let mut params = Vec::new();
    let mut history = Vec::new();
    let mut best_step = Vec::new();
    let mut total_steps = 0;
    for o in outs {
        let o = o?;
        params.extend_from_slice(&o.params);
        history.extend(o.history);
        best_step.push(o.best_step);
        total_steps += o.steps_taken;
    }
    let spec = model_spec(
        &SpecInputs {
            cfg,
            data,
            shape: &shape,
            x: &x_train,
            rows: train_ds.total_steps(),
            steps: best_step.iter().copied().max().unwrap_or(0),
            trajectories: train_ds.len(),
        },
        &params,
    )?;
    Ok(Trained {
        spec,
        input_mean: mean,
        input_inv_std: inv_std,
        params,
        config: cfg.clone(),
        history,
        best_step,
        train_trajectories: train_ds.len(),
        val_trajectories: val_idx.len(),
        seconds,
        seconds_per_step: seconds / total_steps.max(1) as f64,
        threads,
        shape,
    })
}
