//! # r4-train
//!
//! The host-side trainer of r4, as a library: datasets of rated
//! trajectories, class-stratified sampling, rMSE training, ensembles,
//! metrics, the feasible-set certificate, online feedback and experiments.
//! The `r4` command line (`src/bin/r4/`) is a thin layer over it.
//!
//! ```text
//! ratings.npz / .csv ─> data::Dataset ─> fit::fit(Recipe) ─> train::Search (λ, output) ─> train::train ─> fit::Fitted ─> model.r4
//!                           │              (sampler::Sampler groups; train/engine one step:
//!                           │               net (faer) ─> returns ─> r4-core soft ranks + rMSE
//!                           │               or losses::{rbrl, bradley_terry})
//!                           ├─> eval (r4-infer's deployment path) ─> metrics::Metrics
//!                           ├─> certify::Features ─> certify::certify (clarabel LP) ─> feasible w / conflicting ratings
//!                           └─> experiment (noise, classes, baselines) ─> CSV (+ plot, SVG)
//! policy episodes ─> online::OnlineLearner (queries, incremental training, relabel) <─ teacher ratings
//! sim::arm ─> rated rollouts of a built-in two-link arm
//! ```
//!
//! | module | holds |
//! |---|---|
//! | [`convert`] | a model as ONNX, as a C array, as numpy weights |
//! | [`data`] | `Dataset`, bounded NPZ (own `.npy` parser) and CSV readers, validation, NPZ/NPY writers |
//! | [`sampler`] | class-stratified groups and their target ranks |
//! | [`fit`] | `Recipe` and `fit`: the one training path of every front end |
//! | [`train`] | settings, the step engine, members, ensembles, export, the λ/output search |
//! | [`losses`] | the baselines' losses (RbRL, Bradley–Terry) |
//! | [`mem`] | memory estimates, checked before long jobs |
//! | [`metrics`] | tau-b, pairwise accuracy |
//! | [`eval`] | a saved model on a dataset, through r4-infer |
//! | [`online`] | the incremental learner, query selection, feedback schedule |
//! | `certify` | the LP certificate (feature `certify`) |
//! | [`experiment`] | the paper's sweeps, over recipes |
//! | [`sim`] | built-in simulators |
//! | [`par`] | deterministic parallel loops |
//! | [`reward_stats`] | a learned reward's per-step mean, spread and length bias, with warnings |
//! | `plot` | SVG pictures (feature `plot`) |
//! | `studio` | the rating studio: a local web app to rate, train and export (feature `studio`) |
//!
//! Features: `cli` (the `r4` binary: clap, indicatif, anyhow; implies `plot`
//! and `certify`), `certify` (clarabel), `plot` (plotters); all default. As a
//! library dependency, `default-features = false` builds without any of them.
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
//!
//! `TrainConfig::default()` is the R4 paper's recipe with 4 members. What
//! `r4 train` trains by default is [`fit::Recipe::default`]: R4 with a
//! Bradley–Terry term, λ and the output activation chosen on validation
//! splits of the data, then the ensemble on all of it:
//!
//! ```no_run
//! use std::sync::atomic::AtomicBool;
//! use r4_train::data::Dataset;
//! use r4_train::fit::{Recipe, fit};
//!
//! let data = Dataset::load("ratings.npz")?;
//! let fitted = fit(&Recipe::default(), &data, None, &(), &AtomicBool::new(false))?;
//! std::fs::write("model.r4", fitted.bytes())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

#[cfg(feature = "certify")]
pub mod certify;
pub mod convert;
pub mod data;
pub mod eval;
pub mod experiment;
pub mod fit;
pub mod losses;
pub mod mem;
pub mod metrics;
pub mod online;
pub mod par;
#[cfg(feature = "plot")]
pub mod plot;
pub mod reward_stats;
pub mod sampler;
pub mod sim;
#[cfg(feature = "studio")]
pub mod studio;
pub mod train;

pub use r4_core;
pub use r4_infer;
