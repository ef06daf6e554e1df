//! # r4-infer
//!
//! The reward model file (`.r4`) and heap-free loading of it. `#![no_std]`
//! with no allocation; the `std` feature (default) adds encoding to a `Vec`,
//! atomic saving and loading from a path.
//!
//! ```text
//! trainer ──> ModelParts ──> encode / save ──> model.r4
//! model.r4 bytes ──> decode ──> ModelRef ──┬─> to_fixed::<I,H,L,P>() ──> r4_core::Mlp (fixed size)
//!                                          ├─> load_into(&mut [f32]) ──> Model (runtime shape, copied)
//!                                          └─> borrow() ──────────────> Model (runtime shape, zero-copy)
//! Model ──> reward(s, a), reward_batch(rows), reward_ensemble(s, a) -> (mean, std), trajectory_return(..)
//! ```
//!
//! With `std`, `reward` and `reward_batch` run the build of the row-blocked
//! kernels for the widest vector unit the CPU has (AVX-512, AVX2 or the
//! baseline; [`dispatch`], detected once), every build with the same bits;
//! `reward_batch_fast` is the opt-in fused multiply-add path for host-side
//! relabelling. Without `std` the portable build runs.
//!
//! ## Byte layout, format versions 1 to 4
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 4 | magic `R4RM` |
//! | 4 | 2 | format version, `u16` little-endian (1 to 4) |
//! | 6 | 4 | payload length `N`, `u32` little-endian |
//! | 10 | N | postcard payload (below) |
//! | 10 + N | 4 | CRC-32/ISO-HDLC of bytes `0 .. 10 + N`, `u32` little-endian |
//!
//! The payload is the postcard encoding of, in order:
//!
//! 1. [`ModelSpec`]: `obs_dim`, `act_dim` (varint `u32`), `uses_action` (bool),
//!    `depth` (`u8`), `hidden` (4 varint `u32`, zero past `depth`), `activation`
//!    (varint tag, 0 = ReLU, 1 = leaky ReLU), in versions 2 and 3 only
//!    `output_activation` (varint tag, 0 = linear, 1 = tanh, 2 = softplus,
//!    which only version 3 may hold; version 1 files are linear),
//!    `output_scale`, `output_shift` (`f32` LE), `gamma` (`f64` LE),
//!    `num_classes`, `members` (varint), the soft-rank settings (tag 0 = PAV
//!    L2, 1 = PAV KL, 2 = Sinkhorn, 3 = Sinkhorn on plain z-scores; `eps`
//!    `f32`; `zscore` bool) and training info (`steps`, `batch` varint, `lr`, `l2`
//!    `f32`, `seed` varint `u64`, `trajectories` varint);
//! 2. padding: a byte string of 0–3 zero bytes, so that the float data below
//!    starts at a file offset divisible by 4 (which is what lets
//!    [`ModelRef::borrow`] read it in place);
//! 3. the floats: a byte string (varint length, then raw bytes) of
//!    little-endian `f32`: the input mean (`d` values, `d` = `obs_dim` +
//!    `act_dim` if actions are inputs), the input inverse std (`d`), then each
//!    member's parameters in r4-core's flat order ([`r4_core::mlp`]);
//! 4. in version 4 only, the training notes ([`TrainNotes`]): the loss's
//!    name (24 bytes, NUL-padded ASCII) and an option (byte 0 = none, 1 =
//!    some) of the learned per-step reward's statistics on the training data
//!    (`mean`, `std`, `fraction_positive` `f32`, then an option of the
//!    return-length correlation `f32`).
//!
//! The encoder writes the oldest version that holds the model
//! ([`ModelSpec::format_version`]): a ReLU model with a linear output is
//! written as version 1, byte for byte as before version 2 existed, so
//! readers of version 1 keep reading it; a leaky-ReLU or tanh model is
//! version 2, which such readers refuse as an unsupported version rather
//! than misread; a softplus model is version 3 (the layout of version 2),
//! which readers of version 2 refuse the same way; a model with training
//! notes (every model `r4-train` writes) is version 4, the layout of version
//! 2 with the notes after the floats. Bytes after the CRC are
//! ignored. Committed golden files (`tests/data/golden.r4`, version 1,
//! `tests/data/golden_v2.r4`, `golden_v3.r4` and `golden_v4.r4`) and their tests
//! keep this layout from drifting: any change to it must bump
//! [`FORMAT_VERSION`].
//!
//! ## Example
//!
//! ```
//! use r4_infer::{ModelParts, ModelSpec, decode, encode_into, encoded_len};
//!
//! // A linear reward on 2 observations + 1 action: r = s0 - s1 + 0.5 a0.
//! let spec = ModelSpec::new(2, 1, true, &[]).unwrap();
//! let parts = ModelParts {
//!     spec,
//!     input_mean: &[0.0; 3],
//!     input_inv_std: &[1.0; 3],
//!     params: &[1.0, -1.0, 0.5, 0.0],
//! };
//! let mut buf = [0u8; 256];
//! let n = encode_into(&parts, &mut buf).unwrap();
//! assert_eq!(n, encoded_len(&parts).unwrap());
//! let mut storage = [0.0f32; 16];
//! let model = decode(&buf[..n]).unwrap().load_into(&mut storage).unwrap();
//! assert_eq!(model.reward(&[3.0, 1.0], &[2.0]).unwrap(), 3.0);
//! ```
#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
pub mod dispatch;
pub mod error;
#[cfg(feature = "std")]
pub mod file;
pub mod format;
pub mod model;
pub mod names;
pub mod notes;
#[cfg(feature = "std")]
pub mod rows;
pub mod spec;

pub use error::{InferError, ShapeDesc};
#[cfg(feature = "std")]
pub use file::{
    LoadError, MAX_FILE_BYTES, OwnedModel, SaveError, encode, load, read_model_file, save,
    write_atomic,
};
pub use format::{
    FORMAT_VERSION, MAGIC, MIN_FORMAT_VERSION, ModelParts, ModelRef, decode, encode_into,
    encoded_len,
};
pub use model::Model;
pub use names::{Named, UnknownName};
pub use notes::{StepRewardStats, TrainNotes};
pub use r4_core;
pub use spec::{
    Activation, MAX_MEMBERS, ModelSpec, OutputActivation, SoftRankKind, SoftRankSpec, TrainInfo,
};
