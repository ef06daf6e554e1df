//! # r4-ffi
//!
//! The C ABI of r4 (`include/r4.h`, generated from this crate by cbindgen):
//! load an r4 reward model and evaluate it from C or C++ control loops.
//!
//! ```text
//! model.r4 ─> r4_model_from_bytes / r4_model_from_file / r4_model_init (caller memory)   storage.rs
//!         ─> r4_reward / r4_reward_ensemble / r4_return                                 reward.rs
//!         ─> r4_reward_batch (AVX-512 / AVX2 / baseline, chosen at run time)            batch.rs
//!            r4_reward_batch_mt (threads, same bits), r4_reward_batch_fast (FMA)
//!         ─> control loop, replay buffer
//! ```
//!
//! | file | holds |
//! |---|---|
//! | `status.rs` | [`r4_status`], its messages, the version |
//! | `boundary.rs` | the panic and argument boundary: `guard` (an `Err` or a panic becomes a status), pointer and size checks |
//! | `storage.rs` | [`r4_model`]: owned or in caller memory; constructors, free, info, layer widths and activations |
//! | `reward.rs` | one step's reward, ensemble spread, a trajectory's return |
//! | `batch.rs` | many rows, on r4-infer's run-time vector-unit dispatch; threaded and fused multiply-add variants |
//!
//! Conventions (after rustls-ffi):
//!
//! * every fallible function returns an [`r4_status`]; `R4_OK` is 0 and
//!   [`r4_status_message`] gives a static message for each value;
//! * out-parameters are written only on success;
//! * every pointer is checked for NULL; lengths are passed explicitly and
//!   checked against the model, and a size whose bytes would exceed
//!   `PTRDIFF_MAX` is refused with `R4_LENGTH_MISMATCH` before any slice is
//!   formed;
//! * panics never cross the boundary (`R4_PANIC`);
//! * every constructor has a matching [`r4_model_free`] (a no-op for models
//!   placed in caller memory by [`r4_model_init`]).
//!
//! The reward calls are real-time safe: no allocation, lock or system call,
//! and safe to call concurrently on one model from several threads. Their
//! stack is bounded and measured (`ffi/tests/stack.rs`, release build):
//!
//! | entry point | 10-100-100-1 | 10-1024-1024-1 (widest layers) |
//! |---|---|---|
//! | `r4_reward` | 2 KiB | 9 KiB |
//! | `r4_reward_ensemble` | 3 KiB | 10 KiB |
//! | `r4_reward_batch` | 6 KiB | 10 KiB |
//! | `r4_return` | 2 KiB | 9 KiB |
//!
//! so a thread with 10 KiB of stack to spare can call any of them (the test
//! fails above 10 KiB).
#![deny(missing_docs)]
#![deny(clippy::undocumented_unsafe_blocks)]
#![allow(non_camel_case_types)]

pub mod batch;
mod boundary;
mod reward;
mod status;
mod storage;

pub use batch::{r4_reward_batch, r4_reward_batch_fast, r4_reward_batch_mt};
pub use reward::{r4_return, r4_reward, r4_reward_ensemble};
pub use status::{r4_status, r4_status_message, r4_version};
pub use storage::{
    r4_activation, r4_model, r4_model_free, r4_model_from_bytes, r4_model_from_file,
    r4_model_get_info, r4_model_get_layers, r4_model_info, r4_model_init, r4_model_required_size,
    r4_output_activation,
};
