//! Seconds per training step at B = 64 (one group = one trajectory per class),
//! the 100-100 MLP, on the MuJoCo Reacher and Hopper data when present
//! (`R4_DATA_DIR`, default `../shared/data`), else on the built-in arm.
//!
//! `cargo bench -p r4-train --bench train_step`

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use r4_core::MlpShape;
use r4_train::data::Dataset;
use r4_train::sampler::Sampler;
use r4_train::train::adam::Adam;
use r4_train::train::{StepEngine, TrainConfig, inputs, normalization};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn datasets() -> Vec<(String, Dataset)> {
    let dir = std::env::var_os("R4_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data"))
        });
    let mut out = Vec::new();
    for task in ["reacher", "hopper"] {
        if let Ok(ds) = Dataset::load(dir.join(format!("{task}_train.npz"))) {
            out.push((task.to_string(), ds));
        }
    }
    if out.is_empty() {
        out.push((
            "builtin-arm".to_string(),
            r4_train::sim::arm::generate(400, 4, 0).0,
        ));
    }
    out
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("train_step_b64");
    g.sample_size(30);
    for (name, ds) in datasets() {
        let (mean, inv) = normalization(&ds, false);
        let x = inputs(&ds, false, &mean, &inv);
        let shape = MlpShape::new(ds.obs_dim + ds.act_dim, &[100, 100]).unwrap();
        let cfg = TrainConfig::default();
        let sampler = Sampler::new(&ds.ratings, ds.num_classes, 1);
        for threads in [1usize, 2] {
            let mut rng = ChaCha8Rng::seed_from_u64(0);
            let mut params = r4_train::train::net::init_params(&shape, &mut rng);
            let mut adam = Adam::new(params.len(), cfg.lr, 0.0);
            let mut engine =
                StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), threads).unwrap();
            let mut picks = Vec::new();
            g.bench_function(format!("{name}/{threads}-thread"), |b| {
                b.iter(|| {
                    sampler.sample(&mut rng, 64, &mut picks);
                    let (loss, grad) = engine.loss_grad(&params, &picks);
                    adam.step(&mut params, grad);
                    loss
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
