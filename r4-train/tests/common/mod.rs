//! Helpers shared by r4-train's integration tests (each test binary uses a
//! different subset).
#![allow(dead_code)]

use r4_train::data::Dataset;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A fresh temporary folder, removed when the value drops.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("r4-test-")
        .tempdir()
        .expect("temporary folder")
}

/// A deterministic value in [-1, 1) (a linear congruential generator).
pub fn lcg(s: &mut u64) -> f32 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Trajectories whose true reward is `w · [s, a]` (in the linear class) or a
/// fixed nonlinear function, rated into `classes` by return quantiles.
pub fn synthetic(n: usize, classes: usize, seed: u64, nonlinear: bool) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (od, ad) = (5, 2);
    let w = [0.8f32, -0.5, 0.3, 0.0, 1.0, -0.7, 0.2];
    let mut trajs = Vec::new();
    let mut returns = Vec::new();
    for i in 0..n {
        let len = 5 + (i % 11);
        let bias: f32 = rng.random_range(-1.0..1.0);
        let mut o = Vec::new();
        let mut a = Vec::new();
        let mut g = 0.0f64;
        for _ in 0..len {
            let s: Vec<f32> = (0..od)
                .map(|_| rng.random_range(-1.0f32..1.0) + bias)
                .collect();
            let u: Vec<f32> = (0..ad).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let x: Vec<f32> = s.iter().chain(&u).copied().collect();
            let lin: f32 = x.iter().zip(&w).map(|(a, b)| a * b).sum();
            g += if nonlinear {
                (lin.abs() - 0.5 * x[0] * x[1]) as f64
            } else {
                lin as f64
            };
            o.extend(s);
            a.extend(u);
        }
        returns.push(g);
        trajs.push((o, a, 0, Some(g)));
    }
    let mut sorted = returns.clone();
    sorted.sort_by(f64::total_cmp);
    let th: Vec<f64> = (1..classes).map(|k| sorted[k * n / classes]).collect();
    for (t, g) in trajs.iter_mut().zip(&returns) {
        t.2 = th.iter().filter(|&&x| *g >= x).count() as i64;
    }
    Dataset::from_trajectories(std::path::Path::new("synthetic"), od, ad, trajs).unwrap()
}
