//! The per-step loss on predicted returns alone (no network): 64 groups of 4
//! trajectories, loss and gradient, for R4 (PAV L2, Sinkhorn at the default
//! ε), R4 plus Bradley–Terry (`--loss rmse-bt`) and the RbRL and
//! Bradley–Terry baselines.
//!
//! `cargo bench -p r4-train --bench losses`

use criterion::{Criterion, criterion_group, criterion_main};
use r4_core::loss::{rmse, rmse_scratch_len};
use r4_core::softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig};
use r4_train::losses::{RBRL_K, bradley_terry, rbrl, rbrl_adaptive};
use r4_train::train::SINKHORN_EPS;

const GROUPS: usize = 64;
const K: usize = 4;

fn bench(c: &mut Criterion) {
    // Returns roughly ordered by class, with overlap.
    let returns: Vec<f64> = (0..GROUPS * K)
        .map(|i| (i % K) as f64 + ((i * 7919) % 100) as f64 / 60.0)
        .collect();
    let classes: Vec<u32> = (0..GROUPS * K).map(|i| (i % K) as u32).collect();
    let targets: Vec<f64> = (0..K).map(|k| k as f64).collect();
    let mut scratch = vec![0.0; rmse_scratch_len(K)];
    let mut grad = vec![0.0; GROUPS * K];
    let mut g = c.benchmark_group("loss_64x4");
    let mut pav: Pav<16> = Pav::new(1.0, Regularization::L2).unwrap();
    g.bench_function("r4-pav-l2", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for (r, gr) in returns.chunks(K).zip(grad.chunks_mut(K)) {
                total += rmse(&mut pav, r, &targets, false, &mut scratch, gr).unwrap();
            }
            total
        })
    });
    let mut work = vec![0.0; Sinkhorn::work_len(K)];
    g.bench_function("r4-sinkhorn", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for (r, gr) in returns.chunks(K).zip(grad.chunks_mut(K)) {
                let mut s =
                    Sinkhorn::new(SinkhornConfig::with_eps(SINKHORN_EPS), &mut work).unwrap();
                total += rmse(&mut s, r, &targets, false, &mut scratch, gr).unwrap();
            }
            total
        })
    });
    g.bench_function("bradley-terry", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for ((r, c), gr) in returns
                .chunks(K)
                .zip(classes.chunks(K))
                .zip(grad.chunks_mut(K))
            {
                total += bradley_terry(r, c, gr);
            }
            total
        })
    });
    let mut gbt = vec![0.0; K];
    g.bench_function("r4-pav-l2+bradley-terry", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for ((r, c), gr) in returns
                .chunks(K)
                .zip(classes.chunks(K))
                .zip(grad.chunks_mut(K))
            {
                total += rmse(&mut pav, r, &targets, false, &mut scratch, gr).unwrap();
                total += bradley_terry(r, c, &mut gbt);
                gr.iter_mut().zip(&gbt).for_each(|(a, b)| *a += b);
            }
            total
        })
    });
    g.bench_function("rbrl", |b| {
        b.iter(|| rbrl_adaptive(&returns, &classes, K, RBRL_K, &mut grad))
    });
    g.bench_function("rbrl_fixed", |b| {
        b.iter(|| rbrl(&returns, &classes, K, RBRL_K, &mut grad))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
