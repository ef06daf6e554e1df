//! `Model.info`: what a model file says about the model, as a dict.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use r4_infer::ModelSpec;

/// The spec's fields, the recorded loss and reward statistics.
pub fn info_dict<'py>(py: Python<'py>, s: &ModelSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("obs_dim", s.obs_dim)?;
    d.set_item("act_dim", s.act_dim)?;
    d.set_item("state_only", !s.uses_action)?;
    d.set_item("hidden", s.hidden_widths().to_vec())?;
    d.set_item("activation", s.activation.name())?;
    d.set_item("output_activation", s.output_activation.name())?;
    d.set_item("members", s.members)?;
    d.set_item("classes", s.num_classes)?;
    d.set_item("gamma", s.gamma)?;
    d.set_item("output_scale", s.output_scale)?;
    d.set_item("output_shift", s.output_shift)?;
    d.set_item("soft_rank", s.soft_rank.kind.name())?;
    d.set_item("eps", s.soft_rank.eps)?;
    d.set_item("zscore", s.soft_rank.zscore)?;
    d.set_item("steps", s.train.steps)?;
    d.set_item("batch", s.train.batch)?;
    d.set_item("lr", s.train.lr)?;
    d.set_item("l2", s.train.l2)?;
    d.set_item("seed", s.train.seed)?;
    d.set_item("trajectories", s.train.trajectories)?;
    d.set_item("loss", s.notes.loss())?;
    let stats = match s.notes.reward {
        None => None,
        Some(r) => {
            let st = PyDict::new(py);
            st.set_item("mean", r.mean)?;
            st.set_item("std", r.std)?;
            st.set_item("fraction_positive", r.fraction_positive)?;
            st.set_item("return_length_corr", r.return_length_corr)?;
            Some(st)
        }
    };
    d.set_item("reward_stats", stats)?;
    Ok(d)
}
