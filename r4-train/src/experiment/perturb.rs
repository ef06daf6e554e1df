//! Perturbations of a dataset's ratings: label noise and re-rating.

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::ExperimentError;
use crate::data::Dataset;

/// How label noise is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum NoiseModel {
    /// The R4 paper's (IRLL/R4 `src/main.py`, `noisy_bins`): `⌊η N⌋` times,
    /// pick a class uniformly, a neighbouring class (inward at the ends, up
    /// or down at random otherwise) and one trajectory of each, and swap
    /// their labels. Class sizes are kept; a later swap may undo an earlier
    /// one. See [`swap_noise`].
    #[default]
    #[serde(rename = "swap")]
    Swap,
    /// `round(η N)` distinct trajectories each moved to a neighbouring class
    /// (class sizes change). See [`add_noise`].
    #[serde(rename = "move")]
    Move,
}

impl NoiseModel {
    /// `ds` with noise of strength `eta` made this way.
    pub fn apply(self, ds: &Dataset, eta: f64, seed: u64) -> Dataset {
        match self {
            Self::Swap => swap_noise(ds, eta, seed),
            Self::Move => add_noise(ds, eta, seed),
        }
    }
}

/// The R4 paper's label noise ([`NoiseModel::Swap`]): `⌊η N⌋` swaps of the
/// labels of two trajectories in neighbouring classes.
///
/// ```
/// use r4_train::experiment::swap_noise;
/// let (ds, _) = r4_train::sim::arm::generate(40, 4, 1);
/// let noisy = swap_noise(&ds, 0.25, 7);
/// assert_eq!(noisy.class_counts(), ds.class_counts());
/// assert_ne!(noisy.ratings, ds.ratings);
/// ```
pub fn swap_noise(ds: &Dataset, eta: f64, seed: u64) -> Dataset {
    let mut out = ds.clone();
    let k = ds.num_classes;
    if k < 2 {
        return out;
    }
    let swaps = (eta.clamp(0.0, 1.0) * ds.len() as f64).floor() as usize;
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); k];
    for (i, &c) in ds.ratings.iter().enumerate() {
        members[c as usize].push(i);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5AA9_0015);
    for _ in 0..swaps {
        let src = rng.random_range(0..k);
        let dst = if src == 0 {
            1
        } else if src == k - 1 {
            src - 1
        } else if rng.random_range(0.0..1.0) < 0.5 {
            src + 1
        } else {
            src - 1
        };
        if members[src].is_empty() || members[dst].is_empty() {
            continue;
        }
        let si = rng.random_range(0..members[src].len());
        let di = rng.random_range(0..members[dst].len());
        let (a, b) = (members[src][si], members[dst][di]);
        members[src][si] = b;
        members[dst][di] = a;
        out.ratings[a] = dst as u32;
        out.ratings[b] = src as u32;
    }
    out
}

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
