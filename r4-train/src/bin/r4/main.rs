//! The `r4` command line: train, evaluate, inspect and relabel with R4 reward
//! models, certify linear rewards, run the paper's experiments, generate
//! built-in data, and run the demo. One file per command; the work is done by
//! the `r4_train` library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod certify;
mod common;
mod demo;
mod eval;
mod experiment;
// The sweeps of the paper's claims (`r4 experiment`).
use self::experiment as sweeps;
mod export;
mod gen_data;
mod inspect;
mod progress;
mod relabel;
mod studio;
mod train;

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
    Train(train::TrainArgs),
    /// Evaluate a model on rated trajectories (metrics and a picture).
    Eval(eval::EvalArgs),
    /// Can a linear reward respect the ratings? The LP certificate: a
    /// separating w with its margin, or the ratings that contradict each
    /// other; with --model, whether a linear model is inside the feasible set.
    /// Exit status: 0 FEASIBLE, 1 INFEASIBLE, 2 error.
    Certify(certify::CertifyArgs),
    /// The paper's claims: label noise, number of classes, baselines (CSV + SVG).
    Experiment(sweeps::ExperimentArgs),
    /// Show a model file's spec, sizes and training settings.
    Inspect {
        /// The model file.
        model: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the model as ONNX, as a C array (firmware without a file
    /// system) or as numpy weights.
    Export(export::ExportArgs),
    /// Write per-step rewards of every trajectory as float32 .npy [N, H].
    Relabel(relabel::RelabelArgs),
    /// The main job on built-in data: generate, train, evaluate, export, reload.
    Demo(demo::DemoArgs),
    /// Generate rated rollouts of a built-in environment as .npz.
    Gen(gen_data::GenArgs),
    /// The rating studio: rate trajectories in a browser, train while rating.
    Studio(studio::StudioArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Train(a) => train::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Certify(a) => match certify::run(a) {
            Ok(certify::Verdict::Feasible) => Ok(()),
            Ok(certify::Verdict::Infeasible) => return ExitCode::from(1),
            Err(e) => Err(e),
        },
        Command::Experiment(a) => sweeps::run(a),
        Command::Inspect { model, json } => inspect::run(&model, json),
        Command::Export(a) => export::run(a),
        Command::Relabel(a) => relabel::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Gen(a) => gen_data::run(a),
        Command::Studio(a) => studio::run(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The causes, each once (library errors often embed their source).
            let mut msg = e.to_string();
            for cause in e.chain().skip(1) {
                let c = cause.to_string();
                if !msg.contains(&c) {
                    msg.push_str(": ");
                    msg.push_str(&c);
                }
            }
            eprintln!("r4: error: {}", common::flags_in(&msg));
            // 2 for every error (as clap's usage errors); `certify` uses 1
            // for INFEASIBLE.
            ExitCode::from(2)
        }
    }
}
