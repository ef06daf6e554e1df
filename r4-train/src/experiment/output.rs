//! Experiment results as CSV.

use std::path::Path;

use super::{ExperimentError, Row, Summary};

/// Writes the runs as CSV (`experiment,task,method,x,seed,tac,eps,seconds`;
/// `eps` is empty unless it was chosen on a validation split).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), ExperimentError> {
    let mut s = String::from("experiment,task,method,x,seed,tac,eps,seconds\n");
    for r in rows {
        let eps = r.eps.map(|e| e.to_string()).unwrap_or_default();
        s += &format!(
            "{},{},{},{},{},{},{eps},{:.3}\n",
            r.experiment, r.task, r.method, r.x, r.seed, r.tac, r.seconds
        );
    }
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, s.as_bytes()))
        .map_err(|e| ExperimentError::io(path, e))
}

/// Writes the summaries as CSV (`task,method,x,runs,mean,std,min,max`).
pub fn write_summary_csv(path: &Path, sums: &[Summary]) -> Result<(), ExperimentError> {
    let mut s = String::from("task,method,x,runs,mean,std,min,max\n");
    for m in sums {
        s += &format!(
            "{},{},{},{},{:.4},{:.4},{:.4},{:.4}\n",
            m.task, m.method, m.x, m.runs, m.mean, m.std, m.min, m.max
        );
    }
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, s.as_bytes()))
        .map_err(|e| ExperimentError::io(path, e))
}
