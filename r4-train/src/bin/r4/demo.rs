//! `r4 demo`: the main job on built-in data, end to end.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use r4_train::data::{Dataset, write_dataset_npz};
use r4_train::fit::{Fitted, Recipe};
use r4_train::metrics::Metrics;
use r4_train::sim::arm;
use r4_train::train::{TrainConfig, Trained, inputs, net, stratified_split};
use r4_train::{eval, plot};

use crate::common::{fmt_metrics, run_fit, write_text};

/// The main job on built-in data: generate, train, evaluate, export, reload.
#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct DemoArgs {
    /// Folder for the data, model, picture and report.
    #[arg(long, default_value = "r4-demo")]
    out: PathBuf,
    /// Seed.
    #[arg(long, default_value_t = r4_train::fit::Recipe::default().train.seed)]
    seed: u64,
    /// Training steps.
    #[arg(long, default_value_t = r4_train::fit::Recipe::default().train.steps)]
    steps: usize,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `r4 demo`.
pub fn run(a: DemoArgs) -> Result<()> {
    let (dir, seed) = (&a.out, a.seed);
    let t0 = std::time::Instant::now();
    let recipe = Recipe {
        train: TrainConfig {
            steps: a.steps,
            seed,
            ..Recipe::default().train
        },
        ..Recipe::default()
    };
    // Refuse bad settings before anything is written.
    recipe.validate()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    println!("r4 demo: learning a reward for a two-link reaching arm from 4-level ratings\n");
    let sets = data(dir, seed)?;
    let fitted = training(&recipe, &sets, a.quiet)?;
    let (model_path, bytes, check) = export(dir, &fitted.trained, &sets.test)?;
    let (m_train, m_test) = evaluation(dir, &bytes, &sets)?;
    let report = serde_json::json!({
        "seed": seed, "steps": a.steps, "train_trajectories": sets.train.len(),
        "test_trajectories": sets.test.len(), "thresholds": sets.thresholds,
        "seconds_total": t0.elapsed().as_secs_f64(),
        "l2_choice": fitted.choice.as_ref().map(|c| &c.report),
        "training": fitted.trained,
        "train": m_train, "test": m_test, "model": model_path, "model_bytes": bytes.len(),
        "bit_identical_steps": check.identical, "max_rel_diff_batched_trainer": check.max_batched_diff,
    });
    let report_path = dir.join("report.json");
    write_text(&report_path, &serde_json::to_string_pretty(&report)?)?;
    println!(
        "\ndone in {:.1} s. report: {}. Next: `r4 eval --model {} --data {}`",
        t0.elapsed().as_secs_f64(),
        report_path.display(),
        model_path.display(),
        sets.test_path.display()
    );
    Ok(())
}

/// The demo's rated rollouts, split 3:1 and written to the output folder.
struct Sets {
    train: Dataset,
    test: Dataset,
    test_path: PathBuf,
    thresholds: Vec<f64>,
}

/// Step 1: 400 arm rollouts rated into 4 classes by return quantiles.
fn data(dir: &Path, seed: u64) -> Result<Sets> {
    let (all, th) = arm::generate(400, 4, seed);
    let (train_idx, test_idx) = stratified_split(&all, 0.25, seed);
    let (train, test) = (all.subset(&train_idx), all.subset(&test_idx));
    let (train_path, test_path) = (dir.join("train.npz"), dir.join("test.npz"));
    write_dataset_npz(&train_path, &train, &th)
        .with_context(|| format!("cannot write {}", train_path.display()))?;
    write_dataset_npz(&test_path, &test, &th)
        .with_context(|| format!("cannot write {}", test_path.display()))?;
    println!(
        "1. data     400 rollouts × {} steps of scripted controllers, rated into 4 classes by return quantiles\n             (thresholds {th:.2?}); {} train / {} test -> {}",
        arm::HORIZON,
        train.len(),
        test.len(),
        dir.display()
    );
    Ok(Sets {
        train,
        test,
        test_path,
        thresholds: th,
    })
}

