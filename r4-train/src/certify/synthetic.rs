//! Linearly realizable rated features, for tests and benchmarks.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::features::Features;

/// A standard normal draw.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// `n` rows of `d` standard-normal features rated into `classes` classes by
/// the return `w*·Φ` at its quantiles, with the `gap` fraction of rows
/// nearest each threshold dropped first (so the margin is clearly positive
/// when `gap > 0`). Returns the features and `w*` (scaled to `‖w*‖_∞ = 1`).
///
/// ```
/// use r4_train::certify::{certify, realizable, CertifyConfig};
/// let (f, _) = realizable(300, 4, 3, 0.05, 7);
/// assert!(certify(&f, &CertifyConfig::default()).unwrap().feasible);
/// ```
pub fn realizable(n: usize, d: usize, classes: u32, gap: f64, seed: u64) -> (Features, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w: Vec<f64> = (0..d).map(|_| normal(&mut rng)).collect();
    let norm = w
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    w.iter_mut().for_each(|v| *v /= norm);
    let classes = classes.max(1);
    // Oversample, then drop the rows nearest the thresholds.
    let extra = (n as f64 * gap * f64::from(classes)).ceil() as usize;
    let m = n + extra;
    let phi: Vec<f64> = (0..m * d).map(|_| normal(&mut rng)).collect();
    let ret: Vec<f64> = phi
        .chunks_exact(d)
        .map(|r| r.iter().zip(&w).map(|(a, b)| a * b).sum())
        .collect();
    let mut sorted = ret.clone();
    sorted.sort_by(f64::total_cmp);
    let cuts: Vec<f64> = (1..classes)
        .map(|c| sorted[(c as usize * m) / classes as usize])
        .collect();
    let mut dist: Vec<(f64, usize)> = ret
        .iter()
        .enumerate()
        .map(|(i, &r)| {
            let near = cuts
                .iter()
                .map(|c| (r - c).abs())
                .fold(f64::INFINITY, f64::min);
            (near, i)
        })
        .collect();
    dist.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut keep: Vec<usize> = dist.iter().take(n).map(|&(_, i)| i).collect();
    keep.sort_unstable();
    let mut rows = Vec::with_capacity(n * d);
    let mut cls = Vec::with_capacity(n);
    for &i in &keep {
        rows.extend_from_slice(&phi[i * d..(i + 1) * d]);
        cls.push(cuts.iter().filter(|&&c| ret[i] >= c).count() as u32);
    }
    let f = Features::from_rows(rows, d, cls).expect("finite synthetic features");
    (f, w)
}
