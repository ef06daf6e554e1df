//! Python bindings of r4: the native module `r4._r4`, wrapped by the pure
//! Python package `r4` (python/r4).
//!
//! ```text
//! numpy arrays ─arrays.rs (dtype, layout, finiteness)─> model.rs   Model: reward, reward_ensemble, returns
//!                                                    └> dataset.rs Dataset ─> training.rs train ─> TrainedModel
//!                                                                        ├─> certify.rs certify ─> dict
//!                                                                        └─> online.rs OnlineLearner, FeedbackSchedule
//! metrics.rs tau_b, pairwise_accuracy; errors.rs: library errors ─> r4.DataError, r4.ModelError, ...
//! ```
//!
//! Every numeric result comes from the Rust crates unchanged: a reward here
//! has the bits `r4 relabel` and the C ABI give for the same model and input.
#![deny(missing_docs)]

mod arrays;
mod certify;
mod dataset;
mod errors;
mod info;
mod metrics;
mod model;
mod online;
mod options;
mod training;

use pyo3::prelude::*;

/// The native part of the `r4` package.
#[pymodule]
fn _r4(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(py, m)?;
    m.add_class::<model::Model>()?;
    m.add_class::<dataset::Dataset>()?;
    m.add_class::<training::TrainedModel>()?;
    m.add_class::<online::OnlineLearner>()?;
    m.add_class::<online::FeedbackSchedule>()?;
    m.add_function(wrap_pyfunction!(training::train, m)?)?;
    m.add_function(wrap_pyfunction!(certify::certify, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::tau_b, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::pairwise_accuracy, m)?)?;
    m.add_function(wrap_pyfunction!(model::_reward_loop, m)?)?;
    Ok(())
}
