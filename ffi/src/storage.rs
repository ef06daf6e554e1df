//! Where a model's floats live (owned on the heap, or in caller memory), its
//! constructors, its release, and what it reports about itself.

use std::ffi::{CStr, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use r4_infer::{Activation, Model, OutputActivation, OwnedModel};

use crate::boundary::{decode_arg, guard, non_null, slice, write};
use crate::status::r4_status::{self, *};

/// An opaque loaded reward model.
pub struct r4_model {
    storage: Storage,
}

/// The two homes of a model's floats.
enum Storage {
    /// Decoded into memory the model owns (`r4_model_from_bytes`/`_file`).
    Owned(OwnedModel),
    /// Decoded into caller memory that outlives the model (`r4_model_init`).
    InPlace(Model<'static>),
}

impl r4_model {
    /// The model, borrowed from wherever its floats live.
    pub(crate) fn model(&self) -> Model<'_> {
        match &self.storage {
            Storage::Owned(m) => m.model(),
            Storage::InPlace(m) => *m,
        }
    }
}

/// The model behind a handle.
///
/// # Safety
/// `model` must be NULL or a pointer returned by one of the constructors and
/// not yet freed.
pub(crate) unsafe fn model_ref<'a>(model: *const r4_model) -> Result<&'a r4_model, r4_status> {
    // SAFETY: the caller passes NULL or a live model from a constructor.
    unsafe { model.as_ref() }.ok_or(R4_NULL_POINTER)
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
        non_null([out.is_null()])?;
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        let data = unsafe { slice(bytes, len) }?;
        let model = Box::new(r4_model {
            storage: Storage::Owned(OwnedModel::from_bytes(data)?),
        });
        // SAFETY: `out` is non-null and the caller guarantees it is writable.
        unsafe { write(out, Box::into_raw(model)) }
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
        non_null([path.is_null(), out.is_null()])?;
        // SAFETY: non-null and NUL-terminated per the contract.
        let path = unsafe { CStr::from_ptr(path) }
            .to_str()
            .map_err(|_| R4_INVALID_ARGUMENT)?;
        // Bounded as `r4 inspect` reads: a file without the magic is refused
        // after 4 bytes (`/dev/zero` is not read on), and nothing is read past
        // the largest model file the format can hold.
        let data = r4_infer::read_model_file(path).map_err(|e| match e {
            r4_infer::LoadError::Decode(_, e) => r4_status::from(e),
            _ => R4_IO_ERROR,
        })?;
        // SAFETY: `data` outlives the call; `out` is checked above.
        match unsafe { r4_model_from_bytes(data.as_ptr(), data.len(), out) } {
            R4_OK => Ok(()),
            s => Err(s),
        }
    })
}

/// Bytes of caller memory for the model struct, its alignment slack and
/// `float_count` aligned floats.
fn in_place_layout(float_count: usize) -> Option<usize> {
    let header = std::mem::size_of::<r4_model>();
    let align = std::mem::align_of::<r4_model>();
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
        non_null([out_size.is_null()])?;
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        let file = unsafe { decode_arg(bytes, len) }?;
        let need = in_place_layout(file.float_count()).ok_or(R4_LENGTH_MISMATCH)?;
        // SAFETY: checked non-null above.
        unsafe { write(out_size, need) }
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
        non_null([mem.is_null(), out.is_null()])?;
        // SAFETY: the caller guarantees `len` readable bytes at `bytes`.
        let file = unsafe { decode_arg(bytes, len) }?;
        let n = file.float_count();
        let need = in_place_layout(n).ok_or(R4_LENGTH_MISMATCH)?;
        if need > mem_len {
            return Err(R4_BUFFER_TOO_SMALL);
        }
        let base = mem as usize;
        let align = std::mem::align_of::<r4_model>();
        let start = base.next_multiple_of(align);
        let floats_at = (start + std::mem::size_of::<r4_model>()).next_multiple_of(4);
        // SAFETY: `floats_at + 4 n <= base + mem_len` by the layout check; the
        // region is writable, 4-aligned and exclusively ours per the contract,
        // and it outlives the model (the caller keeps `mem` while `*out` is
        // used), which is what the unbounded lifetime stands for.
        let storage: &'static mut [f32] =
            unsafe { std::slice::from_raw_parts_mut(floats_at as *mut f32, n) };
        let model = file.load_into(storage)?;
        let slot = start as *mut r4_model;
        // SAFETY: `slot` is aligned for r4_model and lies inside `mem` before
        // the floats (layout check above); it is uninitialised memory we own.
        unsafe {
            slot.write(r4_model {
                storage: Storage::InPlace(model),
            });
        }
        // SAFETY: `out` is non-null (checked) and writable per the contract.
        unsafe { write(out, slot) }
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
        // SAFETY: NULL or a live model per the contract.
        let Some(m) = (unsafe { model.as_ref() }) else {
            return;
        };
        if let Storage::InPlace(_) = m.storage {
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
        let m = unsafe { model_ref(model) }?.model();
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
        // SAFETY: per the contract (NULL is refused by `write`).
        unsafe { write(out, info) }
    })
}

