//! Evaluating a saved model on a dataset through the deployment path
//! (r4-infer's heap-free [`Model`]), in parallel over trajectories.

use r4_infer::{InferError, Model};

use crate::data::Dataset;
use crate::train::Metrics;

/// Why a model and a dataset do not fit together.
fn check_dims(model: &Model<'_>, ds: &Dataset) -> Result<(), String> {
    if model.obs_dim() != ds.obs_dim {
        return Err(format!(
            "model expects {} observation values, data has {}",
            model.obs_dim(),
            ds.obs_dim
        ));
    }
    if model.act_dim() > 0 && model.act_dim() != ds.act_dim {
        return Err(format!(
            "model expects {} action values, data has {}",
            model.act_dim(),
            ds.act_dim
        ));
    }
    Ok(())
}

fn threads_or_all(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

/// Runs `f(i, out_i)` for every trajectory on `threads` threads, `out` split
/// into per-trajectory chunks of `per` values.
fn par_trajectories<T: Send>(
    n: usize,
    per: usize,
    out: &mut [T],
    threads: usize,
    f: impl Fn(usize, &mut [T]) -> Result<(), InferError> + Sync,
) -> Result<(), InferError> {
    let threads = threads_or_all(threads).clamp(1, n.max(1));
    let chunk = n.div_ceil(threads).max(1);
    let mut result = Ok(());
    std::thread::scope(|s| {
        let handles: Vec<_> = out
            .chunks_mut(chunk * per.max(1))
            .enumerate()
            .map(|(c, part)| {
                let f = &f;
                s.spawn(move || {
                    for (k, o) in part.chunks_mut(per.max(1)).enumerate() {
                        f(c * chunk + k, o)?;
                    }
                    Ok::<(), InferError>(())
                })
            })
            .collect();
        for h in handles {
            match h.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => result = Err(e),
                Err(_) => result = Err(InferError::Malformed("evaluation thread panicked")),
            }
        }
    });
    result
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
pub fn returns(model: &Model<'_>, ds: &Dataset, threads: usize) -> Result<Vec<f64>, String> {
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
    })
    .map_err(|e| e.to_string())?;
    Ok(out)
}

/// Per-step rewards as an `[N, H]` row-major array (`H` = the data's
/// horizon), zeros past each trajectory's length.
pub fn relabel(model: &Model<'_>, ds: &Dataset, threads: usize) -> Result<Vec<f32>, String> {
    check_dims(model, ds)?;
    let h = ds.horizon.max(1);
    let mut out = vec![0.0f32; ds.len() * h];
    par_trajectories(ds.len(), h, &mut out, threads, |i, o| {
        let (a, b) = (ds.offsets[i], ds.offsets[i + 1]);
        // One batch call per trajectory: the same bits as the C ABI's r4_reward.
        model.reward_batch(
            &ds.obs[a * ds.obs_dim..b * ds.obs_dim],
            traj_act(model, ds, a, b),
            &mut o[..b - a],
        )
    })
    .map_err(|e| e.to_string())?;
    Ok(out)
}

/// Metrics of a model on a dataset, with the predicted returns.
pub fn evaluate(
    model: &Model<'_>,
    ds: &Dataset,
    threads: usize,
) -> Result<(Metrics, Vec<f64>), String> {
    let r = returns(model, ds, threads)?;
    Ok((Metrics::of(&r, ds), r))
}
