//! The one error type of r4-infer.

use core::fmt;

use r4_core::MlpError;

/// A network shape as stored in a file or required by a caller, for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShapeDesc {
    /// Inputs.
    pub inputs: u32,
    /// Hidden widths (first `depth` valid).
    pub hidden: [u32; 4],
    /// Number of hidden layers.
    pub depth: u8,
    /// Hidden activation.
    pub hidden_act: r4_core::mlp::HiddenAct,
    /// Output activation.
    pub output_act: r4_core::mlp::OutputAct,
}

impl ShapeDesc {
    /// From a runtime shape.
    pub fn of(shape: &r4_core::MlpShape) -> Self {
        let mut hidden = [0u32; 4];
        for (h, &w) in hidden.iter_mut().zip(shape.hidden()) {
            *h = w as u32;
        }
        Self {
            inputs: shape.inputs() as u32,
            hidden,
            depth: shape.depth() as u8,
            hidden_act: shape.hidden_act(),
            output_act: shape.output_act(),
        }
    }
}

/// Everything that can go wrong decoding, loading or evaluating a model.
///
/// Decoding any byte string yields either a model or one of these; it never
/// panics.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum InferError {
    /// The file does not start with `R4RM`.
    BadMagic,
    /// The format version is not one this library reads.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
        /// Highest version supported.
        supported: u16,
    },
    /// The stored CRC-32 does not match the contents.
    ChecksumMismatch {
        /// CRC in the file.
        stored: u32,
        /// CRC of the bytes read.
        computed: u32,
    },
    /// The input ends before the declared length.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes available.
        found: usize,
    },
    /// The payload could not be parsed (checksum-valid but malformed).
    Malformed(&'static str),
    /// The spec is inconsistent (zero sizes, too many layers, bad γ...).
    InvalidSpec(&'static str),
    /// The network shape is invalid.
    Shape(MlpError),
    /// The file's shape is not the one the caller asked for.
    ShapeMismatch {
        /// Shape the caller's type requires.
        expected: ShapeDesc,
        /// Shape in the file.
        found: ShapeDesc,
    },
    /// The float block's length does not match the spec.
    FloatCount {
        /// Floats the spec requires.
        expected: usize,
        /// Floats present.
        found: usize,
    },
    /// A weight, normalisation value or scale is NaN or infinite.
    NonFiniteWeight {
        /// Index in the float block (mean, inv std, then member parameters).
        index: usize,
    },
    /// Caller-provided storage is too small.
    CapacityTooSmall {
        /// Floats needed.
        needed: usize,
        /// Floats available.
        found: usize,
    },
    /// The float block is not 4-byte aligned in memory (or the target is
    /// big-endian), so it cannot be borrowed in place; copy it into storage.
    Misaligned,
    /// An input slice has the wrong length.
    InputLength {
        /// Which input.
        what: &'static str,
        /// Length required.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// An input value is NaN or infinite.
    NonFiniteInput {
        /// Which input.
        what: &'static str,
        /// Index of the first offending value.
        index: usize,
    },
    /// The ensemble member index is out of range.
    NoSuchMember {
        /// Index asked for.
        member: usize,
        /// Members in the model.
        members: usize,
    },
}

impl fmt::Display for InferError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::BadMagic => f.write_str("not an r4 model file (bad magic; expected \"R4RM\")"),
            Self::UnsupportedVersion { found, supported } => write!(
                f,
                "model format version {found} is not supported (this library reads up to {supported})"
            ),
            Self::ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch (stored {stored:#010x}, computed {computed:#010x}): the file is corrupt"
            ),
            Self::Truncated { needed, found } => {
                write!(f, "model file truncated: need {needed} bytes, found {found}")
            }
            Self::Malformed(what) => write!(f, "malformed model payload: {what}"),
            Self::InvalidSpec(what) => write!(f, "invalid model spec: {what}"),
            Self::Shape(e) => write!(f, "invalid network shape: {e}"),
            Self::ShapeMismatch { expected, found } => {
                write!(f, "shape mismatch: expected {expected}, file has {found}")
            }
            Self::FloatCount { expected, found } => {
                write!(f, "float block holds {found} values, the spec requires {expected}")
            }
            Self::NonFiniteWeight { index } => write!(f, "non-finite weight at float index {index}"),
            Self::CapacityTooSmall { needed, found } => {
                write!(f, "storage too small: need {needed} floats, have {found}")
            }
            Self::Misaligned => f.write_str(
                "parameters are not 4-byte aligned in memory (or the target is big-endian); load them into storage",
            ),
            Self::InputLength {
                what,
                expected,
                found,
            } => write!(f, "{what}: expected {expected} values, got {found}"),
            Self::NonFiniteInput { what, index } => write!(f, "{what}: non-finite value at index {index}"),
            Self::NoSuchMember { member, members } => {
                write!(f, "ensemble member {member} requested, the model has {members}")
            }
        }
    }
}

impl core::error::Error for InferError {}

impl From<MlpError> for InferError {
    fn from(e: MlpError) -> Self {
        Self::Shape(e)
    }
}
