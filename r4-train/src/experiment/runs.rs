//! Planning and running the grid of (task, x, method, seed), in parallel and
//! deterministically; summaries of the results.

use std::collections::BTreeMap;
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use r4_infer::OutputActivation;

use super::perturb::{NoiseModel, rerate};
use super::rows::{Event, Report, Row};
use super::{ExperimentError, Method, Task};
use crate::data::Dataset;
use crate::metrics::kendall_tau_b;
use crate::train::{
    Knob, OutputScores, TrainConfig, best_of, best_pair, ensemble_returns, train,
    validation_scores, with_output,
};

/// CPU seconds the calling thread has run, from Linux's
/// `/proc/thread-self/schedstat` (nanoseconds on the CPU); `None` where it
/// cannot be read.
///
/// ```
/// if let Some(a) = r4_train::experiment::thread_cpu_seconds() {
///     let mut x = 0u64;
///     for i in 0..2_000_000u64 { x = x.wrapping_add(std::hint::black_box(i)); }
///     assert!(r4_train::experiment::thread_cpu_seconds().unwrap() > a, "{x}");
/// }
/// ```
pub fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns as f64 * 1e-9)
}

/// Test TAC of a single-member model trained with `cfg` on `train`.
pub fn run_one(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    test: &Dataset,
) -> Result<(f64, f64), ExperimentError> {
    let start = Instant::now();
    let t = train(cfg, train_ds, None, &|_, _, _| {})?;
    let seconds = start.elapsed().as_secs_f64();
    let pred = ensemble_returns(&t, cfg, test);
    let truth = test
        .true_return
        .as_ref()
        .ok_or(ExperimentError::NoTrueReturns { what: "TAC" })?;
    let tac = kendall_tau_b(&pred, truth).ok_or(ExperimentError::UndefinedTac)?;
    Ok((tac, seconds))
}

/// Chooses ε from `grid` on a validation split of the training data:
/// [`choose`] with [`Knob::Eps`].
///
/// ```
/// use r4_train::experiment::choose_eps;
/// use r4_train::train::TrainConfig;
/// let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 1, ..TrainConfig::paper() };
/// let (eps, acc) = choose_eps(&cfg, &ds, &[0.1, 1.0]).unwrap();
/// assert!(eps == 0.1 || eps == 1.0);
/// assert!((0.0..=1.0).contains(&acc));
/// ```
pub fn choose_eps(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    grid: &[f64],
) -> Result<(f64, f64), ExperimentError> {
    choose(cfg, train_ds, Knob::Eps, grid)
}

/// Chooses the setting `knob` from `grid` on a validation split of the
/// *training* data: each candidate trains on a class-stratified 80%
/// ([`VALIDATION_FRAC`](crate::train::VALIDATION_FRAC) held out, split by
/// `cfg.seed`), and the one with the highest pairwise accuracy of its
/// predicted returns on the held-out ratings wins (the first of equals). The
/// test set is never read. Returns (the value, its validation accuracy).
///
/// ```
/// use r4_train::experiment::choose;
/// use r4_train::train::{Knob, TrainConfig};
/// let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
/// let cfg = TrainConfig { steps: 20, hidden: vec![8], ensemble: 1, ..TrainConfig::paper() };
/// let (l2, acc) = choose(&cfg, &ds, Knob::L2, &[0.0, 1e-3]).unwrap();
/// assert!(l2 == 0.0 || l2 == 1e-3);
/// assert!((0.0..=1.0).contains(&acc));
/// ```
pub fn choose(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    knob: Knob,
    grid: &[f64],
) -> Result<(f64, f64), ExperimentError> {
    let scores = one_split_scores(cfg, train_ds, knob, grid, &mut |_, _| {})?;
    best_of(&scores).ok_or(ExperimentError::EmptyGrid)
}

