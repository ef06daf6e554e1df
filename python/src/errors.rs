//! Library errors as Python exceptions. Input faults are `ValueError`
//! subclasses; the messages are the library's, as the `r4` command prints
//! them (settings are named by their keyword, as the library names them).

use pyo3::exceptions::{
    PyException, PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyType;

use r4_infer::{InferError, LoadError, SaveError};
use r4_train::certify::CertifyError;
use r4_train::data::DataError;
use r4_train::eval::EvalError;
use r4_train::online::OnlineError;
use r4_train::train::{SearchError, TrainError};

/// The exception classes, made once per interpreter.
struct Classes {
    base: Py<PyType>,
    data: Py<PyType>,
    model: Py<PyType>,
    config: Py<PyType>,
    certify: Py<PyType>,
    train: Py<PyType>,
    file: Py<PyType>,
    missing: Py<PyType>,
    denied: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

fn new_class(
    py: Python<'_>,
    name: &str,
    doc: &str,
    bases: &[&Bound<'_, PyType>],
) -> PyResult<Py<PyType>> {
    let builtins = py.import("builtins")?;
    let ns = pyo3::types::PyDict::new(py);
    ns.set_item("__doc__", doc)?;
    ns.set_item("__module__", "r4")?;
    let bases = pyo3::types::PyTuple::new(py, bases)?;
    let t = builtins.getattr("type")?.call1((name, bases, ns))?;
    Ok(t.cast_into::<PyType>()?.unbind())
}

fn classes(py: Python<'_>) -> PyResult<&'static Classes> {
    CLASSES.get_or_try_init(py, || {
        let exc = py.get_type::<PyException>();
        let value = py.get_type::<PyValueError>();
        let runtime = py.get_type::<PyRuntimeError>();
        let base = new_class(py, "Error", "Base class of every error r4 raises.", &[&exc])?;
        let b = base.bind(py).clone();
        let os = py.get_type::<PyOSError>();
        let file = new_class(
            py,
            "FileError",
            "A file could not be read or written (an OSError: errno and message as the OS gave them).",
            &[&b, &os],
        )?;
        let f = file.bind(py).clone();
        Ok(Classes {
            missing: new_class(
                py,
                "MissingFileError",
                "A file that does not exist (also a FileNotFoundError).",
                &[&f, &py.get_type::<PyFileNotFoundError>()],
            )?,
            denied: new_class(
                py,
                "FilePermissionError",
                "A file r4 may not read or write (also a PermissionError).",
                &[&f, &py.get_type::<PyPermissionError>()],
            )?,
            file,
            data: new_class(
                py,
                "DataError",
                "Input data refused: wrong shape, dtype or length, NaN or infinite values, a bad file.",
                &[&b, &value],
            )?,
            model: new_class(
                py,
                "ModelError",
                "A model file or byte string that is not a valid r4 model.",
                &[&b, &value],
            )?,
            config: new_class(
                py,
                "ConfigError",
                "A setting out of range or in conflict with another.",
                &[&b, &value],
            )?,
            certify: new_class(
                py,
                "CertifyError",
                "The certificate could not be computed for this input.",
                &[&b, &value],
            )?,
            train: new_class(
                py,
                "TrainError",
                "Training failed on valid input (divergence, memory).",
                &[&b, &runtime],
            )?,
            base,
        })
    })
}

/// Adds the exception classes to the module.
pub fn register(py: Python<'_>, m: &Bound<'_, PyModule>) -> PyResult<()> {
    let c = classes(py)?;
    m.add("Error", c.base.bind(py))?;
    m.add("DataError", c.data.bind(py))?;
    m.add("ModelError", c.model.bind(py))?;
    m.add("ConfigError", c.config.bind(py))?;
    m.add("CertifyError", c.certify.bind(py))?;
    m.add("TrainError", c.train.bind(py))?;
    m.add("FileError", c.file.bind(py))?;
    m.add("MissingFileError", c.missing.bind(py))?;
    m.add("FilePermissionError", c.denied.bind(py))?;
    Ok(())
}

/// Which r4 exception.
#[derive(Clone, Copy)]
pub enum Kind {
    /// `r4.DataError`.
    Data,
    /// `r4.ModelError`.
    Model,
    /// `r4.ConfigError`.
    Config,
    /// `r4.CertifyError`.
    Certify,
    /// `r4.TrainError`.
    Train,
}

/// An r4 exception of `kind` with `msg`.
pub fn err(kind: Kind, msg: impl std::fmt::Display) -> PyErr {
    let msg = msg.to_string();
    Python::attach(|py| match classes(py) {
        Ok(c) => {
            let t = match kind {
                Kind::Data => &c.data,
                Kind::Model => &c.model,
                Kind::Config => &c.config,
                Kind::Certify => &c.certify,
                Kind::Train => &c.train,
            };
            PyErr::from_type(t.bind(py).clone(), msg)
        }
        Err(e) => e,
    })
}

/// `r4.DataError`.
pub fn data(msg: impl std::fmt::Display) -> PyErr {
    err(Kind::Data, msg)
}

/// The kind of exception for a training error.
pub fn train_kind(e: &TrainError) -> Kind {
    match e {
        TrainError::Config(_) => Kind::Config,
        TrainError::TestDims { .. }
        | TrainError::NoActions
        | TrainError::TooManyInputs { .. }
        | TrainError::GroupTooLarge { .. }
        | TrainError::Eval(_) => Kind::Data,
        TrainError::Spec(_) => Kind::Model,
        _ => Kind::Train,
    }
}

/// Converts library errors into Python exceptions.
pub trait IntoPy<T> {
    /// The Python form of the error.
    fn py(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, DataError> {
    fn py(self) -> PyResult<T> {
        self.map_err(data)
    }
}

impl<T> IntoPy<T> for Result<T, EvalError> {
    fn py(self) -> PyResult<T> {
        self.map_err(data)
    }
}

impl<T> IntoPy<T> for Result<T, InferError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| match e {
            InferError::InputLength { .. } | InferError::NonFiniteInput { .. } => data(e),
            _ => err(Kind::Model, e),
        })
    }
}

/// An r4 file error (`r4.MissingFileError`, `r4.FilePermissionError` or
/// `r4.FileError`, each also the `OSError` subclass Python would raise)
/// for `io`, with `msg` (which names the file).
pub fn file_error(io: &std::io::Error, msg: impl std::fmt::Display) -> PyErr {
    use std::io::ErrorKind;
    let (errno, msg) = (io.raw_os_error(), msg.to_string());
    Python::attach(|py| match classes(py) {
        Ok(c) => {
            let (t, fallback) = match io.kind() {
                ErrorKind::NotFound => (&c.missing, 2),
                ErrorKind::PermissionDenied => (&c.denied, 13),
                _ => (&c.file, 5),
            };
            PyErr::from_type(t.bind(py).clone(), (errno.unwrap_or(fallback), msg))
        }
        Err(e) => e,
    })
}

impl<T> IntoPy<T> for Result<T, LoadError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| match &e {
            LoadError::Io(_, io) => file_error(io, &e),
            _ => err(Kind::Model, e),
        })
    }
}

