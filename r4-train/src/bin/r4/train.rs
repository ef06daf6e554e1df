//! `r4 train`: fit a reward model to rated trajectories.

use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use r4_infer::{Activation, OutputActivation, SoftRankKind};
use r4_train::experiment::{
    DEFAULT_L2_GRID, DEFAULT_L2_MEMBERS, DEFAULT_L2_SPLITS, L2Choice, L2Search, VALIDATION_FRAC,
    choose_l2, score_line, valid_l2_grid, valid_outputs, valid_search_members,
};
use r4_train::train::{
    Loss, TrainConfig, WithinClass, check_training, default_eps, finish, report_json,
};

use crate::common::{InputArgs, check_io, fmt_metrics, run_training, with_ext, write_text};
use crate::progress::StepCount;

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum LossArg {
    /// R4: ranking MSE over soft ranks.
    Rmse,
    /// Rating-based RL as White et al. (2024) wrote it: k = 30, class
    /// boundaries that follow the batch's predictions.
    Rbrl,
    /// The RbRL variant with boundaries fixed at the batch's class shares.
    RbrlFixed,
    /// Bradley–Terry on preferences derived from the ratings.
    Bt,
    /// R4 plus a logistic term on the misordered cross-class pairs of each group.
    RmseLogistic,
    /// R4 plus Bradley–Terry over every cross-class pair of each group.
    RmseBt,
    /// R4 with returns divided by the step's (detached) return std, so ε is relative.
    RmseScaled,
}

