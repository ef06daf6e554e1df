//! What a sweep produces: one [`Row`] per run, the [`Event`]s it reports as
//! it goes, and the [`Summary`] per (task, method, x).

use r4_infer::OutputActivation;
use serde::Serialize;

use crate::train::Knob;

/// One finished run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// `noise`, `classes` or `baselines`.
    pub experiment: String,
    /// Task name.
    pub task: String,
    /// Method name.
    pub method: String,
    /// The swept value (`η`, `n`; 0 for baselines).
    pub x: f64,
    /// Seed.
    pub seed: u64,
    /// Test TAC.
    pub tac: f64,
    /// The soft-rank strength ε the run trained with, when it was chosen on
    /// a validation split ([`Method::chooses`](super::Method::chooses)); `None` when fixed.
    pub eps: Option<f64>,
    /// The L2 penalty λ the run trained with, when it was chosen on a
    /// validation split; `None` when fixed.
    pub l2: Option<f64>,
    /// The output activation the run trained with, when it was chosen with
    /// λ on a validation split ([`Method::outputs`](super::Method::outputs)); `None` when fixed.
    pub output: Option<OutputActivation>,
    /// Training seconds, wall time (a validation search included, for
    /// methods that choose a setting per run): other load on the machine
    /// lengthens it.
    pub seconds: f64,
    /// CPU seconds of the thread that ran it, over the same span with the
    /// test evaluation included: unlike `seconds`, load from other processes
    /// does not change it. `None` where the platform does not report it
    /// (read from Linux's `/proc/thread-self/schedstat`).
    pub cpu_seconds: Option<f64>,
}

/// Mean and spread of the runs of one (task, method, x).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Task.
    pub task: String,
    /// Method.
    pub method: String,
    /// Swept value.
    pub x: f64,
    /// Runs.
    pub runs: usize,
    /// Mean TAC.
    pub mean: f64,
    /// Sample standard deviation of TAC.
    pub std: f64,
    /// Lowest TAC.
    pub min: f64,
    /// Highest TAC.
    pub max: f64,
}

/// What an experiment reports as it goes ([`noise`](super::noise), [`classes`](super::classes),
/// [`baselines`](super::baselines)): the validation trainings of per-task searches
/// (`-l2-pooled` methods, which run before any run can finish), each
/// per-task choice, then every finished run, with the validation trainings
/// of a run's own search (`-tuned`, `-l2-tuned`) before it.
///
/// ```
/// use std::sync::Mutex;
/// use r4_train::experiment::{Event, Method, Task, baselines};
/// use r4_train::train::TrainConfig;
/// let cfg = TrainConfig { steps: 5, batch: 4, hidden: vec![8], ensemble: 1, ..TrainConfig::paper() };
/// let tasks = [Task::arm_sized(40, 30, 1)];
/// let methods = [Method::r4_pav(&cfg).pooled_l2(&[0.0, 0.1])];
/// let seen = Mutex::new(Vec::new());
/// let report = |e: Event<'_>| {
///     let kind = match e {
///         Event::Search { .. } => "search",
///         Event::Chosen { .. } => "chosen",
///         Event::Run { .. } => "run",
///     };
///     seen.lock().unwrap().push(kind);
/// };
/// let rows = baselines(&tasks, &methods, &[0, 1], 1, &report).unwrap();
/// assert_eq!(rows.len(), 2);
/// // 2 candidates × 2 seeds' splits, one choice, 2 runs.
/// assert_eq!(*seen.lock().unwrap(), ["search", "search", "search", "search", "chosen", "run", "run"]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event<'a> {
    /// One candidate of a search was scored on one seed's validation split:
    /// of a per-task search (`-l2-pooled` methods, before any run), or of a
    /// run's own search (`-tuned`, `-l2-tuned`, while the runs go).
    Search {
        /// Candidates scored so far: over every per-task search, or within
        /// the run's grid for a run's own search.
        done: usize,
        /// Candidates to score in all (every per-task search's, or the
        /// run's grid).
        total: usize,
        /// Task.
        task: &'a str,
        /// Method.
        method: &'a str,
        /// The swept value.
        x: f64,
        /// The seed whose split it was.
        seed: u64,
        /// Which setting is searched.
        knob: Knob,
        /// The candidate value.
        value: f64,
        /// The candidate output activation, when the search chooses one
        /// with λ ([`Method::outputs`](super::Method::outputs)).
        output: Option<OutputActivation>,
        /// Its validation pairwise accuracy.
        accuracy: f64,
    },
    /// A per-task search chose the setting every seed of (task, method, x)
    /// trains with.
    Chosen {
        /// Task.
        task: &'a str,
        /// Method.
        method: &'a str,
        /// The swept value.
        x: f64,
        /// Which setting was chosen.
        knob: Knob,
        /// The value chosen.
        value: f64,
        /// The output activation chosen with it, when the search chooses one
        /// ([`Method::outputs`](super::Method::outputs)).
        output: Option<OutputActivation>,
        /// Its mean validation accuracy over the seeds' splits.
        accuracy: f64,
        /// How many seeds' splits the mean is over.
        splits: usize,
    },
    /// A run finished.
    Run {
        /// Runs finished so far.
        done: usize,
        /// Runs in all.
        total: usize,
        /// The run.
        row: &'a Row,
    },
}

/// How an experiment reports its [`Event`]s (called from worker threads).
pub type Report<'a> = &'a (dyn Fn(Event<'_>) + Sync);

/// Mean and spread per (task, method, x), in first-seen order.
pub fn summarize(rows: &[Row]) -> Vec<Summary> {
    let mut keys: Vec<(String, String, f64)> = Vec::new();
    for r in rows {
        let k = (r.task.clone(), r.method.clone(), r.x);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(task, method, x)| {
            let v: Vec<f64> = rows
                .iter()
                .filter(|r| r.task == task && r.method == method && r.x == x)
                .map(|r| r.tac)
                .collect();
            let n = v.len() as f64;
            let mean = v.iter().sum::<f64>() / n;
            let std = if v.len() > 1 {
                (v.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            Summary {
                task,
                method,
                x,
                runs: v.len(),
                mean,
                std,
                min: v.iter().copied().fold(f64::INFINITY, f64::min),
                max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect()
}