impl<T> IntoPy<T> for Result<T, SaveError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| match &e {
            SaveError::Io(_, io) => file_error(io, &e),
            _ => err(Kind::Model, e),
        })
    }
}

impl<T> IntoPy<T> for Result<T, TrainError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| err(train_kind(&e), e))
    }
}

impl<T> IntoPy<T> for Result<T, SearchError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| match e {
            SearchError::Train(t) => err(train_kind(&t), t),
            SearchError::NoValidation { .. } => data(e),
            SearchError::EmptyGrid => err(Kind::Config, e),
            _ => err(Kind::Train, e),
        })
    }
}

impl<T> IntoPy<T> for Result<T, CertifyError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| err(Kind::Certify, e))
    }
}

impl<T> IntoPy<T> for Result<T, OnlineError> {
    fn py(self) -> PyResult<T> {
        self.map_err(|e| {
            let kind = match &e {
                OnlineError::Config(_) => Kind::Config,
                OnlineError::Segment(_) | OnlineError::Data(_) => Kind::Data,
                OnlineError::Train(t) => train_kind(t),
                _ => Kind::Train,
            };
            err(kind, e)
        })
    }
}

/// An r4 file error ([`file_error`]) for a failed write.
pub fn os_error(path: &std::path::Path, e: std::io::Error) -> PyErr {
    file_error(&e, format!("cannot write {}: {e}", path.display()))
}
