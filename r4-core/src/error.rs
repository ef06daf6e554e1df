//! Error types of r4-core: small, `Copy`, and implementing [`core::error::Error`].

use core::fmt;

/// Why a soft-rank, standardisation or loss computation was refused.
///
/// Every operator checks its inputs before writing any output: on error the
/// caller's output buffers are left as they were.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SoftRankError {
    /// An input value (or incoming gradient) is NaN or infinite.
    NonFinite {
        /// Index of the first offending element.
        index: usize,
    },
    /// The regularisation strength is not a positive, normal, finite number
    /// (or is too large to be meaningful: above `1e300`).
    InvalidEpsilon,
    /// Two slices that must have the same length do not.
    LengthMismatch {
        /// The length required.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// The input has more elements than the workspace can hold.
    TooLarge {
        /// Number of elements given.
        n: usize,
        /// Largest number this workspace supports.
        capacity: usize,
    },
    /// A caller-provided scratch buffer is too small.
    ScratchTooSmall {
        /// Elements needed.
        needed: usize,
        /// Elements given.
        found: usize,
    },
    /// `vjp` was called before a successful `ranks` on this operator, or with a
    /// different length than that call.
    NotComputed,
    /// A configuration value (iteration count, tolerance) is out of range.
    InvalidConfig,
}

impl fmt::Display for SoftRankError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { index } => write!(f, "non-finite value at index {index}"),
            Self::InvalidEpsilon => {
                f.write_str("regularisation strength must be positive, normal, finite and <= 1e300")
            }
            Self::LengthMismatch { expected, found } => {
                write!(f, "length mismatch: expected {expected}, found {found}")
            }
            Self::TooLarge { n, capacity } => {
                write!(
                    f,
                    "{n} elements exceed the workspace capacity of {capacity}"
                )
            }
            Self::ScratchTooSmall { needed, found } => {
                write!(
                    f,
                    "scratch buffer too small: need {needed} elements, got {found}"
                )
            }
            Self::NotComputed => f.write_str("vjp called without a matching forward pass"),
            Self::InvalidConfig => f.write_str("invalid operator configuration"),
        }
    }
}

impl core::error::Error for SoftRankError {}

/// Why an MLP could not be built or evaluated over a runtime shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MlpError {
    /// More hidden layers than [`crate::limits::MAX_HIDDEN_LAYERS`].
    TooManyLayers {
        /// Hidden layers requested.
        layers: usize,
    },
    /// A layer width is zero or above [`crate::limits::MAX_WIDTH`].
    BadWidth {
        /// Index of the layer (0 = input).
        layer: usize,
        /// Its width.
        width: usize,
    },
    /// A slice does not have the length the shape requires.
    LengthMismatch {
        /// What the slice holds.
        what: &'static str,
        /// Length the shape requires.
        expected: usize,
        /// Length given.
        found: usize,
    },
    /// A parameter, normalisation value or output scale is NaN or infinite.
    NonFinite {
        /// What holds it.
        what: &'static str,
        /// Index of the first offending element.
        index: usize,
    },
}

impl fmt::Display for MlpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::TooManyLayers { layers } => write!(
                f,
                "{layers} hidden layers requested, at most {} supported",
                crate::limits::MAX_HIDDEN_LAYERS
            ),
            Self::BadWidth { layer, width } => write!(
                f,
                "layer {layer} has width {width}; widths must be in 1..={}",
                crate::limits::MAX_WIDTH
            ),
            Self::LengthMismatch {
                what,
                expected,
                found,
            } => write!(f, "{what}: expected {expected} values, found {found}"),
            Self::NonFinite { what, index } => {
                write!(f, "{what}: non-finite value at index {index}")
            }
        }
    }
}

impl core::error::Error for MlpError {}
