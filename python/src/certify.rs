//! `r4.certify`: the feasible-set certificate, as `r4 certify --json`.

use pyo3::prelude::*;

use r4_train::certify::{FeatureConfig, ReportOptions, report};

use crate::dataset::Dataset;
use crate::errors::IntoPy;
use crate::model::Model;

/// The certificate of `dataset` for linear rewards over `[s, a]` (or `s`
/// with `state_only`, plus a constant with `constant`) with returns
/// discounted by `gamma`; with `model`, whether that linear model lies in
/// the feasible set. A dict with the keys of `r4 certify --json`.
#[pyfunction]
#[pyo3(signature = (dataset, state_only=false, constant=false, gamma=1.0, model=None, soft=true, soft_margin=1e-3, tolerance=1e-6))]
#[allow(clippy::too_many_arguments)]
pub fn certify(
    py: Python<'_>,
    dataset: &Bound<'_, Dataset>,
    state_only: bool,
    constant: bool,
    gamma: f64,
    model: Option<&Bound<'_, Model>>,
    soft: bool,
    soft_margin: f64,
    tolerance: f64,
) -> PyResult<Py<PyAny>> {
    let opts = ReportOptions {
        features: FeatureConfig {
            state_only,
            constant,
            gamma,
        },
        tolerance,
        soft,
        soft_margin,
    };
    let data = &dataset.get().inner;
    let owned = model.map(|m| std::sync::Arc::clone(&m.get().inner));
    let text = py
        .detach(|| {
            let m = owned.as_ref().map(|o| o.model());
            report(data, &opts, m.as_ref()).map(|r| r.json().to_string())
        })
        .py()?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}
