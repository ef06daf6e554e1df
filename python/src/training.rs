//! `r4.train` and `TrainedModel`: the `r4 train` command in-process, with
//! progress and Ctrl-C.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use r4_infer::OwnedModel;
use r4_train::fit::{Observer, fit};
use r4_train::train::{Choice, Scored, score_line};

use crate::dataset::Dataset;
use crate::errors::{IntoPy, os_error};
use crate::model::Model;
use crate::options::train_config;

/// How often the waiting thread looks at Ctrl-C and the progress.
const POLL: Duration = Duration::from_millis(20);

/// A trained model with its report.
#[pyclass(module = "r4", frozen)]
pub struct TrainedModel {
    model: Py<Model>,
    bytes: Vec<u8>,
    report: Py<PyAny>,
}

#[pymethods]
impl TrainedModel {
    /// The trained model.
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<Model> {
        self.model.clone_ref(py)
    }

    /// The report of `r4 train` (`<model>.report.json`) as a dict.
    #[getter]
    fn report(&self, py: Python<'_>) -> Py<PyAny> {
        self.report.clone_ref(py)
    }

    /// The model file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.bytes)
    }

    /// Writes the model file atomically and, with `report`, the JSON report
    /// first (as `r4 train` does: a model file always has its report).
    #[pyo3(signature = (path, report=None))]
    fn save(&self, py: Python<'_>, path: PathBuf, report: Option<PathBuf>) -> PyResult<()> {
        if let Some(rp) = report {
            let json = py.import("json")?;
            let text: String = json
                .call_method(
                    "dumps",
                    (self.report.bind(py),),
                    Some(&{
                        let kw = PyDict::new(py);
                        kw.set_item("indent", 2)?;
                        kw
                    }),
                )?
                .extract()?;
            py.detach(|| {
                r4_infer::write_atomic(&rp, |f| std::io::Write::write_all(f, text.as_bytes()))
            })
            .map_err(|e| os_error(&rp, e))?;
        }
        let bytes = &self.bytes;
        py.detach(|| r4_infer::write_atomic(&path, |f| std::io::Write::write_all(f, bytes)))
            .map_err(|e| os_error(&path, e))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!("r4.TrainedModel({})", self.model.bind(py).borrow().repr())
    }
}

impl Model {
    fn repr(&self) -> String {
        let s = self.inner.spec();
        format!("{} member(s), hidden {:?}", s.members, s.hidden_widths())
    }
}

/// Trains a reward model on `dataset` with `r4 train`'s settings (see
/// `r4.train` in Python for the keywords). `progress(done, total, message)`
/// is called from the calling thread as steps complete, and once for each
/// result of an `l2_choose` search.
#[pyfunction]
#[pyo3(signature = (dataset, test=None, options=None, progress=None))]
pub fn train(
    py: Python<'_>,
    dataset: &Bound<'_, Dataset>,
    test: Option<&Bound<'_, Dataset>>,
    options: Option<&Bound<'_, PyDict>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<TrainedModel> {
    let recipe = train_config(options)?;
    let data = Arc::clone(&dataset.get().inner);
    let test = test.map(|t| Arc::clone(&t.get().inner));
    let total = recipe.total_steps(&data);
    let observer = PyObserver::default();
    let fitted = watched(py, progress, total, &observer, |stop| {
        fit(&recipe, &data, test.as_deref(), &observer, stop)
    })?
    .py()?;
    let report = fitted.report();
    let text = serde_json::to_string(&report)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let report = py.import("json")?.call_method1("loads", (text,))?.unbind();
    let model = OwnedModel::from_bytes(fitted.bytes()).py()?;
    Ok(TrainedModel {
        model: Py::new(py, Model::new(model))?,
        bytes: fitted.finished.bytes,
        report,
    })
}

/// Runs `work` on a worker thread without the GIL while the calling thread
/// shows `observer`'s progress (out of `total` steps) to `progress` and
/// looks at Ctrl-C every [`POLL`]; an error from the callback or a signal
/// sets the stop flag `work` is given, waits for it to end, and is raised.
fn watched<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    total: usize,
    observer: &PyObserver,
    work: impl FnOnce(&AtomicBool) -> T + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let (done, message, notes) = (&observer.done, &observer.message, &observer.notes);
    std::thread::scope(|s| {
        let worker = s.spawn(|| work(&stop));
        let mut shown = usize::MAX;
        let interrupted = loop {
            let finished = py.detach(|| {
                for _ in 0..5 {
                    if worker.is_finished() {
                        return true;
                    }
                    std::thread::sleep(POLL / 5);
                }
                worker.is_finished()
            });
            if let Some(p) = progress {
                let d = done.load(Ordering::Relaxed).min(total);
                let pending = notes
                    .lock()
                    .map(|mut n| std::mem::take(&mut *n))
                    .unwrap_or_default();
                if let Some(e) = pending
                    .into_iter()
                    .find_map(|note| p.call1((d, total, note)).err())
                {
                    break Some(e);
                }
                if d != shown || finished {
                    shown = d;
                    let msg = message.lock().map(|m| m.clone()).unwrap_or_default();
                    if let Err(e) = p.call1((d, total, msg)) {
                        break Some(e);
                    }
                }
            }
            if let Err(e) = py.check_signals() {
                break Some(e);
            }
            if finished {
                break None;
            }
        };
        if let Some(e) = interrupted {
            stop.store(true, Ordering::Relaxed);
            let _ = py.detach(|| worker.join());
            return Err(e);
        }
        py.detach(|| worker.join()).map_err(|_| {
            pyo3::exceptions::PyRuntimeError::new_err("r4: the training thread panicked")
        })
    })
}

/// What Python's progress callback is shown: the steps done, the latest
/// message, and each search result once (never overwritten by the step
/// messages that follow it between two polls).
#[derive(Default)]
struct PyObserver {
    done: AtomicUsize,
    message: Mutex<String>,
    notes: Mutex<Vec<String>>,
}

impl PyObserver {
    fn note(&self, line: String) {
        if let Ok(mut n) = self.notes.lock() {
            n.push(line);
        }
    }
}

impl Observer for PyObserver {
    fn step(&self, _member: usize, _step: usize, msg: &str) {
        self.done.fetch_add(1, Ordering::Relaxed);
        if !msg.is_empty()
            && let Ok(mut m) = self.message.lock()
        {
            msg.clone_into(&mut m);
        }
    }

    fn scored(&self, scored: &Scored, splits: usize) {
        self.note(score_line(scored, splits));
    }

    fn chosen(&self, choice: &Choice) {
        if let Some(why) = &choice.skipped {
            let output = choice
                .output
                .map_or(String::new(), |o| format!(", a {} output", o.name()));
            self.note(format!(
                "λ not chosen: {why}; training with λ = {}{output}",
                choice.l2
            ));
        }
    }
}
