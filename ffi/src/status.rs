//! Status codes, their messages, and the version string.

use std::ffi::{CStr, c_char, c_int};

use r4_infer::InferError;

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

impl r4_status {
    /// The status's static message.
    pub const fn message(self) -> &'static CStr {
        match self {
            R4_OK => c"success",
            R4_NULL_POINTER => c"a required pointer argument was NULL",
            R4_BAD_MAGIC => c"not an r4 model file (bad magic)",
            R4_UNSUPPORTED_VERSION => c"unsupported model format version",
            R4_CHECKSUM_MISMATCH => c"model checksum mismatch: the file is corrupt",
            R4_TRUNCATED => c"model file truncated",
            R4_MALFORMED => c"model file malformed or inconsistent",
            R4_NON_FINITE_WEIGHT => c"model holds a non-finite weight",
            R4_LENGTH_MISMATCH => c"length does not match the model",
            R4_NON_FINITE_INPUT => c"input value is NaN or infinite (or the reward overflowed)",
            R4_BUFFER_TOO_SMALL => c"buffer too small",
            R4_IO_ERROR => c"cannot read the model file",
            R4_INVALID_ARGUMENT => c"invalid argument",
            R4_PANIC => c"internal error caught at the C boundary",
        }
    }

    /// The status with this C value, if any.
    pub const fn from_c(value: c_int) -> Option<Self> {
        Some(match value {
            0 => R4_OK,
            1 => R4_NULL_POINTER,
            2 => R4_BAD_MAGIC,
            3 => R4_UNSUPPORTED_VERSION,
            4 => R4_CHECKSUM_MISMATCH,
            5 => R4_TRUNCATED,
            6 => R4_MALFORMED,
            7 => R4_NON_FINITE_WEIGHT,
            8 => R4_LENGTH_MISMATCH,
            9 => R4_NON_FINITE_INPUT,
            10 => R4_BUFFER_TOO_SMALL,
            11 => R4_IO_ERROR,
            12 => R4_INVALID_ARGUMENT,
            13 => R4_PANIC,
            _ => return None,
        })
    }
}

impl From<InferError> for r4_status {
    fn from(e: InferError) -> Self {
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
    r4_status::from_c(status).map_or(c"unknown status".as_ptr(), |s| s.message().as_ptr())
}