/// The scores of `grid` on the one split `cfg.seed` makes of `train_ds`
/// ([`validation_scores`] with one split), `each(value, accuracy)` called as
/// each candidate is scored.
fn one_split_scores(
    cfg: &TrainConfig,
    train_ds: &Dataset,
    knob: Knob,
    grid: &[f64],
    each: &mut dyn FnMut(f64, f64),
) -> Result<Vec<(f64, f64)>, ExperimentError> {
    Ok(validation_scores(
        cfg,
        train_ds,
        knob,
        grid,
        NonZeroUsize::MIN,
        &|_, _, _| {},
        &mut |_, v, a| each(v, a),
        &AtomicBool::new(false),
    )?)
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

/// The runs that share a per-task choice: (task, swept value, method).
fn pool_key(j: &Job) -> (usize, u64, usize) {
    (j.task, j.x.to_bits(), j.method)
}

/// What a per-task choice gives every seed of a (task, x, method): the
/// value of the method's setting and, for a `-joint` method, the output
/// activation chosen with it.
type Choice = (f64, Option<OutputActivation>);

/// The setting each per-task tuned method ([`Method::per_task`]) trains
/// with, by [`pool_key`]: every seed's run scores the grid (once per output
/// activation of a `-joint` method, [`Method::outputs`]) on its own
/// validation split (the seeds in parallel), and the best mean accuracy over
/// the seeds wins (the first of equals: the earlier output, then the earlier
/// value). Each scored candidate and each choice is reported as it happens.
fn per_task_choices(
    tasks: &[Task],
    methods: &[Method],
    jobs: &[Job],
    threads: usize,
    data: &(dyn Fn(&Job) -> Result<Dataset, ExperimentError> + Sync),
    report: Report<'_>,
) -> Result<BTreeMap<(usize, u64, usize), Choice>, ExperimentError> {
    let pooled: Vec<(&Job, Knob, &[f64])> = jobs
        .iter()
        .filter_map(|j| {
            let m = &methods[j.method];
            match m.chooses() {
                Some((knob, grid)) if m.per_task => Some((j, knob, grid)),
                _ => None,
            }
        })
        .collect();
    let total: usize = pooled
        .iter()
        .map(|(j, _, g)| g.len() * methods[j.method].output_candidates().len())
        .sum();
    let done = AtomicUsize::new(0);
    let scores = crate::par::map(pooled.len(), threads, |k| {
        let (j, knob, grid) = pooled[k];
        let m = &methods[j.method];
        let cfg = TrainConfig {
            seed: j.seed,
            threads: 1,
            ..m.cfg().clone()
        };
        score_outputs(
            m,
            &cfg,
            &data(j)?,
            knob,
            grid,
            &mut |output, value, accuracy| {
                report(Event::Search {
                    done: done.fetch_add(1, Ordering::Relaxed) + 1,
                    total,
                    task: &tasks[j.task].name,
                    method: &m.name,
                    x: j.x,
                    seed: j.seed,
                    knob,
                    value,
                    output,
                    accuracy,
                })
            },
        )
    });
    // Summed in seed order, then divided by the seeds: the arithmetic of
    // `validation_scores_with_stop` over as many splits, so `r4 train
    // --l2-splits` makes the same choice for the same seeds.
    // Per key: each output's candidates (value, summed accuracy), and the
    // seeds summed.
    type Sums = (Vec<OutputScores>, usize);
    let mut sums: BTreeMap<(usize, u64, usize), Sums> = BTreeMap::new();
    for ((j, _, _), s) in pooled.iter().zip(scores) {
        let s = s?;
        let (sum, n) = sums.entry(pool_key(j)).or_insert_with(|| {
            let zero = |(o, sc): &OutputScores| (*o, sc.iter().map(|&(v, _)| (v, 0.0)).collect());
            (s.iter().map(zero).collect(), 0)
        });
        for ((_, acc), (_, sc)) in sum.iter_mut().zip(&s) {
            for (a, (_, b)) in acc.iter_mut().zip(sc) {
                a.1 += b;
            }
        }
        *n += 1;
    }
    sums.into_iter()
        .map(|((task, x, method), (sum, n))| {
            let knob = methods[method].chooses().map_or(Knob::L2, |t| t.0);
            let mean: Vec<OutputScores> = sum
                .into_iter()
                .map(|(o, sc)| (o, sc.into_iter().map(|(v, a)| (v, a / n as f64)).collect()))
                .collect();
            let (row, value, accuracy) = best_pair(&mean).ok_or(ExperimentError::EmptyGrid)?;
            let output = mean[row].0;
            report(Event::Chosen {
                task: &tasks[task].name,
                method: &methods[method].name,
                x: f64::from_bits(x),
                knob,
                value,
                output,
                accuracy,
                splits: n,
            });
            Ok(((task, x, method), (value, output)))
        })
        .collect()
}

/// `m`'s validation scores of `grid` on `cfg`'s split of `ds`, once per
/// output candidate ([`Method::outputs`]) in order, so that a search CSV lists
/// each seed's candidates in the order ties are broken; `each` gets every
/// (output, value, accuracy) as it is scored.
fn score_outputs(
    m: &Method,
    cfg: &TrainConfig,
    ds: &Dataset,
    knob: Knob,
    grid: &[f64],
    each: &mut dyn FnMut(Option<OutputActivation>, f64, f64),
) -> Result<Vec<OutputScores>, ExperimentError> {
    m.output_candidates()
        .into_iter()
        .map(|output| {
            let scfg = m.search_cfg(&with_output(cfg, output));
            let scores = one_split_scores(&scfg, ds, knob, grid, &mut |v, a| each(output, v, a))?;
            Ok((output, scores))
        })
        .collect()
}

/// Runs `jobs` on `threads` workers (0: all cores), each run on one thread;
/// `data(job)` gives its training set. Rows come back in job order.
fn run_jobs(
    experiment: &str,
    tasks: &[Task],
    methods: &[Method],
    jobs: Vec<Job>,
    threads: usize,
    data: &(dyn Fn(&Job) -> Result<Dataset, ExperimentError> + Sync),
    report: Report<'_>,
) -> Result<Vec<Row>, ExperimentError> {
    let total = jobs.len();
    for m in methods {
        m.check_outputs()?;
    }
    let per_task = per_task_choices(tasks, methods, &jobs, threads, data, report)?;
    let done = AtomicUsize::new(0);
    crate::par::map(total, threads, |i| {
        let j = &jobs[i];
        let m = &methods[j.method];
        let mut cfg = TrainConfig {
            seed: j.seed,
            threads: 1,
            ..m.cfg().clone()
        };
        let ds = data(j)?;
        let start = Instant::now();
        let cpu_start = thread_cpu_seconds();
        let (chosen, output) = match m.chooses() {
            Some((knob, _)) if m.per_task => {
                let (v, output) = per_task[&pool_key(j)];
                cfg = with_output(&knob.set(&cfg, v), output);
                (Some((knob, v)), output)
            }
            Some((knob, grid)) => {
                // A per-run search: its scores are reported too, counted
                // within this run's candidates.
                let total = grid.len() * m.output_candidates().len();
                let mut k = 0;
                let rows =
                    score_outputs(m, &cfg, &ds, knob, grid, &mut |output, value, accuracy| {
                        k += 1;
                        report(Event::Search {
                            done: k,
                            total,
                            task: &tasks[j.task].name,
                            method: &m.name,
                            x: j.x,
                            seed: j.seed,
                            knob,
                            value,
                            output,
                            accuracy,
                        });
                    })?;
                let (row, v, _) = best_pair(&rows).ok_or(ExperimentError::EmptyGrid)?;
                let output = rows[row].0;
                cfg = with_output(&knob.set(&cfg, v), output);
                (Some((knob, v)), output)
            }
            None => (None, None),
        };
        let (tac, train_seconds) = run_one(&cfg, &ds, &tasks[j.task].test)?;
        let seconds = if chosen.is_some() {
            start.elapsed().as_secs_f64()
        } else {
            train_seconds
        };
        let cpu_seconds = cpu_start
            .zip(thread_cpu_seconds())
            .map(|(a, b)| (b - a).max(0.0));
        let row = Row {
            experiment: experiment.into(),
            task: tasks[j.task].name.clone(),
            method: m.name.clone(),
            x: j.x,
            seed: j.seed,
            tac,
            eps: chosen.and_then(|(k, v)| (k == Knob::Eps).then_some(v)),
            l2: chosen.and_then(|(k, v)| (k == Knob::L2).then_some(v)),
            output,
            seconds,
            cpu_seconds,
        };
        report(Event::Run {
            done: done.fetch_add(1, Ordering::Relaxed) + 1,
            total,
            row: &row,
        });
        Ok(row)
    })
    .into_iter()
    .collect()
}

/// The label-noise sweep.
/// `report` gets each [`Event`] as it happens; rows come back in job order.
pub fn noise(
    tasks: &[Task],
    methods: &[Method],
    model: NoiseModel,
    etas: &[f64],
    seeds: &[u64],
    threads: usize,
    report: Report<'_>,
) -> Result<Vec<Row>, ExperimentError> {
    let jobs = grid(tasks.len(), etas, methods.len(), seeds);
    run_jobs(
        "noise",
        tasks,
        methods,
        jobs,
        threads,
        &|j| Ok(model.apply(&tasks[j.task].train, j.x, j.seed)),
        report,
    )
}

/// The number-of-classes sweep.
/// `report` gets each [`Event`] as it happens; rows come back in job order.
pub fn classes(
    tasks: &[Task],
    methods: &[Method],
    ns: &[usize],
    seeds: &[u64],
    threads: usize,
    report: Report<'_>,
) -> Result<Vec<Row>, ExperimentError> {
    let xs: Vec<f64> = ns.iter().map(|&n| n as f64).collect();
    let jobs = grid(tasks.len(), &xs, methods.len(), seeds);
    run_jobs(
        "classes",
        tasks,
        methods,
        jobs,
        threads,
        &|j| rerate(&tasks[j.task].train, j.x as usize),
        report,
    )
}

/// Every method on every task over seeds.
/// `report` gets each [`Event`] as it happens; rows come back in job order.
pub fn baselines(
    tasks: &[Task],
    methods: &[Method],
    seeds: &[u64],
    threads: usize,
    report: Report<'_>,
) -> Result<Vec<Row>, ExperimentError> {
    let jobs = grid(tasks.len(), &[0.0], methods.len(), seeds);
    run_jobs(
        "baselines",
        tasks,
        methods,
        jobs,
        threads,
        &|j| Ok(tasks[j.task].train.clone()),
        report,
    )
}
