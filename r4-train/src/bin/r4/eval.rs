//! `r4 eval`: metrics and a picture of a model on rated trajectories.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use r4_train::{eval, plot};

use crate::common::{fmt_metrics, load_data, load_model, with_ext};

#[derive(Args)]
pub struct EvalArgs {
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

/// `r4 eval`.
pub fn run(a: EvalArgs) -> Result<()> {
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
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!("{} trajectories: {}", data.len(), fmt_metrics(&metrics));
        println!("picture: {}", plot_path.display());
    }
    Ok(())
}
