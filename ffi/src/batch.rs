//! The batch reward path, on r4-infer's run-time dispatch
//! ([`r4_infer::dispatch`]): each vector unit's build of the row-blocked
//! kernels, chosen once per process. Every build gives the bits of the
//! baseline build (tests check each one the CPU runs).

use r4_infer::{InferError, Model};

pub use r4_infer::dispatch::Isa;

use crate::boundary::{count, guard, non_null, slice};
use crate::status::r4_status::{self, *};
use crate::storage::{model_ref, r4_model};

/// Rewards of `out.len()` rows with the given build, or the baseline build
/// where this CPU cannot run it.
pub fn rewards_with(
    isa: Isa,
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    r4_infer::dispatch::reward_batch(isa, m, obs, act, out)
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
    // SAFETY: per the contract, forwarded unchanged; one thread starts nothing.
    unsafe { batch_entry(model, obs, act, rows, out, 1, false) }
}

/// Like `r4_reward_batch` on the host's fastest arithmetic: fused
/// multiply-adds where the CPU has them (AVX-512 or AVX2 with FMA), so the
/// rewards differ from `r4_reward`'s in the last bits (within 1e-5 of
/// max(1, |r|), see the README). For host-side relabelling where
/// bit-identity with the device does not matter. Real-time safe.
///
/// # Safety
/// As for `r4_reward_batch`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_reward_batch_fast(
    model: *const r4_model,
    obs: *const f32,
    act: *const f32,
    rows: usize,
    out: *mut f32,
) -> r4_status {
    // SAFETY: per the contract, forwarded unchanged.
    unsafe { batch_entry(model, obs, act, rows, out, 1, true) }
}

/// `r4_reward_batch` (or, with `fast` non-zero, `r4_reward_batch_fast`) on
/// `threads` threads (0: every core): the rows are split into contiguous
/// parts, one per thread, so the rewards do not depend on the thread count.
/// Starts threads: not for a real-time loop.
///
/// # Safety
/// As for `r4_reward_batch`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_reward_batch_mt(
    model: *const r4_model,
    obs: *const f32,
    act: *const f32,
    rows: usize,
    out: *mut f32,
    threads: usize,
    fast: i32,
) -> r4_status {
    // SAFETY: per the contract, forwarded unchanged.
    unsafe { batch_entry(model, obs, act, rows, out, threads, fast != 0) }
}

/// The checks of `r4_reward_batch`, then the rows on `threads` threads.
///
/// # Safety
/// As for `r4_reward_batch`.
unsafe fn batch_entry(
    model: *const r4_model,
    obs: *const f32,
    act: *const f32,
    rows: usize,
    out: *mut f32,
    threads: usize,
    fast: bool,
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
        if o.iter().chain(a).any(|v| !v.is_finite()) {
            return Err(R4_NON_FINITE_INPUT);
        }
        // SAFETY: `out` is non-null with room for `rows` floats per the
        // contract, and `rows` floats span at most isize::MAX bytes (checked).
        let dst = unsafe { std::slice::from_raw_parts_mut(out, rows) };
        Ok(rewards_threaded(&m, o, a, dst, threads, fast)?)
    })
}

/// Rewards of `out.len()` rows on `threads` threads (0: every core):
/// [`Model::reward_rows`], r4-infer's one row split, so the bits do not
/// depend on the count; the exact path, or the fused multiply-add one when
/// `fast`. One thread (or too few rows for two parts) runs on the caller's
/// thread and starts nothing.
pub fn rewards_threaded(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
    threads: usize,
    fast: bool,
) -> Result<(), InferError> {
    m.reward_rows(obs, act, out, threads, fast)
}
