//! Evaluating a saved model on a dataset through the deployment path
//! (r4-infer's heap-free [`Model`]), in parallel over trajectories.
//!
//! ```
//! use r4_train::train::{TrainConfig, train};
//! let (ds, _) = r4_train::sim::arm::generate(24, 3, 0);
//! let cfg = TrainConfig { steps: 5, hidden: vec![4], ensemble: 1, ..TrainConfig::default() };
//! let bytes = r4_infer::encode(&train(&cfg, &ds, None, &|_, _, _| {})?.parts())?;
//! let model = r4_infer::OwnedModel::from_bytes(&bytes)?;
//! let (metrics, returns) = r4_train::eval::evaluate(&model.model(), &ds, 2)?;
//! assert_eq!(returns.len(), 24);
//! assert!(metrics.pairwise_accuracy.is_some());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use r4_infer::{InferError, Model};

use crate::data::Dataset;
use crate::metrics::Metrics;

/// Why a model could not be evaluated on a dataset.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The model and the data disagree on a step's size.
    #[error("model expects {expected} {what} values per step, data has {found}")]
    Dims {
        /// `observation` or `action`.
        what: &'static str,
        /// The model's size.
        expected: usize,
        /// The data's size.
        found: usize,
    },
    /// The model refused an input (or a reward overflowed).
    #[error("trajectory {trajectory}: {source}")]
    Infer {
        /// The trajectory.
        trajectory: usize,
        /// What the model said.
        source: InferError,
    },
}

fn check_dims(model: &Model<'_>, ds: &Dataset) -> Result<(), EvalError> {
    if model.obs_dim() != ds.obs_dim {
        return Err(EvalError::Dims {
            what: "observation",
            expected: model.obs_dim(),
            found: ds.obs_dim,
        });
    }
    if model.act_dim() > 0 && model.act_dim() != ds.act_dim {
        return Err(EvalError::Dims {
            what: "action",
            expected: model.act_dim(),
            found: ds.act_dim,
        });
    }
    Ok(())
}

/// Runs `f(i, out_i)` for every trajectory on `threads` threads, `out` split
/// into per-trajectory chunks of `per` values; the first error in trajectory
/// order wins.
fn par_trajectories<T: Send>(
    n: usize,
    per: usize,
    out: &mut [T],
    threads: usize,
    f: impl Fn(usize, &mut [T]) -> Result<(), InferError> + Sync,
) -> Result<(), EvalError> {
    // One slot per trajectory, split by r4-infer's one row split.
    let mut slots: Vec<&mut [T]> = out.chunks_mut(per.max(1)).take(n).collect();
    r4_infer::rows::split_rows(
        &mut slots,
        threads,
        1,
        || EvalError::Infer {
            trajectory: 0,
            source: InferError::Malformed("worker panicked"),
        },
        |first, part| {
            for (k, o) in part.iter_mut().enumerate() {
                let trajectory = first + k;
                f(trajectory, o).map_err(|source| EvalError::Infer { trajectory, source })?;
            }
            Ok(())
        },
    )
}

fn traj_act<'d>(model: &Model<'_>, ds: &'d Dataset, a: usize, b: usize) -> &'d [f32] {
    if model.act_dim() == 0 {
        &[]
    } else {
        &ds.act[a * ds.act_dim..b * ds.act_dim]
    }
}

/// Predicted return of every trajectory (the model's γ), exactly as the C ABI
/// and the `no_std` path compute it.
pub fn returns(model: &Model<'_>, ds: &Dataset, threads: usize) -> Result<Vec<f64>, EvalError> {
    check_dims(model, ds)?;
    let mut out = vec![0.0f64; ds.len()];
    par_trajectories(ds.len(), 1, &mut out, threads, |i, o| {
        let (a, b) = (ds.offsets[i], ds.offsets[i + 1]);
        o[0] = model.trajectory_return(
            &ds.obs[a * ds.obs_dim..b * ds.obs_dim],
            traj_act(model, ds, a, b),
            b - a,
        )?;
        Ok(())
    })?;
    Ok(out)
}

/// Per-step rewards as an `[N, H]` row-major array (`H` = the data's
/// horizon), zeros past each trajectory's length.
pub fn relabel(model: &Model<'_>, ds: &Dataset, threads: usize) -> Result<Vec<f32>, EvalError> {
    relabel_with(model, ds, threads, false)
}

