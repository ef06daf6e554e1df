//! `r4.metrics`: the ranking metrics r4 reports.

use pyo3::prelude::*;

use crate::arrays::{Input, fmt_shape, ints};
use crate::errors::data;

fn vector(obj: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f64>> {
    let x = Input::extract(obj, what)?;
    if x.ndim() != 1 {
        return Err(data(format!(
            "`{what}` has shape {}; expected one dimension",
            fmt_shape(&x.shape)
        )));
    }
    let v = x.values_f64();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(data(format!(
            "{what}[{i}] is {}; values must be finite",
            v[i]
        )));
    }
    Ok(v)
}

/// Kendall's tau-b between `pred` and `true` (ties handled as in
/// scipy.stats.kendalltau); None when either is constant.
#[pyfunction]
#[pyo3(signature = (pred, r#true))]
pub fn tau_b(pred: &Bound<'_, PyAny>, r#true: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
    let (x, y) = (vector(pred, "pred")?, vector(r#true, "true")?);
    if x.len() != y.len() {
        return Err(data(format!(
            "`pred` has {} values and `true` {}",
            x.len(),
            y.len()
        )));
    }
    Ok(r4_train::metrics::kendall_tau_b(&x, &y))
}

/// The fraction of cross-class pairs whose predicted returns order as their
/// ratings do (ties count half); None without two classes.
#[pyfunction]
pub fn pairwise_accuracy(
    pred: &Bound<'_, PyAny>,
    ratings: &Bound<'_, PyAny>,
) -> PyResult<Option<f64>> {
    let x = vector(pred, "pred")?;
    let (r, shape) = ints(ratings, "ratings")?;
    if shape != [x.len()] {
        return Err(data(format!(
            "`ratings` has shape {}; expected ({},) like `pred`",
            fmt_shape(&shape),
            x.len()
        )));
    }
    let r = r
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            u32::try_from(c).map_err(|_| data(format!("ratings[{i}] is {c}; ratings are 0..K-1")))
        })
        .collect::<PyResult<Vec<u32>>>()?;
    Ok(r4_train::metrics::pairwise_accuracy(&x, &r))
}
