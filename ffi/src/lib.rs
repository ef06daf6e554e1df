//! # r4-ffi
//!
//! The C ABI of r4 (`include/r4.h`, generated from this file by cbindgen):
//! load an r4 reward model and evaluate it from C or C++ control loops.
//!
//! ```text
//! model.r4 ─> r4_model_from_bytes / r4_model_from_file / r4_model_init (caller memory)
//!         ─> r4_reward / r4_reward_ensemble / r4_reward_batch / r4_return ─> control loop, replay buffer
//! ```
//!
//! Conventions (after rustls-ffi):
//!
//! * every fallible function returns an [`r4_status`]; `R4_OK` is 0 and
//!   [`r4_status_message`] gives a static message for each value;
//! * out-parameters are written only on success;
//! * every pointer is checked for NULL; lengths are passed explicitly and
//!   checked against the model;
//! * panics never cross the boundary (`R4_PANIC`);
//! * every constructor has a matching [`r4_model_free`] (a no-op for models
//!   placed in caller memory by [`r4_model_init`]).
//!
//! The reward calls are real-time safe: no allocation, lock or system call,
//! bounded stack scratch (at most 13 KiB), and safe to call concurrently on
//! one model from several threads.
#![deny(missing_docs)]
#![allow(non_camel_case_types)]

use std::ffi::{CStr, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use r4_infer::{InferError, Model, ModelRef};

pub mod batch;

/// Status of every fallible call. `R4_OK` is 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum r4_status {
    /// Success.
    R4_OK = 0,
    /// A required pointer argument was NULL.
    R4_NULL_POINTER = 1,
    /// The bytes are not an r4 model (bad magic).
    R4_BAD_MAGIC = 2,
    /// The model file's format version is not supported.
    R4_UNSUPPORTED_VERSION = 3,
    /// The model file's checksum does not match: it is corrupt.
    R4_CHECKSUM_MISMATCH = 4,
    /// The model file is truncated.
    R4_TRUNCATED = 5,
    /// The model file's contents are malformed or inconsistent.
    R4_MALFORMED = 6,
    /// The model holds a NaN or infinite weight.
    R4_NON_FINITE_WEIGHT = 7,
    /// A length argument does not match the model (or a size overflowed).
    R4_LENGTH_MISMATCH = 8,
    /// An input value is NaN or infinite (or the reward overflowed).
    R4_NON_FINITE_INPUT = 9,
    /// A caller-provided buffer is too small.
    R4_BUFFER_TOO_SMALL = 10,
    /// The file could not be read.
    R4_IO_ERROR = 11,
    /// An argument is invalid (for example a path that is not UTF-8).
    R4_INVALID_ARGUMENT = 12,
    /// An internal error was caught at the boundary (a bug: please report).
    R4_PANIC = 13,
}

use r4_status::*;

/// Messages, indexed by status.
const MESSAGES: [&CStr; 14] = [
    c"success",
    c"a required pointer argument was NULL",
    c"not an r4 model file (bad magic)",
    c"unsupported model format version",
    c"model checksum mismatch: the file is corrupt",
    c"model file truncated",
    c"model file malformed or inconsistent",
    c"model holds a non-finite weight",
    c"length does not match the model",
    c"input value is NaN or infinite (or the reward overflowed)",
    c"buffer too small",
    c"cannot read the model file",
    c"invalid argument",
    c"internal error caught at the C boundary",
];

fn status_of(e: &InferError) -> r4_status {
    match e {
        InferError::BadMagic => R4_BAD_MAGIC,
        InferError::UnsupportedVersion { .. } => R4_UNSUPPORTED_VERSION,
        InferError::ChecksumMismatch { .. } => R4_CHECKSUM_MISMATCH,
        InferError::Truncated { .. } => R4_TRUNCATED,
        InferError::NonFiniteWeight { .. } => R4_NON_FINITE_WEIGHT,
        InferError::InputLength { .. } | InferError::NoSuchMember { .. } => R4_LENGTH_MISMATCH,
        InferError::NonFiniteInput { .. } => R4_NON_FINITE_INPUT,
        InferError::CapacityTooSmall { .. } => R4_BUFFER_TOO_SMALL,
        _ => R4_MALFORMED,
    }
}

/// Runs `f` with panics turned into `R4_PANIC`.
fn guard(f: impl FnOnce() -> r4_status) -> r4_status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(R4_PANIC)
}

