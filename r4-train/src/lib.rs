//! # r4-train
//!
//! The host-side trainer of r4: datasets of rated trajectories, class-stratified
//! sampling, rMSE training, ensembles, metrics, the linear-reward certificate
//! and the `r4` command line.
//!
//! ```text
//! ratings.npz / .csv ─> data ─> sampler ─> trainer (r4-core math) ─> r4-infer encode ─> model.r4
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub use r4_core;
pub use r4_infer;
