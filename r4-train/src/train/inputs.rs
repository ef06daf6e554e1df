//! Network inputs: `[s, a]` rows of a dataset, normalised by per-input mean
//! and inverse std; predicted returns of a dataset under given parameters.

use r4_core::MlpShape;

use super::net;
use crate::data::Dataset;

/// Network inputs of every step of `ds`: `[obs, act]` (or `obs`), normalised.
pub fn inputs(ds: &Dataset, state_only: bool, mean: &[f32], inv_std: &[f32]) -> Vec<f32> {
    let act_dim = if state_only { 0 } else { ds.act_dim };
    step_inputs(
        &ds.obs,
        &ds.act,
        ds.obs_dim,
        act_dim,
        ds.total_steps(),
        mean,
        inv_std,
    )
}

/// Normalised network inputs `[s, a]` of `rows` steps from row-major
/// observations (`obs_dim` each) and actions (`act_dim` each; 0: state
/// only).
pub fn step_inputs(
    obs: &[f32],
    act: &[f32],
    obs_dim: usize,
    act_dim: usize,
    rows: usize,
    mean: &[f32],
    inv_std: &[f32],
) -> Vec<f32> {
    let d = mean.len();
    let mut x = Vec::with_capacity(rows * d);
    for t in 0..rows {
        x.extend_from_slice(&obs[t * obs_dim..(t + 1) * obs_dim]);
        x.extend_from_slice(&act[t * act_dim..(t + 1) * act_dim]);
    }
    for row in x.chunks_exact_mut(d.max(1)) {
        for ((v, &m), &s) in row.iter_mut().zip(mean).zip(inv_std) {
            *v = (*v - m) * s;
        }
    }
    x
}

/// Per-input mean and inverse std over every step (std 0 → inverse 1),
/// accumulated in f64 straight from the data (no copy of the inputs).
pub fn normalization(ds: &Dataset, state_only: bool) -> (Vec<f32>, Vec<f32>) {
    let act_dim = if state_only { 0 } else { ds.act_dim };
    let d = ds.obs_dim + act_dim;
    let rows = ds.total_steps();
    let row = |t: usize| {
        ds.obs[t * ds.obs_dim..(t + 1) * ds.obs_dim]
            .iter()
            .chain(&ds.act[t * act_dim..(t + 1) * act_dim])
    };
    let n = rows.max(1) as f64;
    let mut mean = vec![0.0f64; d];
    for t in 0..rows {
        for (m, &v) in mean.iter_mut().zip(row(t)) {
            *m += v as f64;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0.0f64; d];
    for t in 0..rows {
        for ((s, &v), &m) in var.iter_mut().zip(row(t)).zip(&mean) {
            *s += (v as f64 - m) * (v as f64 - m);
        }
    }
    let inv: Vec<f32> = var
        .iter()
        .map(|s| {
            let sd = (s / n).sqrt() as f32;
            if sd > 1e-6 && sd.is_finite() {
                1.0 / sd
            } else {
                1.0
            }
        })
        .collect();
    (mean.iter().map(|&m| m as f32).collect(), inv)
}

/// Predicted returns of every trajectory of `ds` under `params`, with `x` the
/// normalised inputs of `ds`.
pub fn predict_returns(
    shape: &MlpShape,
    params: &[f32],
    ds: &Dataset,
    x: &[f32],
    gamma: f64,
) -> Vec<f64> {
    let mut y = vec![0.0f32; ds.total_steps()];
    net::predict(shape, params, x, ds.total_steps(), &mut y);
    (0..ds.len())
        .map(|i| {
            let r = &y[ds.offsets[i]..ds.offsets[i + 1]];
            r4_core::returns::discounted_return(r, gamma)
        })
        .collect()
}
