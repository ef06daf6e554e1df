//! The argument and panic boundary: every entry point runs its body through
//! [`guard`], which turns an `Err` into its status and a panic into
//! `R4_PANIC`, so bodies use `?`; the helpers check pointers and sizes
//! before any slice is formed.

use std::panic::{AssertUnwindSafe, catch_unwind};

use r4_infer::ModelRef;

use crate::status::r4_status::{self, *};

/// Runs `f`; `Ok` is `R4_OK`, `Err(s)` is `s`, a panic is `R4_PANIC`.
pub(crate) fn guard(f: impl FnOnce() -> Result<(), r4_status>) -> r4_status {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => R4_OK,
        Ok(Err(s)) => s,
        Err(_) => R4_PANIC,
    }
}

/// `Err(R4_NULL_POINTER)` when any of `ptrs` is NULL.
pub(crate) fn non_null<const N: usize>(ptrs: [bool; N]) -> Result<(), r4_status> {
    if ptrs.iter().any(|&null| null) {
        Err(R4_NULL_POINTER)
    } else {
        Ok(())
    }
}

/// `rows * dim` values, refused with `R4_LENGTH_MISMATCH` when the product
/// overflows or the bytes of `T` it spans exceed `isize::MAX` (no slice may
/// be that long).
pub(crate) fn count<T>(rows: usize, dim: usize) -> Result<usize, r4_status> {
    let n = rows.checked_mul(dim).ok_or(R4_LENGTH_MISMATCH)?;
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(R4_LENGTH_MISMATCH);
    }
    Ok(n)
}

/// Borrows `len` values at `ptr` (NULL allowed only when `len == 0`).
///
/// # Safety
/// `ptr` must point to `len` readable, aligned values that stay valid for `'a`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, len: usize) -> Result<&'a [T], r4_status> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(R4_NULL_POINTER);
    }
    count::<T>(len, 1)?;
    // SAFETY: non-null, no longer than isize::MAX bytes (checked above), and
    // the caller guarantees `len` readable values.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Borrows and decodes the `len` model bytes at `ptr`.
///
/// # Safety
/// As [`slice`].
pub(crate) unsafe fn decode_arg<'a>(ptr: *const u8, len: usize) -> Result<ModelRef<'a>, r4_status> {
    // SAFETY: forwarded contract.
    let data = unsafe { slice(ptr, len) }?;
    Ok(r4_infer::decode(data)?)
}

/// Writes `value` to `out`.
///
/// # Safety
/// `out` must be NULL or valid for a write of `T`.
pub(crate) unsafe fn write<T>(out: *mut T, value: T) -> Result<(), r4_status> {
    non_null([out.is_null()])?;
    // SAFETY: non-null, and the caller guarantees it is writable.
    unsafe { out.write(value) };
    Ok(())
}
