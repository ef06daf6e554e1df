//! Certificate LP on synthetic realizable data: constraint generation (the
//! default) against solving the whole LP at once.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use r4_train::certify::{CertifyConfig, certify, realizable};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("certify");
    g.sample_size(10);
    for &(n, d) in &[(1000usize, 12usize), (1000, 64), (10_000, 12), (10_000, 64)] {
        let (f, _) = realizable(n, d, 3, 0.0, 1);
        let cg = CertifyConfig::default();
        let direct = CertifyConfig {
            direct_rows: usize::MAX,
            ..CertifyConfig::default()
        };
        let id = format!("n{n}_d{d}");
        g.bench_function(BenchmarkId::new("generated", &id), |b| {
            b.iter(|| certify(&f, &cg).unwrap())
        });
        g.bench_function(BenchmarkId::new("direct", &id), |b| {
            b.iter(|| certify(&f, &direct).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
