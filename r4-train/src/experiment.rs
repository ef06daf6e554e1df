//! The R4 paper's claims, checkable with one command each (`r4 experiment
//! noise|classes|baselines`).
//!
//! * **Label noise.** A fraction `η` of the training ratings is moved to a
//!   neighbouring class. The test TAC of R4 and of RbRL is measured against
//!   `η`.
//! * **Number of classes.** The same training returns are re-rated into `n`
//!   equally filled classes, and the test TAC is measured against `n`.
//! * **Baselines.** R4 with PAV and with Sinkhorn soft ranks, RbRL and
//!   Bradley–Terry, over seeds.
//!
//! TAC (the Trajectory Alignment Coefficient) is the Kendall tau-b between
//! predicted and true returns on the test set. Every run is a single-member
//! model trained on one thread, so results do not depend on how many runs go
//! in parallel. The same settings give the same numbers bit for bit.
//!
//! ```
//! use r4_train::experiment::{add_noise, rerate};
//! let (ds, _) = r4_train::arm::generate(40, 4, 1);
//! let noisy = add_noise(&ds, 0.25, 7);
//! let moved = ds.ratings.iter().zip(&noisy.ratings).filter(|(a, b)| a != b).count();
//! assert_eq!(moved, 10);
//! assert_eq!(rerate(&ds, 2).unwrap().num_classes, 2);
//! ```

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use r4_infer::SoftRankKind;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::data::Dataset;
use crate::metrics::kendall_tau_b;
use crate::train::{Loss, SINKHORN_EPS, TrainConfig, inputs, predict_returns, train};

/// A train/test pair.
#[derive(Debug, Clone)]
pub struct Task {
    /// Name (file stem or `arm`).
    pub name: String,
    /// Training data.
    pub train: Dataset,
    /// Test data (needs true returns).
    pub test: Dataset,
}

impl Task {
    /// The built-in arm: 400 training and 300 test rollouts in 4 classes.
    pub fn arm(seed: u64) -> Self {
        Self::arm_sized(400, 300, seed)
    }

    /// The built-in arm with the given sizes.
    pub fn arm_sized(train: usize, test: usize, seed: u64) -> Self {
        Self {
            name: "arm".into(),
            train: crate::arm::generate(train, 4, seed).0,
            test: crate::arm::generate(test, 4, seed.wrapping_add(1000)).0,
        }
    }

    /// Every `NAME_train.npz` with a `NAME_test.npz` beside it in `dir`,
    /// sorted by name.
    pub fn from_dir(dir: &Path) -> Result<Vec<Self>, String> {
        let rd =
            std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
        let mut names: Vec<String> = rd
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                e.file_name()
                    .to_str()
                    .and_then(|n| n.strip_suffix("_train.npz"))
                    .map(str::to_owned)
            })
            .filter(|n| dir.join(format!("{n}_test.npz")).exists())
            .collect();
        names.sort();
        if names.is_empty() {
            return Err(format!(
                "{}: no NAME_train.npz / NAME_test.npz pairs",
                dir.display()
            ));
        }
        names
            .into_iter()
            .map(|n| {
                let load = |p: PathBuf| Dataset::load(&p).map_err(|e| e.to_string());
                Ok(Self {
                    train: load(dir.join(format!("{n}_train.npz")))?,
                    test: load(dir.join(format!("{n}_test.npz")))?,
                    name: n,
                })
            })
            .collect()
    }
}

/// A named training configuration.
#[derive(Debug, Clone)]
pub struct Method {
    /// Name in the CSV and plots.
    pub name: String,
    /// Its settings (seed, threads and ensemble are set per run).
    pub cfg: TrainConfig,
}

impl Method {
    /// R4 with the PAV L2 soft rank (the paper's recipe).
    pub fn r4_pav(base: &TrainConfig) -> Self {
        Self {
            name: "r4-pav".into(),
            cfg: TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::PavL2,
                ..base.clone()
            },
        }
    }

    /// R4 with the Sinkhorn soft rank, ε = [`SINKHORN_EPS`].
    pub fn r4_sinkhorn(base: &TrainConfig) -> Self {
        Self {
            name: "r4-sinkhorn".into(),
            cfg: TrainConfig {
                loss: Loss::Rmse,
                soft_rank: SoftRankKind::Sinkhorn,
                eps: SINKHORN_EPS,
                ..base.clone()
            },
        }
    }

    /// The RbRL baseline.
    pub fn rbrl(base: &TrainConfig) -> Self {
        Self {
            name: "rbrl".into(),
            cfg: TrainConfig {
                loss: Loss::Rbrl,
                ..base.clone()
            },
        }
    }

    /// The Bradley–Terry baseline.
    pub fn bt(base: &TrainConfig) -> Self {
        Self {
            name: "bt".into(),
            cfg: TrainConfig {
                loss: Loss::BradleyTerry,
                ..base.clone()
            },
        }
    }
}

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
    /// Training seconds.
    pub seconds: f64,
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

