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

use crate::boundary::{count, guard, non_null, slice};
use crate::status::r4_status::{self, *};
use crate::storage::{model_ref, r4_model};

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

/// The baseline build in a frame of its own (so the dispatcher's frame holds
/// no scratch and the stack of a batch call is one build's).
#[inline(never)]
fn rewards_baseline(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    rewards_generic(m, obs, act, out)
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
    rewards_baseline(m, obs, act, out)
}

/// Rewards of `out.len()` rows with [`Isa::best`].
pub fn rewards(m: &Model<'_>, obs: &[f32], act: &[f32], out: &mut [f32]) -> Result<(), InferError> {
    rewards_with(Isa::best(), m, obs, act, out)
}

/// Rewards for `rows` rows (replay-buffer relabeling): `obs` is row-major
/// `[rows, obs_dim]`, `act` `[rows, act_dim]` (NULL for a state-only model),
/// `out` receives `rows` rewards. Uses the widest vector unit the CPU has
/// (AVX-512 / AVX2, detected at run time) and gives the same bits as
/// `r4_reward` row by row. Inputs are all checked before anything is written;
/// only a reward that overflows to infinity (`R4_NON_FINITE_INPUT`) can stop
/// the batch after some rows of `out` were written.
///
/// Real-time safe: no allocation, lock or system call.
///
/// # Safety
/// `model` must be a live model; the arrays must hold the stated sizes;
/// `out` must have room for `rows` floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_reward_batch(
    model: *const r4_model,
    obs: *const f32,
    act: *const f32,
    rows: usize,
    out: *mut f32,
) -> r4_status {
    guard(|| {
        // SAFETY: per the contract.
        let m = unsafe { model_ref(model) }?.model();
        let (no, na) = (
            count::<f32>(rows, m.obs_dim())?,
            count::<f32>(rows, m.act_dim())?,
        );
        count::<f32>(rows, 1)?;
        non_null([out.is_null() && rows > 0])?;
        // SAFETY: the caller guarantees the stated sizes.
        let (o, a) = unsafe { (slice(obs, no)?, slice(act, na)?) };
        if rows == 0 {
            return Ok(());
        }
        // Validate every input first so that `out` is untouched on error.
        if o.iter().chain(a).any(|v| !v.is_finite()) {
            return Err(R4_NON_FINITE_INPUT);
        }
        // SAFETY: `out` is non-null with room for `rows` floats per the
        // contract, and `rows` floats span at most isize::MAX bytes (checked).
        let dst = unsafe { std::slice::from_raw_parts_mut(out, rows) };
        Ok(rewards(&m, o, a, dst)?)
    })
}
