//! `r4 relabel`: per-step rewards of every trajectory as `.npy`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use r4_train::data::write_npy_f32;
use r4_train::eval;

use crate::common::{InputArgs, check_fits, check_io, load_model};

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
    /// Worker threads (0: all cores); the rewards do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Fused multiply-adds where the CPU has them: faster, but not
    /// bit-identical to the deployed reward (within 1e-5 of max(1, |r|)).
    #[arg(long)]
    fast: bool,
    #[command(flatten)]
    input: InputArgs,
}

/// `r4 relabel`.
pub fn run(a: RelabelArgs) -> Result<()> {
    let (model, data, out, threads) = (&a.model, &a.data, &a.out, a.threads);
    check_io(&[("--model", model), ("--data", data)], &[("--out", out)])?;
    let t0 = Instant::now();
    let model = load_model(model)?;
    check_fits(&model, data)?;
    let ds = a.input.load_maybe_unrated(data)?;
    let t1 = Instant::now();
    let (shape, r) = eval::relabel_as_input_with(&model.model(), &ds, threads, a.fast)?;
    let t2 = Instant::now();
    let dims: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    write_npy_f32(out, &dims, &r).with_context(|| format!("cannot write {}", out.display()))?;
    let t3 = Instant::now();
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
    println!(
        "times: load {:.3} s, rewards {:.3} s ({} steps{}), save {:.3} s",
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        ds.total_steps(),
        if a.fast { ", fast" } else { "" },
        (t3 - t2).as_secs_f64()
    );
    Ok(())
}