/// Moves `round(η N)` ratings (chosen with `seed`) to a neighbouring class:
/// up or down at random, inward at the ends.
pub fn add_noise(ds: &Dataset, eta: f64, seed: u64) -> Dataset {
    let mut out = ds.clone();
    let n = ds.len();
    let k = ds.num_classes as u32;
    let m = ((eta.clamp(0.0, 1.0) * n as f64).round() as usize).min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4E01_5E00);
    let mut idx: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        idx.swap(i, rng.random_range(0..=i));
    }
    for &i in &idx[..m] {
        let c = out.ratings[i];
        let up = rng.random_range(0..2u32) == 1;
        out.ratings[i] = if k < 2 {
            c
        } else if c == 0 || (up && c + 1 < k) {
            c + 1
        } else {
            c - 1
        };
    }
    out
}

/// Re-rates `ds` into `n` equally filled classes by quantiles of its true
/// returns.
pub fn rerate(ds: &Dataset, n: usize) -> Result<Dataset, String> {
    let tr = ds
        .true_return
        .as_ref()
        .ok_or("re-rating needs true returns in the data")?;
    if n < 2 || n > ds.len() {
        return Err(format!("{n} classes for {} trajectories", ds.len()));
    }
    let mut sorted = tr.clone();
    sorted.sort_by(f64::total_cmp);
    let th: Vec<f64> = (1..n).map(|k| sorted[k * sorted.len() / n]).collect();
    let mut out = ds.clone();
    out.ratings = tr
        .iter()
        .map(|r| th.iter().filter(|&&t| *r >= t).count() as u32)
        .collect();
    out.num_classes = out.ratings.iter().max().map_or(0, |&m| m as usize + 1);
    let mut counts = vec![0usize; out.num_classes];
    for &r in &out.ratings {
        counts[r as usize] += 1;
    }
    if out.num_classes != n || counts.contains(&0) {
        return Err(format!(
            "the true returns have too many ties for {n} classes (counts {counts:?})"
        ));
    }
    Ok(out)
}

/// Test TAC of a single-member model trained with `cfg` on `train`.
pub fn run_one(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    test: &Dataset,
) -> Result<(f64, f64), String> {
    let start = Instant::now();
    let t = train(cfg, train_ds, None, &|_, _, _| {}).map_err(|e| e.to_string())?;
    let seconds = start.elapsed().as_secs_f64();
    let x = inputs(test, cfg.state_only, &t.input_mean, &t.input_inv_std);
    let p = t.shape().param_count();
    let mut pred = vec![0.0f64; test.len()];
    for k in 0..t.spec.members as usize {
        let r = predict_returns(
            &t.shape(),
            &t.params[k * p..(k + 1) * p],
            test,
            &x,
            cfg.gamma,
        );
        pred.iter_mut().zip(r).for_each(|(a, b)| *a += b);
    }
    let truth = test
        .true_return
        .as_ref()
        .ok_or("the test data has no true returns")?;
    let tac = kendall_tau_b(&pred, truth).ok_or("TAC undefined (constant predictions)")?;
    Ok((tac, seconds))
}

/// One planned run.
struct Job {
    task: usize,
    method: usize,
    x: f64,
    seed: u64,
}

/// Every (task, x, method, seed), in that nesting order.
fn grid(tasks: usize, xs: &[f64], methods: usize, seeds: &[u64]) -> Vec<Job> {
    let mut jobs = Vec::with_capacity(tasks * xs.len() * methods * seeds.len());
    for task in 0..tasks {
        for &x in xs {
            for method in 0..methods {
                for &seed in seeds {
                    jobs.push(Job {
                        task,
                        method,
                        x,
                        seed,
                    });
                }
            }
        }
    }
    jobs
}

