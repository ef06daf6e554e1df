//! `r4 train`: fit a reward model to rated trajectories.

use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use r4_infer::{Activation, OutputActivation, SoftRankKind};
use r4_train::data::Dataset;
use r4_train::fit::{Fitted, Recipe, SearchOptions};
use r4_train::train::{Loss, TrainConfig, WithinClass, default_eps};

use crate::common::{
    InputArgs, check_io, fmt_metrics, named, output_words, run_fit, with_ext, write_text,
};

/// The defaults every option below shows: the library's.
fn defaults() -> TrainConfig {
    Recipe::default().train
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
    /// JSON report of the run [default: OUT with .report.json appended].
    #[arg(long)]
    report: Option<PathBuf>,
    /// Loss: R4 with a Bradley–Terry term (the default; see
    /// docs/experiments.md for how it compares with Bradley–Terry given the
    /// same search), the paper's rMSE alone (`rmse`), or a baseline.
    #[arg(long, value_parser = named::<Loss>(), default_value_t = defaults().loss)]
    loss: Loss,
    /// Weight of the pairwise term of `rmse-bt` (Bradley–Terry) and
    /// `rmse-logistic` (0: rMSE alone).
    #[arg(long, default_value_t = defaults().pair_weight)]
    pair_weight: f64,
    /// Optimiser steps (per ensemble member).
    #[arg(long, default_value_t = defaults().steps)]
    steps: usize,
    /// Groups per step.
    #[arg(long, default_value_t = defaults().batch)]
    batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = defaults().lr)]
    lr: f32,
    /// Decay the learning rate to 0 over the steps on a half cosine.
    #[arg(long)]
    lr_decay: bool,
    /// Hidden widths, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = defaults().hidden)]
    hidden: Vec<usize>,
    /// Linear reward (no hidden layer): the certificate's model class.
    #[arg(long, conflicts_with = "hidden")]
    linear: bool,
    /// Activation of the hidden layers. White et al.'s RbRL network is
    /// `--hidden 256,256,256 --activation leaky-relu --output-activation tanh --ensemble 3`.
    #[arg(long, value_parser = named::<Activation>(), default_value_t = defaults().activation)]
    activation: Activation,
    /// Activation of the output, before the output scale. Without it (and
    /// without --l2), the output is chosen with λ as --output-choose says;
    /// with --l2, or for a --linear reward, it is linear.
    #[arg(long, value_parser = named::<OutputActivation>())]
    output_activation: Option<OutputActivation>,
    /// Choose the output activation jointly with λ from these [default:
    /// linear,softplus]: every output is scored with every λ of the search,
    /// on the same splits; of equals, the earlier output and then the earlier
    /// λ win. It multiplies the search's trainings by the number of outputs.
    /// Softplus makes every per-step reward positive (see docs/experiments.md,
    /// "A positive per-step reward"); `--output-activation linear` keeps the
    /// output linear and halves the search. Without this flag the default
    /// keeps a linear output on data whose trajectories all have one length
    /// (ratings cannot see a per-step offset there; "Softplus on
    /// trajectories of one length"); given, it scores its outputs on any
    /// data.
    #[arg(long, value_parser = named::<OutputActivation>(), value_delimiter = ',', conflicts_with_all = ["output_activation", "l2"])]
    output_choose: Option<Vec<OutputActivation>>,
    /// L2 penalty λ on all parameters, fixed (`--l2 0`: none, the paper's
    /// recipe). Without it λ is chosen as --l2-choose says.
    #[arg(long)]
    l2: Option<f64>,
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
    /// split [default: 2].
    #[arg(long, conflicts_with = "l2")]
    l2_splits: Option<NonZeroUsize>,
    /// Ensemble members of each validation training [default: 1]: λ is
    /// chosen on single models, a fraction of the search's cost, and the
    /// --ensemble members train with it.
    #[arg(long, conflicts_with = "l2")]
    l2_members: Option<usize>,
    /// Each validation training's share of --steps, in (0, 1] [default:
    /// 0.5]: a short search ranks the candidates at that fraction of the
    /// cost (1 is the full-length search of earlier versions, with
    /// --l2-splits 5).
    #[arg(long, conflicts_with = "l2")]
    l2_budget: Option<f64>,
    /// Leave the first candidate (the first output with the first λ) only
    /// when another's mean paired advantage over the splits exceeds this
    /// many standard errors [default: 0, the best mean; 1 chose worse on a
    /// small Reacher set in bench/results/search_cost].
    #[arg(long, conflicts_with = "l2")]
    l2_margin: Option<f64>,
    /// Successive halving [default: 2]: every candidate trains half of its
    /// validation steps, this many of the best go on to all of them, and
    /// the choice is among those (0: no halving, every candidate trains
    /// all its validation steps, as before).
    #[arg(long, conflicts_with = "l2")]
    l2_keep: Option<usize>,
    /// Soft-rank operator.
    #[arg(long, value_parser = named::<SoftRankKind>(), default_value_t = defaults().soft_rank)]
    soft_rank: SoftRankKind,
    /// Soft-rank strength ε [default: 1 for PAV (in return units), 0.01 for
    /// Sinkhorn (on its squashed [0, 1] scale)].
    #[arg(long)]
    eps: Option<f64>,
    /// Z-score each group's returns before ranking (scale-free loss).
    #[arg(long)]
    zscore: bool,
    /// Trajectories per class in each group.
    #[arg(long, default_value_t = defaults().per_class)]
    per_class: usize,
    /// Target ranks within a class (with --per-class above 1): the class's
    /// mid-rank for all, or its ranks in the currently predicted order.
    #[arg(long, value_parser = named::<WithinClass>(), default_value_t = defaults().within_class)]
    within_class: WithinClass,
    /// Discount of predicted returns.
    #[arg(long, default_value_t = defaults().gamma)]
    gamma: f64,
    /// Reward of the state only.
    #[arg(long)]
    state_only: bool,
    /// Do not normalise inputs.
    #[arg(long)]
    no_normalize: bool,
    /// Ensemble members, trained in parallel; the reward is their mean, the
    /// std their disagreement. Use 1 for the paper's single network.
    #[arg(long, default_value_t = defaults().ensemble)]
    ensemble: usize,
    /// Train each member on a class-stratified bootstrap resample (bagging).
    #[arg(long)]
    bootstrap: bool,
    /// Seed.
    #[arg(long, default_value_t = defaults().seed)]
    seed: u64,
    /// Worker threads (0: all cores). Results are bit-identical for a given count.
    #[arg(long, default_value_t = defaults().threads)]
    threads: usize,
    /// Hold out this fraction of --data (stratified) to keep the best checkpoint.
    #[arg(long, default_value_t = defaults().val_frac)]
    val_frac: f64,
    /// Evaluate every this many steps.
    #[arg(long, default_value_t = defaults().eval_every)]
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
    TrainConfig {
        loss: a.loss,
        pair_weight: a.pair_weight,
        steps: a.steps,
        batch: a.batch,
        lr: a.lr,
        lr_decay: a.lr_decay,
        hidden: if a.linear {
            Vec::new()
        } else {
            a.hidden.clone()
        },
        activation: a.activation,
        soft_rank: a.soft_rank,
        eps: a.eps.unwrap_or(default_eps(a.soft_rank)),
        zscore: a.zscore,
        per_class: a.per_class,
        within_class: a.within_class,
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
        // λ and the output come from the search options (`Recipe::from_options`).
        ..defaults()
    }
}

