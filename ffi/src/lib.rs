//! # r4-ffi
//!
//! The C ABI of r4 (`include/r4.h`): an opaque `r4_model`, a status enum
//! returned by every call, and real-time-safe reward calls.
//!
//! ```text
//! model.r4 ─> r4_model_from_bytes / _from_file ─> r4_reward(obs, act) ─> C/C++ control loop
//! ```
#![deny(missing_docs)]