/// Runs `jobs` on `threads` workers; `data(job)` gives its training set.
fn run_jobs(
    experiment: &str,
    tasks: &[Task],
    methods: &[Method],
    jobs: Vec<Job>,
    threads: usize,
    data: &(dyn Fn(&Job) -> Result<Dataset, String> + Sync),
    progress: &(dyn Fn(usize, usize, &Row) + Sync),
) -> Result<Vec<Row>, String> {
    let total = jobs.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Vec<Mutex<Option<Result<Row, String>>>> =
        (0..total).map(|_| Mutex::new(None)).collect();
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    std::thread::scope(|s| {
        for _ in 0..threads.min(total.max(1)) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        break;
                    }
                    let j = &jobs[i];
                    let m = &methods[j.method];
                    let cfg = TrainConfig {
                        seed: j.seed,
                        threads: 1,
                        ensemble: 1,
                        ..m.cfg.clone()
                    };
                    let r = data(j).and_then(|ds| {
                        let (tac, seconds) = run_one(&cfg, &ds, &tasks[j.task].test)?;
                        Ok(Row {
                            experiment: experiment.into(),
                            task: tasks[j.task].name.clone(),
                            method: m.name.clone(),
                            x: j.x,
                            seed: j.seed,
                            tac,
                            seconds,
                        })
                    });
                    if let Ok(row) = &r {
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total, row);
                    }
                    if let Ok(mut slot) = results[i].lock() {
                        *slot = Some(r);
                    }
                }
            });
        }
    });
    results
        .into_iter()
        .map(|m| {
            m.into_inner()
                .ok()
                .flatten()
                .unwrap_or_else(|| Err("a worker failed".into()))
        })
        .collect()
}

/// The label-noise sweep.
pub fn noise(
    tasks: &[Task],
    methods: &[Method],
    etas: &[f64],
    seeds: &[u64],
    threads: usize,
    progress: &(dyn Fn(usize, usize, &Row) + Sync),
) -> Result<Vec<Row>, String> {
    let jobs = grid(tasks.len(), etas, methods.len(), seeds);
    run_jobs(
        "noise",
        tasks,
        methods,
        jobs,
        threads,
        &|j| Ok(add_noise(&tasks[j.task].train, j.x, j.seed)),
        progress,
    )
}

/// The number-of-classes sweep.
pub fn classes(
    tasks: &[Task],
    methods: &[Method],
    ns: &[usize],
    seeds: &[u64],
    threads: usize,
    progress: &(dyn Fn(usize, usize, &Row) + Sync),
) -> Result<Vec<Row>, String> {
    let xs: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
    let jobs = grid(tasks.len(), &xs, methods.len(), seeds);
    run_jobs(
        "classes",
        tasks,
        methods,
        jobs,
        threads,
        &|j| rerate(&tasks[j.task].train, j.x as usize),
        progress,
    )
}

/// Every method on every task over seeds.
pub fn baselines(
    tasks: &[Task],
    methods: &[Method],
    seeds: &[u64],
    threads: usize,
    progress: &(dyn Fn(usize, usize, &Row) + Sync),
) -> Result<Vec<Row>, String> {
    let jobs = grid(tasks.len(), &[0.0], methods.len(), seeds);
    run_jobs(
        "baselines",
        tasks,
        methods,
        jobs,
        threads,
        &|j| Ok(tasks[j.task].train.clone()),
        progress,
    )
}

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

/// Writes the runs as CSV (`experiment,task,method,x,seed,tac,seconds`).
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), String> {
    let mut s = String::from("experiment,task,method,x,seed,tac,seconds\n");
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{:.3}\n",
            r.experiment, r.task, r.method, r.x, r.seed, r.tac, r.seconds
        );
    }
    std::fs::write(path, s).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Writes the summaries as CSV (`task,method,x,runs,mean,std,min,max`).
pub fn write_summary_csv(path: &Path, sums: &[Summary]) -> Result<(), String> {
    let mut s = String::from("task,method,x,runs,mean,std,min,max\n");
    for m in sums {
        s += &format!(
            "{},{},{},{},{:.4},{:.4},{:.4},{:.4}\n",
            m.task, m.method, m.x, m.runs, m.mean, m.std, m.min, m.max
        );
    }
    std::fs::write(path, s).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
