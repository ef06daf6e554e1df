//! Shared helpers of the r4-infer tests.
#![allow(dead_code)]

use r4_infer::{ModelParts, ModelSpec, SoftRankKind, SoftRankSpec, TrainInfo};

pub struct Rng(pub u64);
impl Rng {
    pub fn f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

/// Owned pieces of a model.
pub struct Owned {
    pub spec: ModelSpec,
    pub mean: Vec<f32>,
    pub inv_std: Vec<f32>,
    pub params: Vec<f32>,
}

impl Owned {
    pub fn parts(&self) -> ModelParts<'_> {
        ModelParts {
            spec: self.spec,
            input_mean: &self.mean,
            input_inv_std: &self.inv_std,
            params: &self.params,
        }
    }
}

pub fn random_model(
    seed: u64,
    obs: u32,
    act: u32,
    uses_action: bool,
    hidden: &[u32],
    members: u32,
) -> Owned {
    let mut r = Rng(seed);
    let mut spec = ModelSpec::new(obs, act, uses_action, hidden).unwrap();
    spec.members = members;
    spec.output_scale = 0.75;
    spec.gamma = 0.99;
    spec.num_classes = 4;
    spec.soft_rank = SoftRankSpec {
        kind: SoftRankKind::PavL2,
        eps: 1.0,
        zscore: false,
    };
    spec.train = TrainInfo {
        steps: 1500,
        batch: 64,
        lr: 3e-4,
        l2: 0.0,
        seed,
        trajectories: 400,
    };
    let d = spec.input_dim();
    let p = spec.params_per_member().unwrap() * members as usize;
    Owned {
        spec,
        mean: (0..d).map(|_| r.f32() * 0.5).collect(),
        inv_std: (0..d).map(|_| 1.0 + r.f32() * 0.5).collect(),
        params: (0..p).map(|_| r.f32() * 0.6).collect(),
    }
}

/// The committed golden model: 2 obs + 1 act, one hidden layer of 4, 2 members.
pub fn golden_model() -> Owned {
    random_model(2026, 2, 1, true, &[4], 2)
}

/// A copy of `bytes` starting on a 4-byte boundary (for the zero-copy path).
pub fn aligned(bytes: &[u8]) -> Vec<u32> {
    let mut v = vec![0u32; bytes.len().div_ceil(4)];
    bytemuck::cast_slice_mut::<u32, u8>(&mut v)[..bytes.len()].copy_from_slice(bytes);
    v
}

/// A fresh temporary folder, removed when the value drops.
#[allow(dead_code)]
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("r4-infer-test-")
        .tempdir()
        .expect("temporary folder")
}
