//! `r4 gen`: rated rollouts of a built-in environment as `.npz`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use r4_train::data::write_dataset_npz;
use r4_train::sim::arm;

use crate::common::check_io;

/// Generate rated rollouts of a built-in environment as .npz.
#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct GenArgs {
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
}

#[derive(Clone, Copy, ValueEnum)]
enum Env {
    /// Planar two-link reaching arm (like MuJoCo Reacher).
    Reacher,
}

/// `r4 gen`.
pub fn run(a: GenArgs) -> Result<()> {
    let GenArgs {
        env: Env::Reacher,
        n,
        classes,
        seed,
        out,
    } = a;
    if n < classes || classes < 2 {
        bail!("need at least 2 classes and one rollout per class (n {n}, classes {classes})");
    }
    // The file is an NPZ archive: a name that says otherwise would mislead
    // every later reader (`r4 train` picks the format by extension).
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !ext.eq_ignore_ascii_case("npz") {
        bail!(
            "--out {}: r4 gen writes an .npz archive; name the file NAME.npz",
            out.display()
        );
    }
    check_io(&[], &[("--out", out.as_path())])?;
    // Rollouts, the dataset, the padded arrays and their encoding.
    let per_rollout = (arm::HORIZON * (arm::OBS_DIM + arm::ACT_DIM) * 4 * 4) as u64;
    let need = (n as u64).saturating_mul(per_rollout);
    r4_train::mem::check(&format!("generating {n} rollouts"), need)?;
    let (ds, th) = arm::generate(n, classes, seed);
    write_dataset_npz(&out, &ds, &th).with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote {} ({n} rollouts of {} steps, {classes} classes, thresholds {th:.3?})",
        out.display(),
        arm::HORIZON
    );
    Ok(())
}