/// An opaque loaded reward model.
pub struct r4_model {
    model: Model<'static>,
    /// Heap-loaded models own their floats; models in caller memory do not.
    _owned: Option<Box<[f32]>>,
    in_place: bool,
}

/// What a model expects and holds (see [`r4_model_get_info`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct r4_model_info {
    /// Observation values per step.
    pub obs_dim: usize,
    /// Action values per step (0 for a state-only model).
    pub act_dim: usize,
    /// Ensemble members.
    pub members: usize,
    /// Rating classes the model was trained on.
    pub num_classes: usize,
    /// Hidden layers (0 = linear reward).
    pub hidden_layers: usize,
    /// Parameters per member.
    pub params_per_member: usize,
    /// Discount used by `r4_return`.
    pub gamma: f64,
    /// Output scale folded into every reward.
    pub output_scale: f32,
}

/// The library version, a static NUL-terminated string such as "0.1.0".
#[unsafe(no_mangle)]
pub extern "C" fn r4_version() -> *const c_char {
    const V: &CStr =
        match CStr::from_bytes_with_nul(concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes()) {
            Ok(v) => v,
            Err(_) => c"unknown",
        };
    V.as_ptr()
}

/// A static NUL-terminated message for `status` (an `r4_status` value);
/// unknown values give "unknown status". Never NULL.
#[unsafe(no_mangle)]
pub extern "C" fn r4_status_message(status: c_int) -> *const c_char {
    usize::try_from(status)
        .ok()
        .and_then(|i| MESSAGES.get(i))
        .map_or(c"unknown status".as_ptr(), |m| m.as_ptr())
}

/// Borrows `len` values at `ptr` (NULL allowed only when `len == 0`).
///
/// # Safety
/// `ptr` must point to `len` readable, aligned values that stay valid for `'a`.
unsafe fn slice<'a, T>(ptr: *const T, len: usize) -> Result<&'a [T], r4_status> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(R4_NULL_POINTER);
    }
    // SAFETY: non-null, and the caller guarantees `len` readable values.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Borrows and decodes the `len` model bytes at `ptr`.
///
/// # Safety
/// As [`slice`].
unsafe fn decode_arg<'a>(ptr: *const u8, len: usize) -> Result<ModelRef<'a>, r4_status> {
    // SAFETY: forwarded contract.
    let data = unsafe { slice(ptr, len) }?;
    r4_infer::decode(data).map_err(|e| status_of(&e))
}

/// # Safety
/// `model` must be NULL or a pointer returned by one of the constructors and
/// not yet freed.
unsafe fn model_ref<'a>(model: *const r4_model) -> Result<&'a Model<'static>, r4_status> {
    // SAFETY: the caller passes NULL or a live model from a constructor.
    unsafe { model.as_ref() }
        .map(|m| &m.model)
        .ok_or(R4_NULL_POINTER)
}

fn heap_model(file: &ModelRef<'_>) -> Result<Box<r4_model>, r4_status> {
    let mut owned: Box<[f32]> = vec![0.0f32; file.float_count()].into_boxed_slice();
    let model = file.load_into(&mut owned).map_err(|e| status_of(&e))?;
    // SAFETY: the model borrows the boxed floats, which are stored in the same
    // r4_model, never mutated again and freed only with it; moving the Box
    // does not move its heap allocation.
    let model: Model<'static> = unsafe { std::mem::transmute::<Model<'_>, Model<'static>>(model) };
    Ok(Box::new(r4_model {
        model,
        _owned: Some(owned),
        in_place: false,
    }))
}

/// Decodes and validates a model from `len` bytes at `bytes` (copied: the
/// buffer may be freed afterwards). On success `*out` holds a new model to
/// release with `r4_model_free`.
///
/// # Safety
/// `bytes` must point to `len` readable bytes; `out` must be a valid pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_from_bytes(
    bytes: *const u8,
    len: usize,
    out: *mut *mut r4_model,
) -> r4_status {
    guard(|| {
        if out.is_null() {
            return R4_NULL_POINTER;
        }
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        let file = match unsafe { decode_arg(bytes, len) } {
            Ok(f) => f,
            Err(s) => return s,
        };
        match heap_model(&file) {
            Ok(m) => {
                // SAFETY: `out` is non-null and the caller guarantees it is writable.
                unsafe { *out = Box::into_raw(m) };
                R4_OK
            }
            Err(s) => s,
        }
    })
}