impl LossArg {
    fn loss(self) -> r4_train::train::Loss {
        match self {
            Self::Rmse => Loss::Rmse,
            Self::Rbrl => Loss::Rbrl,
            Self::RbrlFixed => Loss::RbrlFixed,
            Self::Bt => Loss::BradleyTerry,
            Self::RmseLogistic => Loss::RmseLogistic,
            Self::RmseBt => Loss::RmseBt,
            Self::RmseScaled => Loss::RmseScaled,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum SoftRank {
    /// Permutahedron projection, L2 (the paper's).
    PavL2,
    /// Permutahedron projection, KL.
    PavKl,
    /// Entropic optimal transport (ott-jax: squashed z-scores).
    Sinkhorn,
    /// Entropic optimal transport from plain z-scores (the R4 authors' rMSE_ot.py).
    SinkhornZscore,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum ActivationArg {
    /// max(x, 0).
    Relu,
    /// x above 0, 0.01 x below (White et al.'s RbRL network).
    LeakyRelu,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
pub(crate) enum OutputArg {
    /// The affine output.
    Linear,
    /// tanh of it (White et al.'s RbRL network).
    Tanh,
    /// softplus of it: a positive per-step reward, so that returns grow with
    /// episode length where steps score alike (a version 3 model file).
    Softplus,
}

impl OutputArg {
    /// The model file's output activation.
    pub(crate) fn spec(self) -> OutputActivation {
        match self {
            Self::Linear => OutputActivation::Linear,
            Self::Tanh => OutputActivation::Tanh,
            Self::Softplus => OutputActivation::Softplus,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum WithinArg {
    /// Every trajectory of a class gets the class's mid-rank (the paper's).
    MidRank,
    /// The class's ranks, in the order of the current predictions.
    Predicted,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct TrainArgs {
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
    /// Loss: R4's rMSE plus Bradley–Terry (the default, which beat the paper's
    /// rMSE and Bradley–Terry on all 8 tasks of docs/experiments.md with λ
    /// chosen as below), the paper's rMSE alone (`rmse`), or a baseline.
    #[arg(long, value_enum, default_value = "rmse-bt")]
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
    /// Decay the learning rate to 0 over the steps on a half cosine.
    #[arg(long)]
    lr_decay: bool,
    /// Hidden widths, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "100,100")]
    hidden: Vec<usize>,
    /// Linear reward (no hidden layer): the certificate's model class.
    #[arg(long, conflicts_with = "hidden")]
    linear: bool,
    /// Activation of the hidden layers. White et al.'s RbRL network is
    /// `--hidden 256,256,256 --activation leaky-relu --output-activation tanh --ensemble 3`.
    #[arg(long, value_enum, default_value_t = ActivationArg::Relu)]
    activation: ActivationArg,
    /// Activation of the output, before the output scale. Without it (and
    /// without --l2), the output is chosen with λ as --output-choose says;
    /// with --l2, or for a --linear reward, it is linear.
    #[arg(long, value_enum)]
    output_activation: Option<OutputArg>,
    /// Choose the output activation jointly with λ from these [default:
    /// linear,softplus]: every output is scored with every λ of the search,
    /// on the same splits; of equals, the earlier output and then the earlier
    /// λ win. It multiplies the search's trainings by the number of outputs.
    /// Softplus makes every per-step reward positive (see docs/experiments.md,
    /// "A positive per-step reward"); `--output-activation linear` keeps the
    /// output linear and halves the search.
    #[arg(long, value_enum, value_delimiter = ',', conflicts_with_all = ["output_activation", "l2"])]
    output_choose: Option<Vec<OutputArg>>,
    /// L2 penalty λ on all parameters, fixed (`--l2 0`: none, the paper's
    /// recipe). Without it λ is chosen as --l2-choose says.
    #[arg(long)]
    l2: Option<f32>,
    /// Choose λ from these penalties [default: 0.01,0.1]: each candidate
    /// trains on a class-stratified 80% of --data and is scored by pairwise
    /// accuracy on the other 20%; the best then trains on all of --data. The
    /// scores go in the report (`l2_choice`). When the data are too small for
    /// a validation split (a class needs 3 or more ratings to give one), the
    /// default search trains with 0.01 and says so; a given list is refused.
    #[arg(long, value_delimiter = ',', conflicts_with = "l2")]
    l2_choose: Option<Vec<f64>>,
    /// Score each λ on this many different splits (split i by seed --seed +
    /// i, trained with that seed) and choose on the mean accuracy, so that one
    /// lucky split weighs less; costs this many times the trainings of one
    /// split [default: 5].
    #[arg(long, conflicts_with = "l2")]
    l2_splits: Option<NonZeroUsize>,
    /// Ensemble members of each validation training [default: 1]: λ is
    /// chosen on single models, a fraction of the search's cost, and the
    /// --ensemble members train with it.
    #[arg(long, conflicts_with = "l2")]
    l2_members: Option<usize>,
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
    /// Trajectories per class in each group.
    #[arg(long, default_value_t = 1)]
    per_class: usize,
    /// Target ranks within a class (with --per-class above 1): the class's
    /// mid-rank for all, or its ranks in the currently predicted order.
    #[arg(long, value_enum, default_value_t = WithinArg::MidRank)]
    within_class: WithinArg,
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
    /// Ratings of the --test trajectories (like --ratings for --data).
    #[arg(long, value_name = "CSV", requires = "test")]
    test_ratings: Option<PathBuf>,
    #[command(flatten)]
    input: InputArgs,
}

fn config(a: &TrainArgs) -> TrainConfig {
    let soft_rank = match a.soft_rank {
        SoftRank::PavL2 => SoftRankKind::PavL2,
        SoftRank::PavKl => SoftRankKind::PavKl,
        SoftRank::Sinkhorn => SoftRankKind::Sinkhorn,
        SoftRank::SinkhornZscore => SoftRankKind::SinkhornZscore,
    };
    TrainConfig {
        loss: a.loss.loss(),
        steps: a.steps,
        batch: a.batch,
        lr: a.lr,
        lr_decay: a.lr_decay,
        hidden: if a.linear {
            Vec::new()
        } else {
            a.hidden.clone()
        },
        activation: match a.activation {
            ActivationArg::Relu => Activation::Relu,
            ActivationArg::LeakyRelu => Activation::LeakyRelu,
        },
        output_activation: a.output_activation.unwrap_or(OutputArg::Linear).spec(),
        l2: a.l2.unwrap_or(0.0),
        soft_rank,
        eps: a.eps.unwrap_or(default_eps(soft_rank)),
        zscore: a.zscore,
        per_class: a.per_class,
        within_class: match a.within_class {
            WithinArg::MidRank => WithinClass::MidRank,
            WithinArg::Predicted => WithinClass::Predicted,
        },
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

/// `r4 train`.
pub fn run(a: TrainArgs) -> Result<()> {
    let cfg = config(&a);
    // Everything that can be refused is refused before any work.
    cfg.validate()?;
    let report_path = a
        .report
        .clone()
        .unwrap_or_else(|| with_ext(&a.out, ".report.json"));
    let mut inputs = vec![("--data", a.data.as_path())];
    if let Some(t) = &a.test {
        inputs.push(("--test", t.as_path()));
    }
    check_io(
        &inputs,
        &[
            ("--out", a.out.as_path()),
            ("--report", report_path.as_path()),
        ],
    )?;
    let search = (a.l2.is_none()).then(|| L2Search {
        grid: a
            .l2_choose
            .clone()
            .unwrap_or_else(|| DEFAULT_L2_GRID.to_vec()),
        splits: a
            .l2_splits
            .unwrap_or(NonZeroUsize::new(DEFAULT_L2_SPLITS).unwrap_or(NonZeroUsize::MIN)),
        members: Some(a.l2_members.unwrap_or(DEFAULT_L2_MEMBERS)),
        // A list the user gave is refused on data too small to score it.
        fallback: a.l2_choose.is_none().then_some(DEFAULT_L2_GRID[0]),
        // The default also chooses the output, unless it was given or the
        // reward is linear.
        outputs: match &a.output_choose {
            Some(o) => o.iter().map(|o| o.spec()).collect(),
            None => L2Search::default_for(&cfg, a.output_activation.is_some()).outputs,
        },
    });
    if let Some(o) = &a.output_choose
        && search.as_ref().is_some_and(|s| !valid_outputs(&s.outputs))
    {
        bail!("--output-choose lists an output twice: {o:?}");
    }
    if let Some(grid) = &a.l2_choose
        && !valid_l2_grid(grid)
    {
        bail!("--l2-choose must list finite penalties >= 0, got {grid:?}");
    }
    if let Some(k) = a.l2_members
        && !valid_search_members(k)
    {
        bail!(
            "--l2-members must be 1 to {}, got {k}",
            r4_infer::MAX_MEMBERS
        );
    }
    let data = a.input.load(&a.data)?;
    let test = a
        .test
        .as_deref()
        .map(|t| a.input.load_other(t, a.test_ratings.as_deref()))
        .transpose()?;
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
    // What the training would refuse (a test set of other dimensions, a
    // run too large for memory) is refused before a search trains anything.
    check_training(&cfg, &data, test.as_ref())?;
    let (cfg, choice) = match &search {
        None => (cfg, None),
        Some(search) => {
            let choice = search_l2(&cfg, &data, search, a.quiet)?;
            (choice.apply(&cfg), Some(choice.report))
        }
    };
    let trained = run_training(&cfg, &data, test.as_ref(), a.quiet)?;
    // Metrics through the deployment path, from the bytes that will be saved.
    let done = finish(&trained, &data, test.as_ref())?;
    let (train_metrics, test_metrics) = (&done.train, done.test.as_ref());
    let size = done.bytes.len();
    println!(
        "trained {} member(s) × {} steps in {:.1} s ({:.2} ms/step, {} threads); kept step(s) {:?}",
        cfg.ensemble,
        cfg.steps,
        trained.seconds,
        trained.seconds_per_step * 1e3,
        trained.threads,
        trained.best_step
    );
    println!("train: {}", fmt_metrics(train_metrics));
    if let Some(t) = test_metrics {
        println!("test:  {}", fmt_metrics(t));
    }
    let mut report = report_json(&trained, &done);
    report["data"] = serde_json::json!(a.data);
    report["test"] = serde_json::json!(a.test);
    report["model"] = serde_json::json!(a.out);
    if let Some(c) = choice {
        report["l2_choice"] = c;
    }
    // The report first, the model last: a model file on disk always has its
    // report beside it.
    write_text(&report_path, &serde_json::to_string_pretty(&report)?)?;
    r4_infer::write_atomic(&a.out, |f| std::io::Write::write_all(f, &done.bytes))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    println!(
        "wrote {} ({size} bytes, output scale {:.4})",
        a.out.display(),
        trained.spec.output_scale
    );
    if !a.quiet {
        eprintln!("r4: report in {}", report_path.display());
    }
    Ok(())
}

/// λ (and the output, when asked) chosen by `search` on validation splits of
/// `data`, or its fallback on data too small for one.
fn search_l2(
    cfg: &TrainConfig,
    data: &r4_train::data::Dataset,
    search: &L2Search,
    quiet: bool,
) -> Result<L2Choice> {
    let k = search.splits.get();
    let grid = &search.grid;
    if !quiet {
        let on = if k == 1 {
            "a split".to_string()
        } else {
            format!("each of {k} splits")
        };
        let what = if search.outputs.is_empty() {
            format!("λ from {grid:?}")
        } else {
            let names: Vec<&str> = search.outputs.iter().map(|o| o.name()).collect();
            format!("the output from {names:?} and λ from {grid:?}")
        };
        eprintln!(
            "r4: choosing {what}: {} trainings of {} member(s) on {:.0}% of --data in {on}, scored on the rest (--l2 fixes λ instead)",
            grid.len() * k * search.outputs.len().max(1),
            search.members.unwrap_or(cfg.ensemble),
            100.0 * (1.0 - VALIDATION_FRAC)
        );
    }
    let never = AtomicBool::new(false);
    let count = StepCount::new("choosing λ", search.steps(cfg, data), quiet);
    let choice = choose_l2(
        cfg,
        data,
        search,
        &|_, _, _| count.step(),
        &mut |scored| {
            if !quiet {
                count.note(&format!("r4:   {}", score_line(scored, k)));
            }
        },
        &never,
    );
    count.finish();
    let choice = choice?;
    let output = choice
        .output
        .map_or(String::new(), |o| format!(", a {} output", o.name()));
    match &choice.skipped {
        // Said whether or not --quiet: the training is not what was asked.
        Some(why) => eprintln!(
            "r4: λ not chosen: {why}; training with λ = {}{output}",
            choice.l2
        ),
        None => {
            let mean = if k == 1 { "" } else { "mean " };
            let acc = choice.accuracy.unwrap_or(f64::NAN);
            println!(
                "chose λ = {}{output} ({mean}validation pairwise accuracy {acc:.4})",
                choice.l2
            );
        }
    }
    Ok(choice)
}
