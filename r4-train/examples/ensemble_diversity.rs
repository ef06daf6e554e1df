//! How alike are an ensemble's members, and what does the ensemble add to them?
//!
//! ```text
//! cargo run --release -p r4-train --example ensemble_diversity -- \
//!     TRAIN LOSS L2 [--members K] [--seeds S] [--output linear|softplus] [--bootstrap] [--test TEST]
//! ```
//!
//! `LOSS` is `rmse` (the paper's R4), `rmse-bt` (R4 plus Bradley–Terry) or
//! `bt` (Bradley–Terry). For each seed `s` in `0..S` (default 5) it trains a
//! `K`-member ensemble (default 4) with seed `s` at weight decay `L2`, and
//! scores each member and the ensemble (members' returns summed, as the
//! model file's ensemble does) on held-out trajectories:
//!
//! - without `--test`, the ensemble trains on 80% of `TRAIN` and is scored
//!   on the other 20%, the class-stratified validation split that `r4 train`'s
//!   search makes with seed `s` (settings are chosen there);
//! - with `--test TEST`, it trains on all of `TRAIN` and is scored on `TEST`.
//!
//! One line per seed: each member's return scale (std of its returns on the
//! trajectories it trained on), each member's Kendall tau-b against the
//! true returns (where the data has them), the mean tau-b between members'
//! returns (1 means the members rank alike, so averaging them adds nothing),
//! and the ensemble's pairwise accuracy on the ratings and tau-b. A last line
//! gives the means over seeds. `--bootstrap` trains each member on a
//! class-stratified bootstrap resample (bagging).

use r4_infer::OutputActivation;
use r4_train::data::Dataset;
use r4_train::metrics::{kendall_tau_b, pairwise_accuracy};
use r4_train::train::VALIDATION_FRAC;
use r4_train::train::{Loss, TrainConfig, inputs, predict_returns, stratified_split, train};

struct Args {
    train: String,
    loss: Loss,
    l2: f64,
    members: usize,
    seeds: u64,
    output: OutputActivation,
    bootstrap: bool,
    test: Option<String>,
}

fn parse() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut pos = Vec::new();
    let (mut members, mut seeds, mut output, mut bootstrap, mut test) =
        (4, 5, OutputActivation::Linear, false, None);
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match a.as_str() {
            "--members" => {
                members = value("--members")?
                    .parse()
                    .map_err(|e| format!("--members: {e}"))?
            }
            "--seeds" => {
                seeds = value("--seeds")?
                    .parse()
                    .map_err(|e| format!("--seeds: {e}"))?
            }
            "--output" => {
                output = match value("--output")?.as_str() {
                    "linear" => OutputActivation::Linear,
                    "softplus" => OutputActivation::Softplus,
                    o => return Err(format!("--output: `{o}` is not linear or softplus")),
                }
            }
            "--bootstrap" => bootstrap = true,
            "--test" => test = Some(value("--test")?),
            _ if a.starts_with("--") => return Err(format!("unknown option {a}")),
            _ => pos.push(a),
        }
    }
    let [train, loss, l2] =
        <[String; 3]>::try_from(pos).map_err(|_| "expected TRAIN LOSS L2".to_string())?;
    let loss = match loss.as_str() {
        "rmse" => Loss::Rmse,
        "rmse-bt" => Loss::RmseBt,
        "bt" => Loss::BradleyTerry,
        l => return Err(format!("LOSS `{l}` is not rmse, rmse-bt or bt")),
    };
    let l2 = l2.parse().map_err(|e| format!("L2: {e}"))?;
    if members < 2 || seeds == 0 {
        return Err("--members must be at least 2 and --seeds at least 1".into());
    }
    Ok(Args {
        train,
        loss,
        l2,
        members,
        seeds,
        output,
        bootstrap,
        test,
    })
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// One seed's scores: member scales, member taus, mean inter-member tau,
/// ensemble accuracy, ensemble tau.
type Scores = (Vec<f64>, Vec<f64>, f64, f64, Option<f64>);

fn run_seed(a: &Args, all: &Dataset, test: Option<&Dataset>, seed: u64) -> Result<Scores, String> {
    let split;
    let (fit, held) = match test {
        Some(t) => (all, t),
        None => {
            let (f, v) = stratified_split(all, VALIDATION_FRAC, seed);
            split = (all.subset(&f), all.subset(&v));
            (&split.0, &split.1)
        }
    };
    let cfg = TrainConfig {
        loss: a.loss,
        l2: a.l2,
        output_activation: a.output,
        ensemble: a.members,
        bootstrap: a.bootstrap,
        seed,
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        ..TrainConfig::default()
    };
    let t = train(&cfg, fit, None, &|_, _, _| {}).map_err(|e| e.to_string())?;
    let shape = t.shape();
    let x_fit = inputs(fit, cfg.state_only, &t.input_mean, &t.input_inv_std);
    let x_held = inputs(held, cfg.state_only, &t.input_mean, &t.input_inv_std);
    let (mut scales, mut member_returns) = (Vec::new(), Vec::new());
    for k in 0..a.members {
        let p = t.member_params(k);
        scales.push(std_dev(&predict_returns(&shape, p, fit, &x_fit, cfg.gamma)));
        member_returns.push(predict_returns(&shape, p, held, &x_held, cfg.gamma));
    }
    let n = held.len();
    let sum: Vec<f64> = (0..n)
        .map(|i| member_returns.iter().map(|m| m[i]).sum())
        .collect();
    let tau = |v: &[f64]| held.true_return.as_ref().and_then(|r| kendall_tau_b(v, r));
    let member_tau = member_returns.iter().filter_map(|m| tau(m)).collect();
    let mut cross = Vec::new();
    for i in 0..a.members {
        for j in i + 1..a.members {
            cross.extend(kendall_tau_b(&member_returns[i], &member_returns[j]));
        }
    }
    let acc = pairwise_accuracy(&sum, &held.ratings).ok_or("no held-out pairs to score")?;
    Ok((scales, member_tau, mean(&cross), acc, tau(&sum)))
}

fn main() {
    let fail = |e: String| -> ! {
        eprintln!("ensemble_diversity: {e}");
        std::process::exit(2)
    };
    let a = parse().unwrap_or_else(|e| fail(e));
    let all = Dataset::load(&a.train).unwrap_or_else(|e| fail(e.to_string()));
    let test = a
        .test
        .as_ref()
        .map(|p| Dataset::load(p).unwrap_or_else(|e| fail(e.to_string())));
    let held = if test.is_some() { "test" } else { "val" };
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let (mut inter, mut accs, mut taus) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 0..a.seeds {
        let (scales, member_tau, cross, acc, tau) = run_seed(&a, &all, test.as_ref(), seed)
            .unwrap_or_else(|e| fail(format!("seed {seed}: {e}")));
        println!(
            "seed {seed} {held}: scales [{}] | member tau [{}] | inter-member tau {cross:.4} | ensemble acc {acc:.5} tau {}",
            fmt(&scales),
            fmt(&member_tau),
            tau.map_or("-".into(), |t| format!("{t:.4}")),
        );
        inter.push(cross);
        accs.push(acc);
        taus.extend(tau);
    }
    println!(
        "mean over {} seeds {held}: inter-member tau {:.4} | ensemble acc {:.5} tau {}",
        a.seeds,
        mean(&inter),
        mean(&accs),
        if taus.is_empty() {
            "-".into()
        } else {
            format!("{:.4}", mean(&taus))
        },
    );
}
