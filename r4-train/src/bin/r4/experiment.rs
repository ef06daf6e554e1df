//! `r4 experiment`: the paper's claims, each in one command.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use clap::{Args, ValueEnum};
use r4_infer::{OutputActivation, SoftRankKind};
use r4_train::experiment::{self, Event, Method, Task, summarize, write_csv, write_summary_csv};
use r4_train::plot;

use crate::common::named;
use r4_train::train::{Knob, Loss, SINKHORN_ZSCORE_EPS, TrainConfig};

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
pub enum Which {
    /// TAC of R4 and RbRL against the fraction of ratings moved to a neighbouring class.
    Noise,
    /// TAC of R4 and RbRL against the number of rating classes (re-rated from the same returns).
    Classes,
    /// R4 (PAV, mini network, Sinkhorn, the authors' OT) against RbRL and Bradley–Terry.
    Baselines,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum NoiseArg {
    /// ⌊η N⌋ label swaps between neighbouring classes (class sizes kept).
    Swap,
    /// round(η N) ratings moved to a neighbouring class.
    Move,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct ExperimentArgs {
    /// Which experiment.
    #[arg(value_enum)]
    which: Which,
    /// A folder of NAME_train.npz / NAME_test.npz pairs (with true returns), e.g. the MuJoCo data.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Leave out the built-in arm task.
    #[arg(long)]
    no_arm: bool,
    /// Training rollouts of the arm task (test: 3/4 as many).
    #[arg(long, default_value_t = 400)]
    arm_trajectories: usize,
    /// Seeds per point [default: 3 for noise and classes, 5 for baselines].
    #[arg(long)]
    seeds: Option<usize>,
    /// The first seed: runs use seeds FIRST .. FIRST + seeds, so a long
    /// comparison can be run in parts whose rows match one whole run's
    /// (except for `-l2-pooled` methods, whose choice pools the seeds run).
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Optimiser steps per run.
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Groups per step.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Swept values [default: η 0,0.1,0.3,0.5,0.8; n 2,3,4,6,8].
    #[arg(long, value_delimiter = ',')]
    values: Option<Vec<f64>>,
    /// Output folder (CSV of runs, CSV summary, SVG).
    #[arg(long, default_value = "r4-experiments")]
    out: PathBuf,
    /// Ensemble members of every method's model (the same for all, so
    /// ensembles are compared with ensembles).
    #[arg(long, default_value_t = 1)]
    ensemble: usize,
    /// Ensemble members of each validation training of a tuned method
    /// (`-tuned`, `-l2-tuned`, `-l2-pooled`) [default: --ensemble]: with
    /// `--ensemble 4 --search-members 1` the setting is chosen on single
    /// models, a quarter of the search's cost, then trains the 4 members.
    /// `--l2-members`, `r4 train`'s name, is the same option.
    #[arg(long, visible_alias = "l2-members")]
    search_members: Option<usize>,
    /// How label noise is made (noise): swap the labels of pairs of
    /// trajectories in neighbouring classes, as the R4 paper's code does, or
    /// move single ratings to a neighbouring class.
    #[arg(long, value_enum, default_value = "swap")]
    noise_model: NoiseArg,
    /// Runs in parallel (0: all cores); each run uses one thread.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Methods to compare, by name, among r4-pav, r4-mini, r4-sinkhorn,
    /// r4-ot, r4-logistic, r4-bt, r4-scaled, r4-predicted, r4-decay, rbrl,
    /// rbrl-fixed, rbrl-net, bt; an R4 method named with `-tuned`
    /// (`r4-ot-tuned`) chooses its ε per run on a validation split of the
    /// training data, and any method named with `-l2-tuned`
    /// (`r4-pav-l2-tuned`) its L2 penalty from `--l2-grid`; with `-l2-pooled`
    /// (`r4-pav-l2-pooled`) one penalty per task, on the validation accuracy
    /// averaged over every seed's split, for all its seeds; with `-joint`
    /// (`r4-bt-joint`) the same, with the output activation chosen together
    /// with λ from --output-choose, the choice `r4 train` makes by default
    /// [default: r4-pav,rbrl for noise and classes, all untuned but rbrl-net
    /// for baselines (White et al.'s network costs about 30 times a run of
    /// the others: name it to run it)].
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<String>>,
    /// A fixed L2 penalty λ for every method (not a `-l2-tuned` one); the
    /// methods' names gain `-l2=λ`, so their rows stay apart from λ = 0 runs.
    #[arg(long, default_value_t = 0.0)]
    l2: f64,
    /// The L2 penalties a `-l2-tuned`, `-l2-pooled` or `-joint` method
    /// chooses from (`r4 train`'s default search: 0.01,0.1).
    /// `--l2-choose`, `r4 train`'s name, is the same option.
    #[arg(long, visible_alias = "l2-choose", value_delimiter = ',', default_values_t = L2_GRID)]
    l2_grid: Vec<f64>,
    /// The output activations a `-joint` method chooses from together with
    /// λ [default: linear,softplus, as `r4 train`]; of equals, the earlier
    /// output and then the earlier λ win.
    #[arg(long, value_parser = named::<OutputActivation>(), value_delimiter = ',')]
    output_choose: Option<Vec<OutputActivation>>,
    /// The output activation of every method's network but RbRL's own
    /// (`rbrl-net`, tanh); other than linear, the methods' names gain it
    /// (`r4-bt-softplus-l2-pooled`).
    #[arg(long, value_parser = named::<OutputActivation>(), default_value_t = OutputActivation::Linear)]
    output_activation: OutputActivation,
    /// No per-run progress lines.
    #[arg(long)]
    quiet: bool,
}

/// How a method is built from the base settings.
type Build = fn(&TrainConfig) -> Method;

/// Every method by name, in table order.
const METHODS: [(&str, Build); 13] = [
    ("r4-pav", Method::r4_pav),
    ("r4-mini", Method::r4_mini),
    ("r4-sinkhorn", Method::r4_sinkhorn),
    ("r4-ot", |b| Method::r4_ot(b, SINKHORN_ZSCORE_EPS)),
    ("r4-logistic", Method::r4_logistic),
    ("r4-bt", Method::r4_bt),
    ("r4-scaled", |b| Method::r4_scaled(b, 0.1)),
    ("r4-predicted", Method::r4_predicted),
    ("r4-decay", Method::r4_decay),
    ("rbrl", Method::rbrl),
    ("rbrl-fixed", Method::rbrl_fixed),
    ("rbrl-net", Method::rbrl_net),
    ("bt", Method::bt),
];

/// The ε candidates of a tuned method: a decade around each soft rank's
/// default, on its own scale (return units for PAV, the standardised scale
/// for Sinkhorn). `None` for losses without a soft rank.
fn eps_grid(cfg: &TrainConfig) -> Option<&'static [f64]> {
    if !cfg.loss.is_rank_loss() {
        return None;
    }
    Some(match cfg.soft_rank {
        SoftRankKind::Sinkhorn => &[0.003, 0.01, 0.03, 0.1],
        SoftRankKind::SinkhornZscore => &[0.03, 0.1, 0.3, 1.0],
        // ε relative to the batch's unit spread
        _ if cfg.loss == Loss::RmseScaled => &[0.03, 0.1, 0.3, 1.0],
        _ => &[0.1, 0.3, 1.0, 3.0],
    })
}

/// The L2 penalties a `-l2-tuned` method chooses from unless `--l2-grid`
/// says otherwise (0, the untuned default, among them).
const L2_GRID: [f64; 4] = [0.0, 1e-3, 1e-2, 1e-1];

/// The methods named (or the defaults), built from `base`.
fn pick(
    base: &TrainConfig,
    names: Option<&[String]>,
    default: &[&str],
    l2_grid: &[f64],
    outputs: &[OutputActivation],
) -> Result<Vec<Method>> {
    let names: Vec<&str> = match names {
        Some(n) => n.iter().map(String::as_str).collect(),
        None => default.to_vec(),
    };
    names
        .into_iter()
        .map(|name| {
            let joint = name.ends_with("-joint");
            let (n, tuned, pooled) = if let Some(n) = name.strip_suffix("-joint") {
                (n, Some(Knob::L2), true)
            } else if let Some(n) = name.strip_suffix("-l2-tuned") {
                (n, Some(Knob::L2), false)
            } else if let Some(n) = name.strip_suffix("-l2-pooled") {
                (n, Some(Knob::L2), true)
            } else if let Some(n) = name.strip_suffix("-tuned") {
                (n, Some(Knob::Eps), false)
            } else {
                (name, None, false)
            };
            let Some(&(_, build)) = METHODS.iter().find(|(m, _)| *m == n) else {
                bail!(
                    "unknown method {name:?}: one of {} (a soft-rank method with -tuned chooses its ε on a validation split, any method with -l2-tuned its L2 penalty, with -l2-pooled one L2 penalty per task, and with -joint one output activation and L2 penalty per task)",
                    METHODS.map(|(m, _)| m).join(", ")
                );
            };
            let mut m = build(base);
            if joint && m.cfg().output_activation != base.output_activation {
                bail!(
                    "{name:?}: {n} has its own output activation ({}), which -joint would replace: name {n} or {n}-l2-pooled",
                    m.cfg().output_activation.name()
                );
            }
            if joint && base.output_activation != OutputActivation::Linear {
                bail!(
                    "{name:?} chooses its own output activation: drop --output-activation, or name {n}-l2-pooled"
                );
            }
            if base.output_activation != OutputActivation::Linear
                && m.cfg().output_activation == base.output_activation
            {
                m.name = format!("{}-{}", m.name, base.output_activation.name());
            }
            if base.l2 != 0.0 {
                if tuned == Some(Knob::L2) {
                    bail!("{name:?} chooses its own L2 penalty: drop --l2, or name {n}");
                }
                // Fixed-penalty runs are named apart from the untuned ones.
                m.name = format!("{}-l2={}", m.name, base.l2);
            }
            match tuned {
                None => Ok(m),
                Some(Knob::L2) if joint => Ok(m.joint(l2_grid, outputs)),
                Some(Knob::L2) if pooled => Ok(m.pooled_l2(l2_grid)),
                Some(Knob::L2) => Ok(m.tuned_l2(l2_grid)),
                Some(Knob::Eps) => match eps_grid(m.cfg()) {
                    Some(grid) => Ok(m.tuned(grid)),
                    None => bail!("{name:?}: {n} has no soft-rank ε to tune"),
                },
                Some(Knob::PairWeight) => {
                    bail!("{name:?}: no experiment method searches the pairwise weight")
                }
            }
        })
        .collect()
}

/// The methods with `--search-members` applied to the tuned ones; refused
/// when none is tuned (the flag would change nothing) or out of range.
fn with_search_members(methods: Vec<Method>, members: Option<usize>) -> Result<Vec<Method>> {
    let Some(k) = members else {
        return Ok(methods);
    };
    if !r4_train::train::valid_search_members(k) {
        bail!(
            "--search-members must be 1 to {}, got {k}",
            r4_infer::MAX_MEMBERS
        );
    }
    if !methods.iter().any(|m| m.chooses().is_some()) {
        bail!(
            "--search-members sets the members of validation trainings, and none of the methods is tuned: name one with -tuned, -l2-tuned, -l2-pooled or -joint"
        );
    }
    Ok(methods
        .into_iter()
        .map(|m| {
            if m.chooses().is_some() {
                m.searched_with(k)
            } else {
                m
            }
        })
        .collect())
}

/// Says what the `-l2-pooled` and `-joint` methods' search costs before it
/// starts: their runs report only once every task's choice is made.
fn announce_pooled(methods: &[Method], runs_per_method: usize, quiet: bool) {
    let trainings: usize = methods
        .iter()
        .filter(|m| m.per_task)
        .map(|m| {
            let grid = m.chooses().map_or(0, |(_, grid)| grid.len());
            grid * m.outputs().len().max(1) * runs_per_method
        })
        .sum();
    if !quiet && trainings > 0 {
        eprintln!(
            "r4: choosing one setting per task for the -l2-pooled and -joint methods first: {trainings} trainings on validation splits first, each reported as it finishes"
        );
    }
}

/// The outputs `-joint` methods choose from: `--output-choose`, or
/// [`r4_train::train::OUTPUT_CHOICES`]; refused when listed twice, or given
/// without a `-joint` method (it would change nothing).
fn joint_outputs(
    choose: Option<&[OutputActivation]>,
    names: Option<&[String]>,
) -> Result<Vec<OutputActivation>> {
    let Some(given) = choose else {
        return Ok(r4_train::train::OUTPUT_CHOICES.to_vec());
    };
    let outputs = given.to_vec();
    if !r4_train::train::valid_outputs(&outputs) {
        bail!("--output-choose lists an output twice: {given:?}");
    }
    if !names.is_some_and(|n| n.iter().any(|m| m.ends_with("-joint"))) {
        bail!(
            "--output-choose sets the outputs -joint methods choose from, and none is named: name one, e.g. r4-bt-joint"
        );
    }
    Ok(outputs)
}

/// Appends `line` to the search CSV at `path`, creating it (with its
/// header, replacing an older one) at the first line; a failure warns once
/// per line and never stops the experiment.
fn append_search(file: &std::sync::Mutex<Option<std::fs::File>>, path: &Path, line: &str) {
    let Ok(mut f) = file.lock() else { return };
    let ok = (|| {
        if f.is_none() {
            let mut new = std::fs::File::create(path)?;
            new.write_all(experiment::SEARCH_CSV_HEADER.as_bytes())?;
            *f = Some(new);
        }
        match f.as_mut() {
            Some(out) => out.write_all(line.as_bytes()).and_then(|()| out.flush()),
            None => Ok(()),
        }
    })();
    if let Err(e) = ok {
        eprintln!("warning: cannot append to {}: {e}", path.display());
    }
}

/// "softplus output, " for a candidate output of a `-joint` search.
fn output_words(output: Option<OutputActivation>) -> String {
    output.map_or(String::new(), |o| format!("{} output, ", o.name()))
}

/// `r4 experiment`.
pub fn run(a: ExperimentArgs) -> Result<()> {
    let mut tasks = Vec::new();
    if !a.no_arm {
        let n = a.arm_trajectories.max(8);
        tasks.push(Task::arm_sized(n, (n * 3 / 4).max(8), 0));
    }
    if let Some(dir) = &a.data {
        tasks.extend(Task::from_dir(dir)?);
    }
    if tasks.is_empty() {
        bail!("no tasks: give --data or drop --no-arm");
    }
    if !r4_train::train::valid_l2_grid(&a.l2_grid) {
        bail!(
            "--l2-grid must list finite penalties >= 0, got {:?}",
            a.l2_grid
        );
    }
    if !(a.l2.is_finite() && a.l2 >= 0.0) {
        bail!("--l2 must be a finite penalty >= 0, got {}", a.l2);
    }
    let outputs = joint_outputs(a.output_choose.as_deref(), a.methods.as_deref())?;
    let base = TrainConfig {
        steps: a.steps,
        batch: a.batch,
        ensemble: a.ensemble,
        l2: a.l2,
        output_activation: a.output_activation,
        ..TrainConfig::paper()
    };
    let count = a
        .seeds
        .unwrap_or(if a.which == Which::Baselines { 5 } else { 3 }) as u64;
    if count == 0 {
        bail!("--seeds must be at least 1");
    }
    let Some(end) = a.first_seed.checked_add(count) else {
        bail!(
            "--first-seed {} with --seeds {count} runs past the largest seed",
            a.first_seed
        );
    };
    let seeds: Vec<u64> = (a.first_seed..end).collect();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let name = match a.which {
        Which::Noise => "noise",
        Which::Classes => "classes",
        Which::Baselines => "baselines",
    };
    // Every finished run is appended (and flushed) here at once, so an
    // interrupted experiment keeps what it has done; the complete CSV, in
    // the order of the runs, replaces it at the end.
    let partial_path = a.out.join(format!("{name}.partial.csv"));
    let mut partial = std::fs::File::create(&partial_path)
        .with_context(|| format!("cannot create {}", partial_path.display()))?;
    partial.write_all(experiment::CSV_HEADER.as_bytes())?;
    let partial = std::sync::Mutex::new(partial);
    let quiet = a.quiet;
    let report = |e: Event<'_>| match e {
        Event::Run {
            done,
            total,
            row: r,
        } => {
            if let Ok(mut f) = partial.lock() {
                let ok = f
                    .write_all(experiment::csv_line(r).as_bytes())
                    .and_then(|()| f.flush());
                if let Err(e) = ok {
                    eprintln!("warning: cannot append to {}: {e}", partial_path.display());
                }
            }
            if !quiet {
                let cpu = r
                    .cpu_seconds
                    .map(|c| format!(", {c:.1} s CPU"))
                    .unwrap_or_default();
                // The setting a search chose, when one did.
                let chosen = match (r.eps, r.l2) {
                    (Some(e), _) => format!(" at ε = {e}"),
                    (None, Some(l)) => format!(" at {}λ = {l}", output_words(r.output)),
                    (None, None) => String::new(),
                };
                eprintln!(
                    "[{done}/{total}] {} {} x={} seed {}: TAC {:.4}{chosen} ({:.1} s{cpu})",
                    r.task, r.method, r.x, r.seed, r.tac, r.seconds
                );
            }
        }
        Event::Search {
            done,
            total,
            task,
            method,
            x,
            seed,
            knob,
            value,
            output,
            accuracy,
        } if !quiet => eprintln!(
            "r4: search [{done}/{total}] {task} {method} x={x} seed {seed}: {}{} = {value}: validation accuracy {accuracy:.4}",
            output_words(output),
            knob.symbol()
        ),
        Event::Chosen {
            task,
            method,
            x,
            knob,
            value,
            output,
            accuracy,
            splits,
        } if !quiet => eprintln!(
            "r4: {task} {method} x={x}: chose {}{} = {value} (mean validation accuracy {accuracy:.4} over {splits} splits)",
            output_words(output),
            knob.symbol()
        ),
        _ => {}
    };
    // Every validation score of a search (per task or per run), a line as
    // it comes (the file is made at the first one): the evidence behind
    // each choice.
    let search_path = a.out.join(format!("{name}_search.csv"));
    let search = std::sync::Mutex::new(None::<std::fs::File>);
    let progress = |e: Event<'_>| {
        if let Some(line) = experiment::search_csv_line(name, &e) {
            append_search(&search, &search_path, &line);
        }
        report(e);
    };
    // The methods named, or `default`, with --search-members applied.
    let methods_for = |default: &[&str]| {
        pick(&base, a.methods.as_deref(), default, &a.l2_grid, &outputs)
            .and_then(|m| with_search_members(m, a.search_members))
    };
    let (x_desc, rows) = match a.which {
        Which::Noise => {
            let etas = a.values.clone().unwrap_or(vec![0.0, 0.1, 0.3, 0.5, 0.8]);
            if etas.iter().any(|e| !(0.0..=1.0).contains(e)) {
                bail!("noise fractions must be in [0, 1]");
            }
            let methods = methods_for(&["r4-pav", "rbrl"])?;
            let model = match a.noise_model {
                NoiseArg::Swap => experiment::NoiseModel::Swap,
                NoiseArg::Move => experiment::NoiseModel::Move,
            };
            announce_pooled(&methods, tasks.len() * etas.len() * seeds.len(), a.quiet);
            let rows =
                experiment::noise(&tasks, &methods, model, &etas, &seeds, a.threads, &progress)?;
            (Some("fraction of ratings moved (η)"), rows)
        }
        Which::Classes => {
            let ns: Vec<usize> = a
                .values
                .clone()
                .unwrap_or(vec![2.0, 3.0, 4.0, 6.0, 8.0])
                .into_iter()
                .map(|v| v as usize)
                .collect();
            let methods = methods_for(&["r4-pav", "rbrl"])?;
            announce_pooled(&methods, tasks.len() * ns.len() * seeds.len(), a.quiet);
            let rows = experiment::classes(&tasks, &methods, &ns, &seeds, a.threads, &progress)?;
            (Some("number of rating classes"), rows)
        }
        Which::Baselines => {
            let all = METHODS.map(|(m, _)| m);
            let default: Vec<&str> = all.into_iter().filter(|&m| m != "rbrl-net").collect();
            let methods = methods_for(&default)?;
            announce_pooled(&methods, tasks.len() * seeds.len(), a.quiet);
            let rows = experiment::baselines(&tasks, &methods, &seeds, a.threads, &progress)?;
            (None, rows)
        }
    };
    let sums = summarize(&rows);
    let csv = a.out.join(format!("{name}.csv"));
    let sum_csv = a.out.join(format!("{name}_summary.csv"));
    let svg = a.out.join(format!("{name}.svg"));
    write_csv(&csv, &rows)?;
    drop(partial);
    std::fs::remove_file(&partial_path)
        .with_context(|| format!("cannot remove {}", partial_path.display()))?;
    write_summary_csv(&sum_csv, &sums)?;
    let title = match a.which {
        Which::Noise => "Label noise: test TAC against η",
        Which::Classes => "Number of classes: test TAC against n",
        Which::Baselines => "R4 against rating and preference baselines",
    };
    plot::write_experiment_svg(&svg, title, x_desc, &sums)?;
    println!("task        method        x      runs  mean TAC  std     min     max");
    for s in &sums {
        println!(
            "{:<10}  {:<12}  {:<5}  {:>4}  {:.4}    {:.4}  {:.4}  {:.4}",
            s.task, s.method, s.x, s.runs, s.mean, s.std, s.min, s.max
        );
    }
    println!(
        "wrote {}, {}, {}",
        csv.display(),
        sum_csv.display(),
        svg.display()
    );
    if search.lock().is_ok_and(|f| f.is_some()) {
        println!("wrote {} (every validation score)", search_path.display());
    }
    Ok(())
}