/// `r4 train`.
pub fn run(a: TrainArgs) -> Result<()> {
    let recipe = Recipe::from_options(config(&a), &search_options(&a))?;
    // Everything that can be refused is refused before any work.
    recipe.validate()?;
    let report_path = a
        .report
        .clone()
        .unwrap_or_else(|| with_ext(&a.out, ".report.json"));
    let (data, test) = load(&a, &report_path)?;
    let fitted = run_fit(&recipe, &data, test.as_ref(), a.quiet, "--data")?;
    summary(&recipe, &fitted);
    let mut report = fitted.report();
    report["data"] = serde_json::json!(a.data);
    report["test"] = serde_json::json!(a.test);
    report["model"] = serde_json::json!(a.out);
    // The report first, the model last: a model file on disk always has its
    // report beside it.
    write_text(&report_path, &serde_json::to_string_pretty(&report)?)?;
    r4_infer::write_atomic(&a.out, |f| std::io::Write::write_all(f, fitted.bytes()))
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    println!(
        "wrote {} ({} bytes, output scale {:.4})",
        a.out.display(),
        fitted.finished.bytes.len(),
        fitted.trained.spec.output_scale
    );
    if !a.quiet {
        eprintln!("r4: report in {}", report_path.display());
    }
    Ok(())
}