/// Reads, decodes and validates the model file at `path` (NUL-terminated,
/// UTF-8). On success `*out` holds a new model to release with `r4_model_free`.
///
/// # Safety
/// `path` must be a NUL-terminated string; `out` must be a valid pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_from_file(
    path: *const c_char,
    out: *mut *mut r4_model,
) -> r4_status {
    guard(|| {
        if path.is_null() || out.is_null() {
            return R4_NULL_POINTER;
        }
        // SAFETY: non-null and NUL-terminated per the contract.
        let Ok(path) = unsafe { CStr::from_ptr(path) }.to_str() else {
            return R4_INVALID_ARGUMENT;
        };
        let Ok(data) = std::fs::read(path) else {
            return R4_IO_ERROR;
        };
        // SAFETY: `data` outlives the call; `out` is checked above.
        unsafe { r4_model_from_bytes(data.as_ptr(), data.len(), out) }
    })
}

fn in_place_layout(float_count: usize) -> Option<usize> {
    let header = std::mem::size_of::<r4_model>();
    let align = std::mem::align_of::<r4_model>();
    // slack for aligning the start, then the struct, then aligned floats
    header
        .checked_add(align - 1)?
        .checked_add(3)?
        .checked_add(float_count.checked_mul(4)?)
}

/// Bytes of caller memory `r4_model_init` needs for the model in `bytes`
/// (validates the model completely). Any alignment of that memory works.
///
/// # Safety
/// `bytes` must point to `len` readable bytes; `out_size` must be valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_required_size(
    bytes: *const u8,
    len: usize,
    out_size: *mut usize,
) -> r4_status {
    guard(|| {
        if out_size.is_null() {
            return R4_NULL_POINTER;
        }
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        match unsafe { decode_arg(bytes, len) }.map(|f| in_place_layout(f.float_count())) {
            Ok(Some(n)) => {
                // SAFETY: checked non-null above.
                unsafe { *out_size = n };
                R4_OK
            }
            Ok(None) => R4_LENGTH_MISMATCH,
            Err(s) => s,
        }
    })
}

/// Builds a model inside `mem_len` bytes of caller memory at `mem`, with no
/// heap allocation (for controllers that forbid allocation after start-up).
/// Ask for the size with `r4_model_required_size`. The model bytes may be
/// released afterwards; `mem` must outlive every use of `*out`.
/// `r4_model_free` on such a model does nothing: just release `mem`.
///
/// # Safety
/// `bytes` must point to `len` readable bytes; `mem` to `mem_len` writable
/// bytes not otherwise used while the model lives; `out` must be valid.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_init(
    bytes: *const u8,
    len: usize,
    mem: *mut c_void,
    mem_len: usize,
    out: *mut *mut r4_model,
) -> r4_status {
    guard(|| {
        if mem.is_null() || out.is_null() {
            return R4_NULL_POINTER;
        }
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        let file = match unsafe { decode_arg(bytes, len) } {
            Ok(f) => f,
            Err(s) => return s,
        };
        let n = file.float_count();
        match in_place_layout(n) {
            Some(need) if need <= mem_len => {}
            Some(_) => return R4_BUFFER_TOO_SMALL,
            None => return R4_LENGTH_MISMATCH,
        }
        let base = mem as usize;
        let align = std::mem::align_of::<r4_model>();
        let start = base.next_multiple_of(align);
        let floats_at = (start + std::mem::size_of::<r4_model>()).next_multiple_of(4);
        // SAFETY: `floats_at + 4 n <= base + mem_len` by the layout check; the
        // region is writable, 4-aligned and exclusively ours per the contract.
        let storage: &'static mut [f32] =
            unsafe { std::slice::from_raw_parts_mut(floats_at as *mut f32, n) };
        let model = match file.load_into(storage) {
            Ok(m) => m,
            Err(e) => return status_of(&e),
        };
        let slot = start as *mut r4_model;
        // SAFETY: `slot` is aligned for r4_model and lies inside `mem` before
        // the floats (layout check above); it is uninitialised memory we own.
        unsafe {
            slot.write(r4_model {
                model,
                _owned: None,
                in_place: true,
            });
            *out = slot;
        }
        R4_OK
    })
}