/// Step 2: λ (and the output, where rollouts differ in length) chosen on
/// validation splits of the training data, as `r4 train` does by default,
/// then the ensemble on all of it.
fn training(recipe: &Recipe, sets: &Sets, quiet: bool) -> Result<Fitted> {
    let fitted = run_fit(
        recipe,
        &sets.train,
        Some(&sets.test),
        quiet,
        "the training data",
    )?;
    let (cfg, trained) = (&fitted.train, &fitted.trained);
    let (Some(search), Some(choice)) = (&recipe.search, &fitted.choice) else {
        bail!("the demo's recipe has a search");
    };
    let search_seconds = fitted.search_seconds.unwrap_or(0.0);
    let on = search.on_data(&sets.train);
    let chosen = match (&choice.skipped, choice.accuracy) {
        (None, Some(acc)) if on.outputs.len() < 2 => format!(
            "λ = {} chosen from {:?} on {} validation splits of the training data, with a {} output (every rollout has the same length: {}) (mean pairwise accuracy {acc:.4}; {} single-member trainings, {search_seconds:.1} s)",
            choice.l2,
            search.grid,
            search.splits,
            cfg.output_activation.name(),
            "a per-step offset is invisible to ratings",
            search.trainings(&sets.train),
        ),
        (None, Some(acc)) => format!(
            "λ = {} and a {} output chosen from {:?} × {:?} on {} validation splits of the training data (mean pairwise accuracy {acc:.4}; {} single-member trainings, the best {} candidates trained on from half their steps, {search_seconds:.1} s)",
            choice.l2,
            cfg.output_activation.name(),
            search.grid,
            search.outputs.iter().map(|o| o.name()).collect::<Vec<_>>(),
            search.splits,
            search.trainings(&sets.train),
            search.keep
        ),
        (why, _) => format!(
            "λ = {} (not chosen: {})",
            choice.l2,
            why.as_deref().unwrap_or("no score")
        ),
    };
    println!(
        "2. training R4 plus Bradley–Terry (PAV L2 soft rank, eps 1, 64 groups/step, MLP 12-100-100-1, {} members):\n             {chosen};\n             {} steps each in {:.1} s ({:.2} ms/step, {} threads)",
        cfg.ensemble,
        cfg.steps,
        trained.seconds,
        trained.seconds_per_step * 1e3,
        trained.threads
    );
    Ok(fitted)
}

/// How the re-loaded model agreed with the trainer.
struct Agreement {
    /// Test steps on which the fixed-size and runtime-shaped models agree
    /// bit for bit (all of them, or the demo fails).
    identical: usize,
    /// The largest relative difference from the trainer's batched pass.
    max_batched_diff: f32,
}

/// Step 3: the model saved, re-loaded through the no_std path, and checked
/// against the fixed-size network and the trainer's batched pass.
fn export(
    dir: &Path,
    trained: &Trained,
    test_ds: &Dataset,
) -> Result<(PathBuf, Vec<u8>, Agreement)> {
    let model_path = dir.join("model.r4");
    r4_infer::save(&model_path, &trained.parts())?;
    let bytes = std::fs::read(&model_path)
        .with_context(|| format!("cannot read {}", model_path.display()))?;
    let file = r4_infer::decode(&bytes)?;
    let mut storage = vec![0.0f32; file.float_count()];
    let model = file.load_into(&mut storage)?;
    type Reacher = r4_core::Mlp<12, 100, 2, { r4_core::param_count(12, 100, 2) }>;
    let members = trained.spec.members as usize;
    let fixed: Vec<Box<Reacher>> = (0..members)
        .map(|k| file.to_fixed(k).map(Box::new))
        .collect::<Result<_, _>>()?;
    let mut identical = 0usize;
    let mut max_batched_diff = 0.0f32;
    let shape = trained.shape();
    let x = inputs(test_ds, false, &trained.input_mean, &trained.input_inv_std);
    let mut batched = vec![0.0f32; test_ds.total_steps()];
    let mut one = vec![0.0f32; test_ds.total_steps()];
    for k in 0..members {
        let params = trained.member_params(k);
        net::predict(&shape, params, &x, test_ds.total_steps(), &mut one);
        for (b, o) in batched.iter_mut().zip(&one) {
            *b += o / members as f32;
        }
    }
    for (t, &b) in batched.iter().enumerate() {
        let (o, a) = (
            &test_ds.obs[t * 10..(t + 1) * 10],
            &test_ds.act[t * 2..(t + 1) * 2],
        );
        let r = model.reward(o, a)?;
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
        bail!(
            "re-loaded fixed-size and runtime-shaped models disagree on {} of {} steps",
            test_ds.total_steps() - identical,
            test_ds.total_steps()
        );
    }
    println!(
        "3. export   {} ({} bytes); re-loaded through the no_std path: fixed-size and runtime-shaped\n             models agree bit for bit on all {} test steps (trainer's batched pass within {:.1e})",
        model_path.display(),
        bytes.len(),
        test_ds.total_steps(),
        max_batched_diff
    );
    Ok((
        model_path,
        bytes,
        Agreement {
            identical,
            max_batched_diff,
        },
    ))
}

/// Step 4: evaluation through the deployment path, with a picture.
fn evaluation(dir: &Path, bytes: &[u8], sets: &Sets) -> Result<(Metrics, Metrics)> {
    let file = r4_infer::decode(bytes)?;
    let mut storage = vec![0.0f32; file.float_count()];
    let model = file.load_into(&mut storage)?;
    let (m_test, pred) = eval::evaluate(&model, &sets.test, 0)?;
    let (m_train, _) = eval::evaluate(&model, &sets.train, 0)?;
    let plot_path = dir.join("eval.svg");
    plot::write_svg(
        &plot_path,
        &sets.test,
        &pred,
        &plot::eval_title("r4 demo: held-out rollouts", &m_test),
    )?;
    println!("4. eval     train: {}", fmt_metrics(&m_train));
    println!("             test:  {}", fmt_metrics(&m_test));
    println!("             picture: {}", plot_path.display());
    Ok((m_train, m_test))
}