/// [`relabel`], on the fused multiply-add path when `fast`
/// ([`Model::reward_batch_fast`]: not bit-identical to the device).
pub fn relabel_with(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
    fast: bool,
) -> Result<Vec<f32>, EvalError> {
    let r = step_rewards_with(model, ds, threads, fast)?;
    let h = ds.horizon.max(1);
    let mut out = vec![0.0f32; ds.len() * h];
    for i in 0..ds.len() {
        let (a, b) = (ds.offsets[i], ds.offsets[i + 1]);
        out[i * h..i * h + (b - a)].copy_from_slice(&r[a..b]);
    }
    Ok(out)
}

/// Per-step rewards of every step, in the dataset's flat step order
/// (`total_steps` values), split over `threads` by rows: the bits do not
/// depend on the thread count.
pub fn step_rewards(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
) -> Result<Vec<f32>, EvalError> {
    step_rewards_with(model, ds, threads, false)
}

/// [`step_rewards`], on the fused multiply-add path when `fast`.
pub fn step_rewards_with(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
    fast: bool,
) -> Result<Vec<f32>, EvalError> {
    check_dims(model, ds)?;
    let steps = ds.total_steps();
    let mut out = vec![0.0f32; steps];
    let ad = if model.act_dim() == 0 { 0 } else { ds.act_dim };
    let act = &ds.act[..steps * ad];
    if let Err(source) = model.reward_rows(&ds.obs, act, &mut out, threads, fast) {
        // Name the trajectory of the first step that fails.
        let row = (0..steps)
            .find(|&r| {
                model
                    .reward(
                        &ds.obs[r * ds.obs_dim..(r + 1) * ds.obs_dim],
                        &ds.act[r * ad..(r + 1) * ad],
                    )
                    .is_err()
            })
            .unwrap_or(0);
        let trajectory = ds.offsets.partition_point(|&o| o <= row).saturating_sub(1);
        return Err(EvalError::Infer { trajectory, source });
    }
    Ok(out)
}

/// Per-step rewards in the input's own layout, with the shape: `[N, H]`
/// for trajectories, or the step shape (`[T]`, `[T, envs]`) of data read
/// from flat step arrays (a replay buffer), so they can be written back
/// beside it. Steps no trajectory holds are 0.
///
/// ```
/// use r4_train::train::{TrainConfig, train};
/// let (ds, _) = r4_train::sim::arm::generate(8, 2, 0);
/// let cfg = TrainConfig { steps: 2, hidden: vec![4], ensemble: 1, ..TrainConfig::default() };
/// let bytes = r4_infer::encode(&train(&cfg, &ds, None, &|_, _, _| {})?.parts())?;
/// let model = r4_infer::OwnedModel::from_bytes(&bytes)?;
/// let (shape, r) = r4_train::eval::relabel_as_input(&model.model(), &ds, 1)?;
/// assert_eq!(shape, vec![8, ds.horizon]);
/// assert_eq!(r.len(), 8 * ds.horizon);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn relabel_as_input(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
) -> Result<(Vec<usize>, Vec<f32>), EvalError> {
    relabel_as_input_with(model, ds, threads, false)
}

/// [`relabel_as_input`], on the fused multiply-add path when `fast`.
pub fn relabel_as_input_with(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
    fast: bool,
) -> Result<(Vec<usize>, Vec<f32>), EvalError> {
    match &ds.layout {
        Some(l) if l.rows.len() == ds.total_steps() => {
            let r = step_rewards_with(model, ds, threads, fast)?;
            let mut out = vec![0.0f32; l.shape.iter().product()];
            for (&row, &x) in l.rows.iter().zip(&r) {
                out[row] = x;
            }
            Ok((l.shape.clone(), out))
        }
        _ => Ok((
            vec![ds.len(), ds.horizon.max(1)],
            relabel(model, ds, threads)?,
        )),
    }
}

/// Metrics of a model on a dataset, with the predicted returns.
pub fn evaluate(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
) -> Result<(Metrics, Vec<f64>), EvalError> {
    let r = returns(model, ds, threads)?;
    Ok((Metrics::of(&r, ds), r))
}
