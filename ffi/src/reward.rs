//! Rewards of one step (mean, or mean and spread) and the return of one
//! trajectory.

use crate::boundary::{count, guard, slice, write};
use crate::status::r4_status;
use crate::storage::{model_ref, r4_model};

/// The model and the observation and action of one step.
///
/// # Safety
/// `model` must be NULL or live; `obs`/`act` must point to `obs_len`/`act_len`
/// floats (or be NULL with a length of 0) that outlive `'a`.
unsafe fn step_args<'a>(
    model: *const r4_model,
    obs: *const f32,
    obs_len: usize,
    act: *const f32,
    act_len: usize,
) -> Result<(r4_infer::Model<'a>, &'a [f32], &'a [f32]), r4_status> {
    // SAFETY: forwarded contract.
    unsafe {
        Ok((
            model_ref(model)?.model(),
            slice(obs, obs_len)?,
            slice(act, act_len)?,
        ))
    }
}

/// Reward for one (observation, action): the ensemble mean, bit-identical to
/// r4-infer's `Model::reward`. `act` may be NULL when `act_len` is 0 (a
/// state-only model). `*out` is written only on success.
///
/// Real-time safe: no allocation, lock or system call.
///
/// # Safety
/// `model` must be a live model; `obs`/`act` must point to `obs_len`/`act_len`
/// floats; `out` must be valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_reward(
    model: *const r4_model,
    obs: *const f32,
    obs_len: usize,
    act: *const f32,
    act_len: usize,
    out: *mut f32,
) -> r4_status {
    guard(|| {
        // SAFETY: all per the contract above.
        let (m, o, a) = unsafe { step_args(model, obs, obs_len, act, act_len) }?;
        let r = m.reward(o, a)?;
        // SAFETY: per the contract (NULL is refused by `write`).
        unsafe { write(out, r) }
    })
}

/// Ensemble mean and standard deviation (epistemic uncertainty) for one
/// (observation, action). Outputs are written only on success.
///
/// # Safety
/// As `r4_reward`; `mean` and `std` must be valid pointers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_reward_ensemble(
    model: *const r4_model,
    obs: *const f32,
    obs_len: usize,
    act: *const f32,
    act_len: usize,
    mean: *mut f32,
    std: *mut f32,
) -> r4_status {
    guard(|| {
        // SAFETY: all per the contract above.
        let (m, o, a) = unsafe { step_args(model, obs, obs_len, act, act_len) }?;
        crate::boundary::non_null([mean.is_null(), std.is_null()])?;
        let (mu, sd) = m.reward_ensemble(o, a)?;
        // SAFETY: both checked non-null; writable per the contract.
        unsafe {
            write(mean, mu)?;
            write(std, sd)
        }
    })
}

/// Predicted return `Σ_t γ^t r(s_t, a_t)` of a trajectory of `steps` steps
/// (`obs` `[steps, obs_dim]`, `act` `[steps, act_dim]`), in double precision
/// with the model's γ.
///
/// # Safety
/// As `r4_reward_batch`; `out` must be a valid pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_return(
    model: *const r4_model,
    obs: *const f32,
    act: *const f32,
    steps: usize,
    out: *mut f64,
) -> r4_status {
    guard(|| {
        // SAFETY: per the contract.
        let m = unsafe { model_ref(model) }?.model();
        let (no, na) = (
            count::<f32>(steps, m.obs_dim())?,
            count::<f32>(steps, m.act_dim())?,
        );
        crate::boundary::non_null([out.is_null()])?;
        // SAFETY: the caller guarantees the stated sizes.
        let (o, a) = unsafe { (slice(obs, no)?, slice(act, na)?) };
        let g = m.trajectory_return(o, a, steps)?;
        // SAFETY: checked non-null.
        unsafe { write(out, g) }
    })
}
