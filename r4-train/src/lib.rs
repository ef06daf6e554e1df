//! # r4-train
//!
//! The host-side trainer of r4: datasets of rated trajectories, class-stratified
//! sampling, rMSE training, ensembles, metrics and the `r4` command line.
//!
//! ```text
//! ratings.npz / .csv ─> data::Dataset ─> sampler::Sampler ─> train::train (net: faer; r4-core: soft ranks, rMSE;
//!        │                                                  │              losses: RbRL, Bradley–Terry baselines)
//!        │                                                  └─> train::Trained ─> r4_infer::save ─> model.r4
//!        ├─> certify::Features ─> certify::certify (clarabel LP) ─> feasible w / conflicting ratings
//!        └─> experiment (noise, classes, baselines) ─> CSV + plot::write_experiment_svg
//! policy episodes ─> online::OnlineLearner (queries, incremental training, relabel) <─ teacher ratings
//! ```
//!
//! ```no_run
//! use r4_train::data::Dataset;
//! use r4_train::train::{TrainConfig, train};
//!
//! let data = Dataset::load("ratings.npz")?;
//! let model = train(&TrainConfig::default(), &data, None, &|_, _, _| {})?;
//! r4_infer::save("model.r4", &model.parts())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod adam;
pub mod arm;
pub mod certify;
pub mod data;
pub mod eval;
pub mod experiment;
pub mod losses;
pub mod metrics;
pub mod net;
pub mod npy;
pub mod online;
pub mod plot;
pub mod sampler;
pub mod train;

pub use r4_core;
pub use r4_infer;
