//! The C ABI's cost: `r4_reward` against the direct Rust call, and
//! `r4_reward_batch` on one million rows (vectorised and baseline builds).
//!
//! `cargo bench -p r4-ffi --bench ffi`; PyTorch side by side:
//! `python3 bench/pytorch_forward.py --rows 1000000 --threads 1`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use r4::*;

#[path = "../tests/common/mod.rs"]
mod common;

fn model_bytes() -> Vec<u8> {
    common::model_bytes(&[100, 100], 1, 0.3, 0.0, 1.0)
}

fn bench(c: &mut Criterion) {
    let bytes = model_bytes();
    let owned = r4_infer::OwnedModel::from_bytes(&bytes).unwrap();
    let model = owned.model();
    let mut m: *mut r4_model = std::ptr::null_mut();
    // SAFETY: valid bytes and out-pointer.
    assert_eq!(
        unsafe { r4_model_from_bytes(bytes.as_ptr(), bytes.len(), &mut m) },
        r4_status::R4_OK
    );
    let obs = [0.1f32, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7, -0.8, 0.9, 1.0];
    let act = [0.25f32, -0.5];
    let mut g = c.benchmark_group("reward_12-100-100-1");
    g.bench_function("rust Model::reward", |b| {
        b.iter(|| model.reward(black_box(&obs), black_box(&act)).unwrap())
    });
    g.bench_function("C ABI r4_reward", |b| {
        b.iter(|| {
            let mut r = 0.0f32;
            // SAFETY: live model, arrays of the stated lengths.
            let st = unsafe {
                r4_reward(
                    m,
                    black_box(obs.as_ptr()),
                    10,
                    black_box(act.as_ptr()),
                    2,
                    &mut r,
                )
            };
            debug_assert_eq!(st, r4_status::R4_OK);
            r
        })
    });
    g.finish();

    let rows = 1_000_000;
    let mut s = 1u32;
    let mut next = || {
        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
        (s >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    };
    let obs: Vec<f32> = (0..rows * 10).map(|_| next()).collect();
    let act: Vec<f32> = (0..rows * 2).map(|_| next()).collect();
    let mut out = vec![0.0f32; rows];
    let mut g = c.benchmark_group("batch_1M_rows_12-100-100-1");
    g.sample_size(10);
    g.throughput(Throughput::Elements(rows as u64));
    g.bench_function(
        format!("r4_reward_batch ({:?})", r4::batch::Isa::best()),
        |b| {
            // SAFETY: live model, arrays of the stated sizes.
            b.iter(|| unsafe {
                r4_reward_batch(m, obs.as_ptr(), act.as_ptr(), rows, out.as_mut_ptr())
            })
        },
    );
    g.bench_function("r4_reward_batch_fast (FMA)", |b| {
        // SAFETY: live model, arrays of the stated sizes.
        b.iter(|| unsafe {
            r4_reward_batch_fast(m, obs.as_ptr(), act.as_ptr(), rows, out.as_mut_ptr())
        })
    });
    g.bench_function("r4_reward_batch_mt (2 threads)", |b| {
        // SAFETY: live model, arrays of the stated sizes.
        b.iter(|| unsafe {
            r4_reward_batch_mt(m, obs.as_ptr(), act.as_ptr(), rows, out.as_mut_ptr(), 2, 0)
        })
    });
    for isa in [
        r4::batch::Isa::Avx512,
        r4::batch::Isa::Avx2,
        r4::batch::Isa::Baseline,
    ] {
        g.bench_function(format!("{isa:?} build"), |b| {
            b.iter(|| r4::batch::rewards_with(isa, &model, &obs, &act, &mut out).unwrap())
        });
    }
    g.finish();
    // SAFETY: model from r4_model_from_bytes.
    unsafe { r4_model_free(m) };
}

criterion_group!(benches, bench);
criterion_main!(benches);
