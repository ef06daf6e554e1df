//! The end of a training run as every front end reports it: the model file's
//! bytes, metrics through the deployment path, and the JSON report.

use super::error::TrainError;
use super::export::Trained;
use crate::data::Dataset;
use crate::eval;
use crate::metrics::Metrics;

/// A trained model encoded as a model file, with its metrics computed from
/// those bytes (the path a deployed model takes).
#[derive(Debug, Clone)]
pub struct Finished {
    /// The model file.
    pub bytes: Vec<u8>,
    /// Metrics on the training data.
    pub train: Metrics,
    /// Metrics on the test data, if given.
    pub test: Option<Metrics>,
}

/// Encodes `trained` and evaluates the decoded model on `data` and `test`.
///
/// ```
/// use r4_train::train::{TrainConfig, finish, report_json, train};
/// let (data, _) = r4_train::sim::arm::generate(40, 4, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 1, ..TrainConfig::default() };
/// let trained = train(&cfg, &data, None, &|_, _, _| {})?;
/// let done = finish(&trained, &data, None)?;
/// assert_eq!(report_json(&trained, &done)["model_bytes"], done.bytes.len());
/// # Ok::<(), r4_train::train::TrainError>(())
/// ```
pub fn finish(
    trained: &Trained,
    data: &Dataset,
    test: Option<&Dataset>,
) -> Result<Finished, TrainError> {
    let bytes = r4_infer::encode(&trained.parts())?;
    let model = r4_infer::OwnedModel::from_bytes(&bytes)?;
    let m = model.model();
    let threads = trained.config.threads;
    let train = eval::evaluate(&m, data, threads)?.0;
    let test = test
        .map(|t| eval::evaluate(&m, t, threads))
        .transpose()?
        .map(|x| x.0);
    Ok(Finished { bytes, train, test })
}

/// The report of `r4 train` (`<model>.report.json`): settings, history, kept
/// steps, timings and final metrics. The file names (`data`, `test`,
/// `model`) are null; front ends that have files fill them in.
pub fn report_json(trained: &Trained, done: &Finished) -> serde_json::Value {
    serde_json::json!({
        "data": serde_json::Value::Null,
        "test": serde_json::Value::Null,
        "model": serde_json::Value::Null,
        "model_bytes": done.bytes.len(),
        "output_scale": trained.spec.output_scale,
        "train": trained,
        "final": { "train": done.train, "test": done.test },
    })
}
