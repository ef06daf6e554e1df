//! # r4-infer
//!
//! The reward model file (`.r4`) and heap-free loading of it into an
//! [`r4_core`] model. `#![no_std]`; the `std` feature adds encoding and file I/O.
//!
//! ```text
//! model.r4 bytes ──> decode ──> r4_core::Mlp / runtime-shaped model ──> reward(s, a)
//! ```
#![no_std]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

pub use r4_core;
