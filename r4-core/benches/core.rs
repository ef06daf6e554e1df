//! Hot paths of r4-core: single-sample MLP forward, soft ranks with their VJP.
//!
//! `cargo bench -p r4-core --bench core`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use r4_core::softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig, SoftRanker};
use r4_core::{Mlp, param_count};

type Small = Mlp<12, 100, 2, { param_count(12, 100, 2) }>;
type Large = Mlp<23, 256, 3, { param_count(23, 256, 3) }>;

fn lcg(state: &mut u64) -> f32 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

fn forward(c: &mut Criterion) {
    let mut s = 1u64;
    let mut small = Box::new(Small::zeroed());
    small.params.iter_mut().for_each(|p| *p = lcg(&mut s) * 0.2);
    let mut large = Box::new(Large::zeroed());
    large.params.iter_mut().for_each(|p| *p = lcg(&mut s) * 0.1);
    let x12: [f32; 12] = core::array::from_fn(|_| lcg(&mut s));
    let x23: [f32; 23] = core::array::from_fn(|_| lcg(&mut s));
    let mut g = c.benchmark_group("mlp_forward");
    g.throughput(Throughput::Elements(1));
    g.bench_function("12-100-100-1", |b| {
        b.iter(|| small.forward(black_box(&x12)))
    });
    g.bench_function("23-256-256-256-1", |b| {
        b.iter(|| large.forward(black_box(&x23)))
    });
    let sv = small.view();
    g.bench_function("12-100-100-1 runtime-shaped", |b| {
        b.iter(|| sv.forward(black_box(&x12)).unwrap())
    });
    let soft = Box::new(
        (*small)
            .clone()
            .with_output_act(r4_core::mlp::OutputAct::Softplus),
    );
    g.bench_function("12-100-100-1 softplus", |b| {
        b.iter(|| soft.forward(black_box(&x12)))
    });
    g.finish();
}

fn softranks(c: &mut Criterion) {
    let mut g = c.benchmark_group("softrank_forward_vjp");
    for &n in &[4usize, 10, 64, 256] {
        let mut s = n as u64;
        let x: Vec<f64> = (0..n).map(|_| lcg(&mut s) as f64 * 3.0).collect();
        let gr: Vec<f64> = (0..n).map(|_| lcg(&mut s) as f64).collect();
        let mut ranks = vec![0.0; n];
        let mut dx = vec![0.0; n];
        let mut pav = Box::new(Pav::<256>::new(1.0, Regularization::L2).unwrap());
        g.bench_with_input(BenchmarkId::new("pav_l2_eps1", n), &n, |b, _| {
            b.iter(|| {
                pav.ranks(black_box(&x), &mut ranks).unwrap();
                pav.vjp(black_box(&gr), &mut dx).unwrap();
                dx[0]
            })
        });
        let mut work = vec![0.0; Sinkhorn::work_len(n)];
        let mut sk = Sinkhorn::new(SinkhornConfig::with_eps(0.1), &mut work).unwrap();
        g.bench_with_input(BenchmarkId::new("sinkhorn_eps0.1", n), &n, |b, _| {
            b.iter(|| {
                sk.ranks(black_box(&x), &mut ranks).unwrap();
                sk.vjp(black_box(&gr), &mut dx).unwrap();
                dx[0]
            })
        });
    }
    g.finish();
}

criterion_group!(benches, forward, softranks);
criterion_main!(benches);
