//! Why input data was refused.

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with input data, located as precisely as possible.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct DataError {
    /// The file.
    pub file: PathBuf,
    /// Trajectory index (0-based, in file order), when known.
    pub trajectory: Option<usize>,
    /// Step within the trajectory, when known.
    pub step: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl DataError {
    pub(crate) fn new(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            trajectory: None,
            step: None,
            message: message.into(),
        }
    }
    pub(crate) fn at(mut self, trajectory: usize, step: Option<usize>) -> Self {
        self.trajectory = Some(trajectory);
        self.step = step;
        self
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(t) = self.trajectory {
            write!(f, ": trajectory {t}")?;
        }
        if let Some(s) = self.step {
            write!(f, ", step {s}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}
