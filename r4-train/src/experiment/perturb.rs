//! Perturbations of a dataset's ratings: label noise and re-rating.

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::ExperimentError;
use crate::data::Dataset;

/// Moves `round(η N)` ratings (chosen with `seed`) to a neighbouring class:
/// up or down at random, inward at the ends.
pub fn add_noise(ds: &Dataset, eta: f64, seed: u64) -> Dataset {
    let mut out = ds.clone();
    let n = ds.len();
    let k = ds.num_classes as u32;
    let m = ((eta.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4E01_5E00);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut rng);
    for &i in &idx[..m] {
        let c = out.ratings[i];
        let up = rng.random_range(0..2u32) == 1;
        out.ratings[i] = if k < 2 {
            c
        } else if c == 0 || (up && c + 1 < k) {
            c + 1
        } else {
            c - 1
        };
    }
    out
}

/// Re-rates `ds` into `n` equally filled classes by quantiles of its true
/// returns.
pub fn rerate(ds: &Dataset, n: usize) -> Result<Dataset, ExperimentError> {
    let tr = ds
        .true_return
        .as_ref()
        .ok_or(ExperimentError::NoTrueReturns { what: "re-rating" })?;
    if n < 2 || n > ds.len() {
        return Err(ExperimentError::Classes {
            classes: n,
            trajectories: ds.len(),
        });
    }
    let mut sorted = tr.clone();
    sorted.sort_by(f64::total_cmp);
    let th: Vec<f64> = (1..n).map(|k| sorted[k * sorted.len() / n]).collect();
    let mut out = ds.clone();
    out.ratings = tr
        .iter()
        .map(|r| th.iter().filter(|&&t| *r >= t).count() as u32)
        .collect();
    out.num_classes = out.ratings.iter().max().map_or(0, |&m| m as usize + 1);
    let mut counts = vec![0usize; out.num_classes];
    for &r in &out.ratings {
        counts[r as usize] += 1;
    }
    if out.num_classes != n || counts.contains(&0) {
        return Err(ExperimentError::Ties { classes: n, counts });
    }
    Ok(out)
}
