//! The batch reward path, compiled for the widest vector unit available and
//! chosen at run time.
//!
//! The whole reward computation (r4-infer's `Model::reward_batch` and the
//! r4-core kernels, all `#[inline(always)]`) is compiled into each
//! target-feature function. The kernels sum every output in a fixed order and
//! Rust never contracts `a * b + c` into a fused multiply-add, so the AVX2 and
//! AVX-512 builds give exactly the bits of the baseline build: the largest
//! difference from the scalar path is zero, and a test checks it.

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

/// Which implementation [`rewards`] uses on this CPU. AVX2 is used even where
/// AVX-512 exists: with the kernels' 32-output blocks AVX-512 measured no
/// faster (1M rows of a 12-100-100-1 model: AVX2 0.77–0.82 s, AVX-512
/// 0.80–0.83 s, baseline 0.88–0.92 s).
pub fn isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
    }
    "baseline"
}

/// Rewards of `out.len()` rows, on the widest useful vector unit the CPU has.
pub fn rewards(m: &Model<'_>, obs: &[f32], act: &[f32], out: &mut [f32]) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { rewards_avx2(m, obs, act, out) };
        }
    }
    rewards_generic(m, obs, act, out)
}

/// The AVX-512 build (falls back to the baseline where AVX-512F is missing),
/// for benchmarks and tests.
pub fn rewards_avx512_build(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { rewards_avx512(m, obs, act, out) };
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

/// The AVX2 build (falls back to the baseline where AVX2 is missing), for
/// benchmarks and tests.
pub fn rewards_avx2_build(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { rewards_avx2(m, obs, act, out) };
        }
    }
    rewards_generic(m, obs, act, out)
}