/// The training data and the test data, once the paths are checked (inputs
/// readable, outputs writable and distinct from them).
fn load(a: &TrainArgs, report_path: &Path) -> Result<(Dataset, Option<Dataset>)> {
    let mut inputs = vec![("--data", a.data.as_path())];
    if let Some(t) = &a.test {
        inputs.push(("--test", t.as_path()));
    }
    let outputs = [("--out", a.out.as_path()), ("--report", report_path)];
    check_io(&inputs, &outputs)?;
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
    Ok((data, test))
}

/// What a fit chose and measured, on stdout; the reward's warnings on
/// stderr, whether or not `--quiet` (a policy trained on it may not do the
/// task).
fn summary(recipe: &Recipe, fitted: &Fitted) {
    if let (Some(c), Some(s)) = (&fitted.choice, &recipe.search)
        && c.skipped.is_none()
    {
        let mean = if s.splits.get() == 1 { "" } else { "mean " };
        let next = &c.report["runner_up"];
        let lead = match (next["lead"].as_f64(), next["l2"].as_f64()) {
            (Some(lead), Some(l2)) => {
                let o = next["output"]
                    .as_str()
                    .map_or(String::new(), |o| format!("{o}, "));
                format!(", {lead:.4} ahead of {o}λ = {l2}")
            }
            _ => String::new(),
        };
        let secs = fitted.search_seconds.unwrap_or(0.0);
        let output = c.output.map_or(String::new(), |o| {
            format!(" --output-activation {}", o.name())
        });
        println!(
            "chose λ = {}{} ({mean}validation pairwise accuracy {:.4}{lead}; search {secs:.1} s; \
             without it: --l2 {}{output})",
            c.l2,
            output_words(c),
            c.accuracy.unwrap_or(f64::NAN),
            c.l2,
        );
    }
    let (t, done) = (&fitted.trained, &fitted.finished);
    println!(
        "trained {} member(s) × {} steps in {:.1} s ({:.2} ms/step, {} threads); kept step(s) {:?}",
        fitted.train.ensemble,
        fitted.train.steps,
        t.seconds,
        t.seconds_per_step * 1e3,
        t.threads,
        t.best_step
    );
    println!("train: {}", fmt_metrics(&done.train));
    let r = &fitted.reward;
    println!(
        "reward per step on --data: mean {:.4}, std {:.4}, {:.0}% positive",
        r.mean,
        r.std,
        100.0 * r.fraction_positive
    );
    for w in r.warnings() {
        eprintln!("r4: warning: {w}");
    }
    if let Some(m) = &done.test {
        println!("test:  {}", fmt_metrics(m));
    }
}

/// The λ and output options as given.
fn search_options(a: &TrainArgs) -> SearchOptions {
    SearchOptions {
        l2: a.l2,
        l2_choose: a.l2_choose.clone(),
        l2_splits: a.l2_splits.map(NonZeroUsize::get),
        l2_members: a.l2_members,
        l2_budget: a.l2_budget,
        l2_margin: a.l2_margin,
        l2_keep: a.l2_keep,
        output_activation: a.output_activation,
        output_choose: a.output_choose.clone(),
    }
}
