//! Times the reward kernels of every build this CPU runs on a 12-100-100-1
//! model: one million rows through `reward_batch`, and single `reward`
//! calls, with GFLOP/s (2 × multiply-adds per row).
//!
//! `cargo run --release -p r4-infer --example kernel_timing [ROWS]`; another
//! model with `HIDDEN=64,64` (the hidden widths, comma-separated).

use std::hint::black_box;
use std::time::Instant;

use r4_infer::dispatch::{ALL, reward, reward_batch, reward_batch_fast};
use r4_infer::{ModelParts, ModelSpec, OwnedModel, encode};

fn main() {
    let rows: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let hidden: Vec<u32> = std::env::var("HIDDEN")
        .map(|h| h.split(',').map(|w| w.parse().unwrap()).collect())
        .unwrap_or(vec![100, 100]);
    let spec = ModelSpec::new(10, 2, true, &hidden).unwrap();
    let d = spec.input_dim();
    let p = spec.params_per_member().unwrap();
    let mut s = 7u32;
    let mut next = || {
        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
        (s >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    };
    let params: Vec<f32> = (0..p).map(|_| next() * 0.3).collect();
    let bytes = encode(&ModelParts {
        spec,
        input_mean: &vec![0.0; d],
        input_inv_std: &vec![1.0; d],
        params: &params,
    })
    .unwrap();
    let owned = OwnedModel::from_bytes(&bytes).unwrap();
    let m = owned.model();
    let flops = 2.0 * m.shape().macs() as f64;
    let obs: Vec<f32> = (0..rows * 10).map(|_| next()).collect();
    let act: Vec<f32> = (0..rows * 2).map(|_| next()).collect();
    let mut out = vec![0.0f32; rows];
    let mut exact = vec![0.0f32; rows];
    reward_batch(r4_infer::dispatch::Isa::best(), &m, &obs, &act, &mut exact).unwrap();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        reward_batch_fast(&m, &obs, &act, &mut out).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
    }
    let dev = out
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0f32, f32::max);
    println!(
        "fast (FMA): batch of {rows} rows {best:.3} s ({:.1} GFLOP/s); largest deviation from exact {dev:.2e} of max(1, |r|)",
        flops * rows as f64 / best / 1e9
    );
    for isa in ALL.into_iter().filter(|i| i.available()) {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            reward_batch(isa, &m, &obs, &act, &mut out).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
        }
        let n = 1_000_000usize.min(rows);
        let mut best1 = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            let mut acc = 0.0f32;
            for r in 0..n {
                acc += reward(
                    isa,
                    &m,
                    black_box(&obs[r * 10..r * 10 + 10]),
                    black_box(&act[r * 2..r * 2 + 2]),
                )
                .unwrap();
            }
            black_box(acc);
            best1 = best1.min(t.elapsed().as_secs_f64() / n as f64);
        }
        println!(
            "{isa:?}: batch of {rows} rows {:.3} s ({:.1} GFLOP/s); one reward {:.3} us ({:.1} GFLOP/s)",
            best,
            flops * rows as f64 / best / 1e9,
            best1 * 1e6,
            flops / best1 / 1e9
        );
    }
}
