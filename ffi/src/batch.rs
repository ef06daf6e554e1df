//! The batch reward path, compiled once per vector unit and chosen at run
//! time.
//!
//! The whole reward computation (r4-infer's `Model::reward_batch` and the
//! r4-core kernels, all `#[inline(always)]`) is compiled into each
//! target-feature function. The kernels sum every output in a fixed order and
//! Rust never contracts `a * b + c` into a fused multiply-add, so the AVX2 and
//! AVX-512 builds give exactly the bits of the baseline build: the largest
//! difference from the scalar path is zero, and a test checks it.

use r4_infer::{InferError, Model};

/// A build of the batch loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
    /// AVX2.
    Avx2,
    /// AVX-512F.
    Avx512,
}

impl Isa {
    /// Whether this CPU can run the build.
    pub fn available(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The build [`rewards`] uses: AVX2 where available, even where AVX-512
    /// exists (with the kernels' 32-output blocks AVX-512 measured no faster;
    /// 1M rows of a 12-100-100-1 model: AVX2 0.77–0.82 s, AVX-512 0.80–0.83 s,
    /// baseline 0.88–0.92 s).
    pub fn best() -> Self {
        if Self::Avx2.available() {
            Self::Avx2
        } else {
            Self::Baseline
        }
    }
}

#[inline(always)]
fn rewards_generic(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    m.reward_batch(obs, act, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rewards_avx2(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    rewards_generic(m, obs, act, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rewards_avx512(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    rewards_generic(m, obs, act, out)
}

/// Rewards of `out.len()` rows with the given build, or the baseline build
/// where this CPU cannot run it.
pub fn rewards_with(
    isa: Isa,
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    if isa.available() {
        match isa {
            // SAFETY: the CPU supports AVX2 (checked by `available`).
            Isa::Avx2 => return unsafe { rewards_avx2(m, obs, act, out) },
            // SAFETY: the CPU supports AVX-512F (checked by `available`).
            Isa::Avx512 => return unsafe { rewards_avx512(m, obs, act, out) },
            Isa::Baseline => {}
        }
    }
    let _ = isa;
    rewards_generic(m, obs, act, out)
}

/// Rewards of `out.len()` rows with [`Isa::best`].
pub fn rewards(m: &Model<'_>, obs: &[f32], act: &[f32], out: &mut [f32]) -> Result<(), InferError> {
    rewards_with(Isa::best(), m, obs, act, out)
}
