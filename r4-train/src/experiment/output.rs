//! Experiment results as CSV.

use std::path::Path;

use super::{Event, ExperimentError, Row, Summary};

/// Writes the runs as CSV
/// (`experiment,task,method,x,seed,tac,eps,l2,seconds,cpu_seconds,output`;
/// `eps`, `l2` and `output` are empty unless chosen on a validation split,
/// `cpu_seconds` is empty where the platform does not report it).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), ExperimentError> {
    let mut s = String::from(CSV_HEADER);
    for r in rows {
        s += &csv_line(r);
    }
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, s.as_bytes()))
        .map_err(|e| ExperimentError::io(path, e))
}

/// The header line of the runs CSV.
pub const CSV_HEADER: &str =
    "experiment,task,method,x,seed,tac,eps,l2,seconds,cpu_seconds,output\n";

/// One run as a line of the runs CSV (after [`CSV_HEADER`]).
///
/// ```
/// use r4_train::experiment::{Row, csv_line};
/// let r = Row { experiment: "baselines".into(), task: "arm".into(), method: "bt".into(),
///               x: 0.0, seed: 1, tac: 0.5, eps: None, l2: Some(0.001), output: None,
///               seconds: 2.0, cpu_seconds: Some(1.5) };
/// assert_eq!(csv_line(&r), "baselines,arm,bt,0,1,0.5,,0.001,2.000,1.500,\n");
/// let joint = Row { method: "bt-joint".into(), output: Some(r4_infer::OutputActivation::Softplus), ..r };
/// assert_eq!(csv_line(&joint), "baselines,arm,bt-joint,0,1,0.5,,0.001,2.000,1.500,softplus\n");
/// ```
pub fn csv_line(r: &Row) -> String {
    let eps = r.eps.map(|e| e.to_string()).unwrap_or_default();
    let l2 = r.l2.map(|e| e.to_string()).unwrap_or_default();
    let cpu = r.cpu_seconds.map(|c| format!("{c:.3}")).unwrap_or_default();
    let output = r.output.map(|o| o.name()).unwrap_or_default();
    format!(
        "{},{},{},{},{},{},{eps},{l2},{:.3},{cpu},{output}\n",
        r.experiment, r.task, r.method, r.x, r.seed, r.tac, r.seconds
    )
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

/// The header line of the search CSV: one line per candidate scored on one
/// seed's validation split by a search: per task (`-l2-pooled` and `-joint`
/// methods) or inside one run (`-tuned`, `-l2-tuned`). `output` is the
/// candidate output activation of a `-joint` method's search, empty
/// otherwise.
pub const SEARCH_CSV_HEADER: &str = "experiment,task,method,x,seed,setting,value,accuracy,output\n";

/// An [`Event::Search`] as a line of the search CSV (after
/// [`SEARCH_CSV_HEADER`]); `None` for any other event. The accuracy is
/// written in full, so sums over splits can be recomputed exactly.
///
/// ```
/// use r4_train::experiment::{Event, search_csv_line};
/// use r4_train::train::Knob;
/// let e = Event::Search { done: 1, total: 4, task: "arm", method: "bt-l2-pooled", x: 0.0,
///                         seed: 3, knob: Knob::L2, value: 0.01, output: None, accuracy: 0.9975 };
/// assert_eq!(search_csv_line("baselines", &e).unwrap(),
///            "baselines,arm,bt-l2-pooled,0,3,l2,0.01,0.9975,\n");
/// let e = Event::Search { done: 1, total: 8, task: "arm", method: "bt-joint", x: 0.0, seed: 3,
///                         knob: Knob::L2, value: 0.1,
///                         output: Some(r4_infer::OutputActivation::Softplus), accuracy: 0.99 };
/// assert_eq!(search_csv_line("baselines", &e).unwrap(),
///            "baselines,arm,bt-joint,0,3,l2,0.1,0.99,softplus\n");
/// ```
pub fn search_csv_line(experiment: &str, e: &Event<'_>) -> Option<String> {
    match *e {
        Event::Search {
            task,
            method,
            x,
            seed,
            knob,
            value,
            output,
            accuracy,
            ..
        } => Some(format!(
            "{experiment},{task},{method},{x},{seed},{},{value},{accuracy},{}\n",
            knob.name(),
            output.map(|o| o.name()).unwrap_or_default()
        )),
        _ => None,
    }
}