/// A model's hidden-layer activation (see [`r4_model_get_layers`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum r4_activation {
    /// `max(x, 0)`.
    R4_ACTIVATION_RELU = 0,
    /// `x` above 0, `0.01 x` below (PyTorch's `nn.LeakyReLU()`).
    R4_ACTIVATION_LEAKY_RELU = 1,
}

/// What a model's output passes through before the output scale (see
/// [`r4_model_get_layers`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum r4_output_activation {
    /// The affine output itself.
    R4_OUTPUT_LINEAR = 0,
    /// `tanh` of it: rewards in `±output_scale`.
    R4_OUTPUT_TANH = 1,
    /// `softplus`, `ln(1 + e^x)`, of it: rewards of the sign of
    /// `output_scale` (format version 3 and later).
    R4_OUTPUT_SOFTPLUS = 2,
}

/// Writes the model's hidden-layer widths, first layer first, into
/// `widths` (room for `cap` values; `r4_model_info.hidden_layers` of them are
/// written, so NULL with `cap` 0 suits a linear model), and its hidden and
/// output activations into `*activation` and `*output`. `R4_BUFFER_TOO_SMALL`
/// when `cap` is less than the hidden layers, with nothing written.
///
/// # Safety
/// `model` must be a live model; `widths` must be NULL or point to `cap`
/// writable values; `activation` and `output` must be valid pointers.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn r4_model_get_layers(
    model: *const r4_model,
    widths: *mut usize,
    cap: usize,
    activation: *mut r4_activation,
    output: *mut r4_output_activation,
) -> r4_status {
    guard(|| {
        // SAFETY: per the contract.
        let m = unsafe { model_ref(model) }?.model();
        non_null([activation.is_null(), output.is_null()])?;
        let shape = m.shape();
        let hidden = shape.hidden();
        if cap < hidden.len() {
            return Err(R4_BUFFER_TOO_SMALL);
        }
        if !hidden.is_empty() {
            non_null([widths.is_null()])?;
            // SAFETY: non-null, and the caller guarantees `cap` writable
            // values, of which `hidden.len() <= cap` are written.
            unsafe { std::slice::from_raw_parts_mut(widths, hidden.len()) }.copy_from_slice(hidden);
        }
        let spec = m.spec();
        // A model this library decoded has an activation it knows; a later
        // one it cannot name here is a format it does not support.
        let act = match spec.activation {
            Activation::Relu => r4_activation::R4_ACTIVATION_RELU,
            Activation::LeakyRelu => r4_activation::R4_ACTIVATION_LEAKY_RELU,
            _ => return Err(R4_UNSUPPORTED_VERSION),
        };
        let out = match spec.output_activation {
            OutputActivation::Linear => r4_output_activation::R4_OUTPUT_LINEAR,
            OutputActivation::Tanh => r4_output_activation::R4_OUTPUT_TANH,
            OutputActivation::Softplus => r4_output_activation::R4_OUTPUT_SOFTPLUS,
            _ => return Err(R4_UNSUPPORTED_VERSION),
        };
        // SAFETY: both checked non-null above; the caller guarantees they are
        // writable.
        unsafe {
            write(activation, act)?;
            write(output, out)
        }
    })
}
