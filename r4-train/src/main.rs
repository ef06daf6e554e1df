//! The `r4` command line: train, evaluate, inspect and relabel with R4 reward
//! models, generate built-in data, and run the demo.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use r4_infer::{OwnedModel, SoftRankKind};
use r4_train::data::Dataset;
use r4_train::train::{Metrics, TrainConfig, Trained, stratified_split, train};
use r4_train::{arm, eval, npy, plot};

mod cmd_certify;
mod cmd_experiment;

#[derive(Parser)]
#[command(
    name = "r4",
    version,
    about = "Learn reward models from ordinal ratings of trajectories (R4)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train a reward model from rated trajectories.
    Train(TrainArgs),
    /// Evaluate a model on rated trajectories (metrics and a picture).
    Eval(EvalArgs),
    /// Can a linear reward respect the ratings? The LP certificate: a
    /// separating w with its margin, or the ratings that contradict each
    /// other; with --model, whether a linear model is inside the feasible set.
    Certify(cmd_certify::CertifyArgs),
    /// The paper's claims: label noise, number of classes, baselines (CSV + SVG).
    Experiment(cmd_experiment::ExperimentArgs),
    /// Show a model file's spec, sizes and training settings.
    Inspect {
        /// The model file.
        model: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write per-step rewards of every trajectory as float32 .npy [N, H].
    Relabel {
        /// The model file.
        #[arg(long)]
        model: PathBuf,
        /// Trajectories (.npz or .csv).
        #[arg(long)]
        data: PathBuf,
        /// Output .npy.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (0: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// The main job on built-in data: generate, train, evaluate, export, reload.
    Demo {
        /// Folder for the data, model, picture and report.
        #[arg(long, default_value = "r4-demo")]
        out: PathBuf,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Training steps.
        #[arg(long, default_value_t = 1500)]
        steps: usize,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Generate rated rollouts of a built-in environment as .npz.
    Gen {
        /// Environment.
        #[arg(long, value_enum, default_value_t = Env::Reacher)]
        env: Env,
        /// Number of rollouts.
        #[arg(long, default_value_t = 400)]
        n: usize,
        /// Rating classes (equally filled, by return quantiles).
        #[arg(long, default_value_t = 4)]
        classes: usize,
        /// Seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output .npz.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Env {
    /// Planar two-link reaching arm (like MuJoCo Reacher).
    Reacher,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum LossArg {
    /// R4: ranking MSE over soft ranks.
    Rmse,
    /// Rating-based RL (White et al. 2024), k = 30.
    Rbrl,
    /// Bradley–Terry on preferences derived from the ratings.
    Bt,
}

impl LossArg {
    fn loss(self) -> r4_train::train::Loss {
        match self {
            Self::Rmse => r4_train::train::Loss::Rmse,
            Self::Rbrl => r4_train::train::Loss::Rbrl,
            Self::Bt => r4_train::train::Loss::BradleyTerry,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum SoftRank {
    /// Permutahedron projection, L2 (the paper's).
    PavL2,
    /// Permutahedron projection, KL.
    PavKl,
    /// Entropic optimal transport.
    Sinkhorn,
}

#[derive(Args)]
struct TrainArgs {
    /// Training trajectories (.npz or .csv).
    #[arg(long)]
    data: PathBuf,
    /// Test trajectories: evaluated and reported, never used for selection.
    #[arg(long)]
    test: Option<PathBuf>,
    /// Output model file.
    #[arg(long)]
    out: PathBuf,
    /// JSON report of the run [default: OUT with extension .report.json].
    #[arg(long)]
    report: Option<PathBuf>,
    /// Loss: R4's rMSE, or the RbRL or Bradley–Terry baseline.
    #[arg(long, value_enum, default_value = "rmse")]
    loss: LossArg,
    /// Optimiser steps (per ensemble member).
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Groups per step.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 3e-4)]
    lr: f32,
    /// Hidden widths, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "100,100")]
    hidden: Vec<usize>,
    /// Linear reward (no hidden layer): the certificate's model class.
    #[arg(long)]
    linear: bool,
    /// L2 penalty λ on all parameters.
    #[arg(long, default_value_t = 0.0)]
    l2: f32,
    /// Soft-rank operator.
    #[arg(long, value_enum, default_value_t = SoftRank::PavL2)]
    soft_rank: SoftRank,
    /// Soft-rank strength ε [default: 1 for PAV (in return units), 0.01 for
    /// Sinkhorn (on its squashed [0, 1] scale)].
    #[arg(long)]
    eps: Option<f64>,
    /// Z-score each group's returns before ranking (scale-free loss).
    #[arg(long)]
    zscore: bool,
    /// Trajectories per class in each group (targets are mid-ranks).
    #[arg(long, default_value_t = 1)]
    per_class: usize,
    /// Discount of predicted returns.
    #[arg(long, default_value_t = 1.0)]
    gamma: f64,
    /// Reward of the state only.
    #[arg(long)]
    state_only: bool,
    /// Do not normalise inputs.
    #[arg(long)]
    no_normalize: bool,
    /// Ensemble members, trained in parallel; the reward is their mean, the
    /// std their disagreement. Use 1 for the paper's single network.
    #[arg(long, default_value_t = 4)]
    ensemble: usize,
    /// Train each member on a class-stratified bootstrap resample (bagging).
    #[arg(long)]
    bootstrap: bool,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0: all cores). Results are bit-identical for a given count.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Hold out this fraction of --data (stratified) to keep the best checkpoint.
    #[arg(long, default_value_t = 0.0)]
    val_frac: f64,
    /// Evaluate every this many steps.
    #[arg(long, default_value_t = 100)]
    eval_every: usize,
    /// Stop after this many evaluations without improvement (needs --val-frac).
    #[arg(long)]
    patience: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct EvalArgs {
    /// The model file.
    #[arg(long)]
    model: PathBuf,
    /// Trajectories (.npz or .csv).
    #[arg(long)]
    data: PathBuf,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Picture [default: MODEL with extension .eval.svg].
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

type Res<T> = Result<T, String>;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Train(a) => cmd_train(a),
        Command::Eval(a) => cmd_eval(a),
        Command::Certify(a) => cmd_certify::cmd_certify(a),
        Command::Experiment(a) => cmd_experiment::cmd_experiment(a),
        Command::Inspect { model, json } => cmd_inspect(&model, json),
        Command::Relabel {
            model,
            data,
            out,
            threads,
        } => cmd_relabel(&model, &data, &out, threads),
        Command::Demo {
            out,
            seed,
            steps,
            quiet,
        } => cmd_demo(&out, seed, steps, quiet),
        Command::Gen {
            env: Env::Reacher,
            n,
            classes,
            seed,
            out,
        } => cmd_gen(n, classes, seed, &out),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("r4: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn load_data(p: &Path) -> Res<Dataset> {
    Dataset::load(p).map_err(|e| e.to_string())
}

fn load_model(p: &Path) -> Res<OwnedModel> {
    r4_infer::load(p).map_err(|e| e.to_string())
}

fn config(a: &TrainArgs) -> TrainConfig {
    TrainConfig {
        loss: a.loss.loss(),
        steps: a.steps,
        batch: a.batch,
        lr: a.lr,
        hidden: if a.linear {
            Vec::new()
        } else {
            a.hidden.clone()
        },
        l2: a.l2,
        soft_rank: match a.soft_rank {
            SoftRank::PavL2 => SoftRankKind::PavL2,
            SoftRank::PavKl => SoftRankKind::PavKl,
            SoftRank::Sinkhorn => SoftRankKind::Sinkhorn,
        },
        eps: a.eps.unwrap_or(if a.soft_rank == SoftRank::Sinkhorn {
            r4_train::train::SINKHORN_EPS
        } else {
            1.0
        }),
        zscore: a.zscore,
        per_class: a.per_class,
        gamma: a.gamma,
        state_only: a.state_only,
        normalize: !a.no_normalize,
        ensemble: a.ensemble,
        bootstrap: a.bootstrap,
        seed: a.seed,
        threads: a.threads,
        val_frac: a.val_frac,
        eval_every: a.eval_every,
        patience: a.patience,
    }
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} steps {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb
}

fn run_training(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
    quiet: bool,
) -> Res<Trained> {
    let pb = progress_bar((cfg.steps * cfg.ensemble) as u64, quiet);
    let cb = |_m: usize, _s: usize, msg: &str| {
        pb.inc(1);
        if !msg.is_empty() {
            pb.set_message(msg.to_string());
        }
    };
    let t = train(cfg, data, test, &cb).map_err(|e| e.to_string());
    pb.finish_and_clear();
    t
}

fn fmt_metrics(m: &Metrics) -> String {
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.4}"));
    format!(
        "pairwise accuracy {}, tau-b vs true return {}",
        f(m.pairwise_accuracy),
        f(m.tau_b)
    )
}

fn with_ext(p: &Path, ext: &str) -> PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(ext);
    PathBuf::from(s)
}

fn cmd_train(a: TrainArgs) -> Res<()> {
    let cfg = config(&a);
    let data = load_data(&a.data)?;
    let test = a.test.as_deref().map(load_data).transpose()?;
    if !a.quiet {
        eprintln!(
            "r4: {} trajectories ({} steps, {} classes: {:?}) from {}",
            data.len(),
            data.total_steps(),
            data.num_classes,
            data.class_counts(),
            a.data.display()
        );
    }
    let trained = run_training(&cfg, &data, test.as_ref(), a.quiet)?;
    r4_infer::save(&a.out, &trained.parts()).map_err(|e| e.to_string())?;
    let model = load_model(&a.out)?;
    let m = model.model();
    let train_metrics = eval::evaluate(&m, &data, cfg.threads)?.0;
    let test_metrics = test
        .as_ref()
        .map(|t| eval::evaluate(&m, t, cfg.threads))
        .transpose()?
        .map(|x| x.0);
    let size = std::fs::metadata(&a.out).map(|m| m.len()).unwrap_or(0);
    println!(
        "trained {} member(s) × {} steps in {:.1} s ({:.2} ms/step, {} threads); kept step(s) {:?}",
        cfg.ensemble,
        cfg.steps,
        trained.seconds,
        trained.seconds_per_step * 1e3,
        trained.threads,
        trained.best_step
    );
    println!("train: {}", fmt_metrics(&train_metrics));
    if let Some(t) = &test_metrics {
        println!("test:  {}", fmt_metrics(t));
    }
    println!(
        "wrote {} ({size} bytes, output scale {:.4})",
        a.out.display(),
        trained.spec.output_scale
    );
    let report_path = a
        .report
        .clone()
        .unwrap_or_else(|| with_ext(&a.out, ".report.json"));
    let report = serde_json::json!({
        "data": a.data,
        "test": a.test,
        "model": a.out,
        "model_bytes": size,
        "output_scale": trained.spec.output_scale,
        "train": trained,
        "final": { "train": train_metrics, "test": test_metrics },
    });
    let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    r4_infer::write_atomic(&report_path, |f| {
        std::io::Write::write_all(f, text.as_bytes())
    })
    .map_err(|e| format!("cannot write {}: {e}", report_path.display()))?;
    if !a.quiet {
        eprintln!("r4: report in {}", report_path.display());
    }
    Ok(())
}

fn cmd_eval(a: EvalArgs) -> Res<()> {
    let model = load_model(&a.model)?;
    let data = load_data(&a.data)?;
    let (metrics, pred) = eval::evaluate(&model.model(), &data, a.threads)?;
    let plot_path = a
        .plot
        .clone()
        .unwrap_or_else(|| with_ext(&a.model, ".eval.svg"));
    plot::write_svg(
        &plot_path,
        &data,
        &pred,
        &format!("{} on {}", a.model.display(), a.data.display()),
    )?;
    if a.json {
        let j = serde_json::json!({
            "model": a.model, "data": a.data, "trajectories": data.len(),
            "pairwise_accuracy": metrics.pairwise_accuracy, "tau_b": metrics.tau_b,
            "plot": plot_path,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&j).map_err(|e| e.to_string())?
        );
    } else {
        println!("{} trajectories: {}", data.len(), fmt_metrics(&metrics));
        println!("picture: {}", plot_path.display());
    }
    Ok(())
}

fn cmd_inspect(path: &Path, json: bool) -> Res<()> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let r = r4_infer::decode(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let s = r.spec();
    let shape = r.shape();
    let widths: Vec<String> = std::iter::once(shape.inputs())
        .chain(shape.hidden().iter().copied())
        .chain(std::iter::once(1))
        .map(|w| w.to_string())
        .collect();
    if json {
        let j = serde_json::json!({
            "file": path, "bytes": bytes.len(), "format_version": r4_infer::FORMAT_VERSION,
            "obs_dim": s.obs_dim, "act_dim": s.act_dim, "uses_action": s.uses_action,
            "layers": widths, "parameters_per_member": shape.param_count(), "members": s.members,
            "activation": format!("{:?}", s.activation), "gamma": s.gamma, "num_classes": s.num_classes,
            "output_scale": s.output_scale, "output_shift": s.output_shift,
            "soft_rank": { "kind": format!("{:?}", s.soft_rank.kind), "eps": s.soft_rank.eps, "zscore": s.soft_rank.zscore },
            "train": { "steps": s.train.steps, "batch": s.train.batch, "lr": s.train.lr, "l2": s.train.l2, "seed": s.train.seed, "trajectories": s.train.trajectories },
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&j).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!(
        "{}: r4 model, format version {}, {} bytes",
        path.display(),
        r4_infer::FORMAT_VERSION,
        bytes.len()
    );
    println!(
        "  input       {} obs{}",
        s.obs_dim,
        if s.uses_action {
            format!(" + {} act", s.act_dim)
        } else {
            " (state only)".into()
        }
    );
    println!(
        "  network     {} ({:?}), {} parameters per member",
        widths.join("-"),
        s.activation,
        shape.param_count()
    );
    println!("  ensemble    {} member(s)", s.members);
    println!(
        "  output      scale {}, shift {}",
        s.output_scale, s.output_shift
    );
    println!(
        "  returns     gamma {}, {} rating classes",
        s.gamma, s.num_classes
    );
    println!(
        "  soft rank   {:?}, eps {}, z-scored groups: {}",
        s.soft_rank.kind, s.soft_rank.eps, s.soft_rank.zscore
    );
    println!(
        "  training    {} steps, batch {}, lr {}, l2 {}, seed {}, {} trajectories",
        s.train.steps, s.train.batch, s.train.lr, s.train.l2, s.train.seed, s.train.trajectories
    );
    Ok(())
}

fn cmd_relabel(model: &Path, data: &Path, out: &Path, threads: usize) -> Res<()> {
    let model = load_model(model)?;
    let ds = load_data(data)?;
    let r = eval::relabel(&model.model(), &ds, threads)?;
    npy::write_npy_f32(out, &[ds.len() as u64, ds.horizon.max(1) as u64], &r)
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    println!(
        "wrote {} ({} × {} float32 rewards)",
        out.display(),
        ds.len(),
        ds.horizon.max(1)
    );
    Ok(())
}

fn cmd_gen(n: usize, classes: usize, seed: u64, out: &Path) -> Res<()> {
    if n < classes || classes < 2 {
        return Err(format!(
            "need at least 2 classes and one rollout per class (n {n}, classes {classes})"
        ));
    }
    let (ds, th) = arm::generate(n, classes, seed);
    npy::write_dataset_npz(out, &ds, &th)
        .map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    println!(
        "wrote {} ({n} rollouts of {} steps, {classes} classes, thresholds {th:.3?})",
        out.display(),
        arm::HORIZON
    );
    Ok(())
}

fn cmd_demo(dir: &Path, seed: u64, steps: usize, quiet: bool) -> Res<()> {
    let t0 = std::time::Instant::now();
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    println!("r4 demo: learning a reward for a two-link reaching arm from 4-level ratings\n");
    // 1. data
    let (all, th) = arm::generate(400, 4, seed);
    let (train_idx, test_idx) = stratified_split(&all, 0.25, seed);
    let (train_ds, test_ds) = (all.subset(&train_idx), all.subset(&test_idx));
    let (train_path, test_path) = (dir.join("train.npz"), dir.join("test.npz"));
    npy::write_dataset_npz(&train_path, &train_ds, &th).map_err(|e| e.to_string())?;
    npy::write_dataset_npz(&test_path, &test_ds, &th).map_err(|e| e.to_string())?;
    println!(
        "1. data     400 rollouts × {} steps of scripted controllers, rated into 4 classes by return quantiles\n             (thresholds {th:.2?}); {} train / {} test -> {}",
        arm::HORIZON,
        train_ds.len(),
        test_ds.len(),
        dir.display()
    );
    // 2. training
    let cfg = TrainConfig {
        steps,
        seed,
        ..TrainConfig::default()
    };
    let trained = run_training(&cfg, &train_ds, Some(&test_ds), quiet)?;
    println!(
        "2. training R4 (PAV L2 soft rank, eps 1, 64 groups/step, MLP 12-100-100-1, {} members):\n             {} steps each in {:.1} s ({:.2} ms/step, {} threads)",
        cfg.ensemble,
        steps,
        trained.seconds,
        trained.seconds_per_step * 1e3,
        trained.threads
    );
    // 3. export and re-load through the no_std path
    let model_path = dir.join("model.r4");
    r4_infer::save(&model_path, &trained.parts()).map_err(|e| e.to_string())?;
    let bytes = std::fs::read(&model_path).map_err(|e| e.to_string())?;
    let file = r4_infer::decode(&bytes).map_err(|e| e.to_string())?;
    let mut storage = vec![0.0f32; file.float_count()];
    let model = file.load_into(&mut storage).map_err(|e| e.to_string())?;
    type Reacher = r4_core::Mlp<12, 100, 2, { r4_core::param_count(12, 100, 2) }>;
    let members = trained.spec.members as usize;
    let fixed: Vec<Box<Reacher>> = (0..members)
        .map(|k| file.to_fixed(k).map(Box::new))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let mut identical = 0usize;
    let mut max_batched_diff = 0.0f32;
    let shape = trained.shape();
    let x = r4_train::train::inputs(&test_ds, false, &trained.input_mean, &trained.input_inv_std);
    let mut batched = vec![0.0f32; test_ds.total_steps()];
    let mut one = vec![0.0f32; test_ds.total_steps()];
    let p = shape.param_count();
    for k in 0..members {
        let params = &trained.params[k * p..(k + 1) * p];
        r4_train::net::predict(&shape, params, &x, test_ds.total_steps(), &mut one);
        for (b, o) in batched.iter_mut().zip(&one) {
            *b += o / members as f32;
        }
    }
    for (t, &b) in batched.iter().enumerate() {
        let (o, a) = (
            &test_ds.obs[t * 10..(t + 1) * 10],
            &test_ds.act[t * 2..(t + 1) * 2],
        );
        let r = model.reward(o, a).map_err(|e| e.to_string())?;
        let mut xin = [0.0f32; 12];
        xin[..10].copy_from_slice(o);
        xin[10..].copy_from_slice(a);
        // The ensemble mean, summed in member order as r4-infer does.
        let sum: f32 = fixed.iter().map(|m| m.forward(&xin)).sum();
        let mean = if members == 1 {
            sum
        } else {
            sum / members as f32
        };
        if mean.to_bits() == r.to_bits() {
            identical += 1;
        }
        let scaled = b * trained.spec.output_scale;
        max_batched_diff = max_batched_diff.max((scaled - r).abs() / r.abs().max(1.0));
    }
    if identical != test_ds.total_steps() {
        return Err(format!(
            "re-loaded fixed-size and runtime-shaped models disagree on {} of {} steps",
            test_ds.total_steps() - identical,
            test_ds.total_steps()
        ));
    }
    println!(
        "3. export   {} ({} bytes); re-loaded through the no_std path: fixed-size and runtime-shaped\n             models agree bit for bit on all {} test steps (trainer's batched pass within {:.1e})",
        model_path.display(),
        bytes.len(),
        test_ds.total_steps(),
        max_batched_diff
    );
    // 4. evaluation through the deployment path
    let (m_test, pred) = eval::evaluate(&model, &test_ds, 0)?;
    let (m_train, _) = eval::evaluate(&model, &train_ds, 0)?;
    let plot_path = dir.join("eval.svg");
    plot::write_svg(&plot_path, &test_ds, &pred, "r4 demo: held-out rollouts")?;
    println!("4. eval     train: {}", fmt_metrics(&m_train));
    println!("             test:  {}", fmt_metrics(&m_test));
    println!("             picture: {}", plot_path.display());
    let report = serde_json::json!({
        "seed": seed, "steps": steps, "train_trajectories": train_ds.len(), "test_trajectories": test_ds.len(),
        "thresholds": th, "seconds_total": t0.elapsed().as_secs_f64(), "training": trained,
        "train": m_train, "test": m_test, "model": model_path, "model_bytes": bytes.len(),
        "bit_identical_steps": identical, "max_rel_diff_batched_trainer": max_batched_diff,
    });
    let report_path = dir.join("report.json");
    let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::write(&report_path, text).map_err(|e| e.to_string())?;
    println!(
        "\ndone in {:.1} s. report: {}. Next: `r4 eval --model {} --data {}`",
        t0.elapsed().as_secs_f64(),
        report_path.display(),
        model_path.display(),
        test_path.display()
    );
    Ok(())
}
