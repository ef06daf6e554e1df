//! `r4 relabel`: per-step rewards of every trajectory as `.npy`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use r4_train::data::write_npy_f32;
use r4_train::eval;

use crate::common::{InputArgs, check_io, load_model};

/// Write per-step rewards of every trajectory as float32 .npy: [N, H] for
/// trajectories, or the input's step shape ([T] or [T, envs]) for flat step
/// arrays such as a replay buffer. Ratings are not needed.
#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct RelabelArgs {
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
    #[command(flatten)]
    input: InputArgs,
}

/// `r4 relabel`.
pub fn run(a: RelabelArgs) -> Result<()> {
    let (model, data, out, threads) = (&a.model, &a.data, &a.out, a.threads);
    check_io(&[("--model", model), ("--data", data)], &[("--out", out)])?;
    let model = load_model(model)?;
    let ds = a.input.load_maybe_unrated(data)?;
    let (shape, r) = eval::relabel_as_input(&model.model(), &ds, threads)?;
    let dims: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    write_npy_f32(out, &dims, &r).with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote {} ({} float32 rewards of {} trajectories)",
        out.display(),
        shape
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(" × "),
        ds.len()
    );
    Ok(())
}
