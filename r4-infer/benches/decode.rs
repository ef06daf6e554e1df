//! Decode time and file size of typical reward models.
//!
//! `cargo bench -p r4-infer --bench decode`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use r4_core::{Mlp, param_count};
use r4_infer::{ModelParts, ModelSpec, decode, encode};

fn model(obs: u32, act: u32, hidden: &[u32]) -> (ModelSpec, Vec<f32>, Vec<f32>) {
    let spec = ModelSpec::new(obs, act, true, hidden).unwrap();
    let d = spec.input_dim();
    let p = spec.params_per_member().unwrap();
    let mut s = 1u32;
    let params = (0..p)
        .map(|_| {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (s >> 8) as f32 / (1u32 << 24) as f32 - 0.5
        })
        .collect();
    let mut norm = vec![0.0; d];
    norm.extend(std::iter::repeat_n(1.0, d));
    (spec, norm, params)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("decode");
    for (name, obs, act, hidden) in [
        ("12-100-100-1", 10u32, 2u32, vec![100u32, 100]),
        ("23-256-256-256-1", 20, 3, vec![256, 256, 256]),
    ] {
        let (spec, norm, params) = model(obs, act, &hidden);
        let d = spec.input_dim();
        let bytes = encode(&ModelParts {
            spec,
            input_mean: &norm[..d],
            input_inv_std: &norm[d..],
            params: &params,
        })
        .unwrap();
        let overhead = bytes.len() - 4 * params.len();
        println!(
            "{name}: {} parameters, file {} bytes, {} bytes beyond 4 per parameter ({} of them input normalisation)",
            params.len(),
            bytes.len(),
            overhead,
            8 * d
        );
        let mut storage = vec![0.0f32; decode(&bytes).unwrap().float_count()];
        g.bench_function(format!("{name}/validate"), |b| {
            b.iter(|| decode(black_box(&bytes)).unwrap().float_count())
        });
        g.bench_function(format!("{name}/validate+copy"), |b| {
            b.iter(|| {
                decode(black_box(&bytes))
                    .unwrap()
                    .load_into(&mut storage)
                    .unwrap()
                    .members()
            })
        });
        if name == "12-100-100-1" {
            g.bench_function(format!("{name}/validate+fixed"), |b| {
                b.iter(|| {
                    let m: Mlp<12, 100, 2, { param_count(12, 100, 2) }> =
                        decode(black_box(&bytes)).unwrap().to_fixed(0).unwrap();
                    m.params[0]
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
