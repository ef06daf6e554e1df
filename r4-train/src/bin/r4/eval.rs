//! `r4 eval`: metrics and a picture of a model on rated trajectories.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use r4_train::{eval, plot};

use crate::common::{InputArgs, check_fits, check_io, fmt_metrics, load_model, with_ext};

/// Picture formats.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlotFormat {
    /// Scalable vector graphics.
    Svg,
    /// PNG bitmap.
    Png,
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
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
    /// Picture [default: MODEL with extension .eval.svg or .eval.png].
    #[arg(long, conflicts_with = "no_plot")]
    plot: Option<PathBuf>,
    /// Picture format [default: from the --plot extension, else svg].
    #[arg(long, value_enum, conflicts_with = "no_plot")]
    format: Option<PlotFormat>,
    /// Print the metrics only; draw no picture.
    #[arg(long)]
    no_plot: bool,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    #[command(flatten)]
    input: InputArgs,
}

/// `r4 eval`.
pub fn run(a: EvalArgs) -> Result<()> {
    let format = match (a.format, &a.plot) {
        (Some(PlotFormat::Png), _) => plot::Format::Png,
        (Some(PlotFormat::Svg), _) => plot::Format::Svg,
        (None, Some(p)) => plot::Format::of(p),
        (None, None) => plot::Format::Svg,
    };
    let plot_path = (!a.no_plot).then(|| {
        a.plot.clone().unwrap_or_else(|| {
            with_ext(
                &a.model,
                match format {
                    plot::Format::Png => ".eval.png",
                    plot::Format::Svg => ".eval.svg",
                },
            )
        })
    });
    let outputs: Vec<(&str, &std::path::Path)> =
        plot_path.iter().map(|p| ("--plot", p.as_path())).collect();
    check_io(
        &[("--model", a.model.as_path()), ("--data", a.data.as_path())],
        &outputs,
    )?;
    let model = load_model(&a.model)?;
    check_fits(&model, &a.data)?;
    let data = a.input.load_maybe_unrated(&a.data)?;
    let (metrics, pred) = eval::evaluate(&model.model(), &data, a.threads)?;
    // The metrics first: a picture that cannot be written loses nothing else.
    if a.json {
        let j = serde_json::json!({
            "model": a.model, "data": a.data, "trajectories": data.len(),
            "pairwise_accuracy": metrics.pairwise_accuracy, "tau_b": metrics.tau_b,
            "plot": plot_path,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!("{} trajectories: {}", data.len(), fmt_metrics(&metrics));
    }
    if let Some(p) = &plot_path {
        let name = |p: &std::path::Path| {
            p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        };
        plot::write_eval(
            p,
            format,
            &data,
            &pred,
            &plot::eval_title(
                &format!("{} on {}", name(&a.model), name(&a.data)),
                &metrics,
            ),
        )?;
        if !a.json {
            println!("picture: {}", p.display());
        }
    }
    Ok(())
}