/// Releases a model from `r4_model_from_bytes` or `r4_model_from_file`.
/// NULL is a no-op, and so is a model from `r4_model_init`.
///
/// # Safety
/// `model` must be NULL or a live model not used after this call.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_free(model: *mut r4_model) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if model.is_null() {
            return;
        }
        // SAFETY: non-null live model per the contract.
        if unsafe { (*model).in_place } {
            return;
        }
        // SAFETY: heap models come from Box::into_raw in r4_model_from_bytes.
        drop(unsafe { Box::from_raw(model) });
    }));
}

/// Writes what the model expects and holds into `*out`.
///
/// # Safety
/// `model` must be a live model; `out` must be a valid pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_get_info(
    model: *const r4_model,
    out: *mut r4_model_info,
) -> r4_status {
    guard(|| {
        // SAFETY: per the contract.
        let m = match unsafe { model_ref(model) } {
            Ok(m) => m,
            Err(s) => return s,
        };
        if out.is_null() {
            return R4_NULL_POINTER;
        }
        let spec = m.spec();
        let info = r4_model_info {
            obs_dim: m.obs_dim(),
            act_dim: m.act_dim(),
            members: m.members(),
            num_classes: spec.num_classes as usize,
            hidden_layers: m.shape().depth(),
            params_per_member: m.shape().param_count(),
            gamma: spec.gamma,
            output_scale: spec.output_scale,
        };
        // SAFETY: checked non-null.
        unsafe { *out = info };
        R4_OK
    })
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
        let (m, o, a) =
            match unsafe { (model_ref(model), slice(obs, obs_len), slice(act, act_len)) } {
                (Ok(m), Ok(o), Ok(a)) => (m, o, a),
                _ => return R4_NULL_POINTER,
            };
        if out.is_null() {
            return R4_NULL_POINTER;
        }
        match m.reward(o, a) {
            Ok(r) => {
                // SAFETY: checked non-null.
                unsafe { *out = r };
                R4_OK
            }
            Err(e) => status_of(&e),
        }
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
        let (m, o, a) =
            match unsafe { (model_ref(model), slice(obs, obs_len), slice(act, act_len)) } {
                (Ok(m), Ok(o), Ok(a)) => (m, o, a),
                _ => return R4_NULL_POINTER,
            };
        if mean.is_null() || std.is_null() {
            return R4_NULL_POINTER;
        }
        match m.reward_ensemble(o, a) {
            Ok((mu, sd)) => {
                // SAFETY: checked non-null.
                unsafe {
                    *mean = mu;
                    *std = sd;
                }
                R4_OK
            }
            Err(e) => status_of(&e),
        }
    })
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
        let m = match unsafe { model_ref(model) } {
            Ok(m) => m,
            Err(s) => return s,
        };
        let (Some(no), Some(na)) = (rows.checked_mul(m.obs_dim()), rows.checked_mul(m.act_dim()))
        else {
            return R4_LENGTH_MISMATCH;
        };
        if out.is_null() && rows > 0 {
            return R4_NULL_POINTER;
        }
        // SAFETY: the caller guarantees the stated sizes.
        let (o, a) = match unsafe { (slice(obs, no), slice(act, na)) } {
            (Ok(o), Ok(a)) => (o, a),
            _ => return R4_NULL_POINTER,
        };
        if rows == 0 {
            return R4_OK;
        }
        // Validate every input first so that `out` is untouched on error.
        if o.iter().chain(a).any(|v| !v.is_finite()) {
            return R4_NON_FINITE_INPUT;
        }
        // SAFETY: `out` is non-null with room for `rows` floats per the contract.
        let dst = unsafe { std::slice::from_raw_parts_mut(out, rows) };
        match batch::rewards(m, o, a, dst) {
            Ok(()) => R4_OK,
            Err(e) => status_of(&e),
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
        let m = match unsafe { model_ref(model) } {
            Ok(m) => m,
            Err(s) => return s,
        };
        let (Some(no), Some(na)) = (
            steps.checked_mul(m.obs_dim()),
            steps.checked_mul(m.act_dim()),
        ) else {
            return R4_LENGTH_MISMATCH;
        };
        if out.is_null() {
            return R4_NULL_POINTER;
        }
        // SAFETY: the caller guarantees the stated sizes.
        let (o, a) = match unsafe { (slice(obs, no), slice(act, na)) } {
            (Ok(o), Ok(a)) => (o, a),
            _ => return R4_NULL_POINTER,
        };
        match m.trajectory_return(o, a, steps) {
            Ok(g) => {
                // SAFETY: checked non-null.
                unsafe { *out = g };
                R4_OK
            }
            Err(e) => status_of(&e),
        }
    })
}
