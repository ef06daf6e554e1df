//! The batch reward path, compiled for the widest vector unit available and
//! chosen at run time.
//!
//! The network kernels (r4-core) sum every output in a fixed order and Rust
//! never contracts `a * b + c` into a fused multiply-add, so the AVX2 and
//! AVX-512 builds of this loop give exactly the bits of the baseline build:
//! the largest difference from the scalar path is zero, and a test checks it.

use r4_infer::{InferError, Model};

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

/// Which implementation [`rewards`] uses on this CPU.
pub fn isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
    }
    "baseline"
}

/// Rewards of `out.len()` rows, on the widest vector unit the CPU has.
pub fn rewards(m: &Model<'_>, obs: &[f32], act: &[f32], out: &mut [f32]) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { rewards_avx512(m, obs, act, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { rewards_avx2(m, obs, act, out) };
        }
    }
    rewards_generic(m, obs, act, out)
}

/// The baseline build, for comparison in tests and benchmarks.
pub fn rewards_baseline(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    rewards_generic(m, obs, act, out)
}
