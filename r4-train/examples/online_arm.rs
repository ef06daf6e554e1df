//! The online feedback loop on the built-in reaching arm, against a simulated
//! teacher that rates windows by thresholds of their true return.
//!
//! ```text
//! cargo run --release -p r4-train --example online_arm -- [--strategy stratified|disagreement] [--budget 400] [--seed 0] [--csv out.csv]
//! ```
//!
//! A stand-in for an RL learner produces the episodes. Its controller improves
//! over the episodes: higher gain, less noise, with jitter. Only the low
//! classes occur early; the others appear as the policy improves. After each
//! labeling round the learner trains, and the Trajectory Alignment
//! Coefficient (TAC) is measured: the Kendall tau-b between predicted and true
//! returns, on a fixed held-out set of windows.
//! At the end the replay buffer is relabeled with the ensemble mean.

use r4_train::metrics::kendall_tau_b;
use r4_train::online::{Episode, FeedbackSchedule, OnlineConfig, OnlineLearner, QueryStrategy};
use r4_train::sim::arm::{ACT_DIM, Arm, Controller, OBS_DIM};
use r4_train::train::TrainConfig;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPISODE: usize = 100;
const WINDOW: usize = 50;

struct Rollout {
    obs: Vec<f32>,
    act: Vec<f32>,
    reward: Vec<f64>,
}

fn rollout(ctl: &Controller, steps: usize, rng: &mut ChaCha8Rng) -> Rollout {
    let mut arm = Arm::reset(rng);
    let mut r = Rollout {
        obs: Vec::with_capacity(steps * OBS_DIM),
        act: Vec::with_capacity(steps * ACT_DIM),
        reward: Vec::with_capacity(steps),
    };
    for _ in 0..steps {
        r.obs.extend_from_slice(&arm.observe());
        let a = ctl.act(&arm, rng);
        let a = [a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)];
        r.act.extend_from_slice(&[a[0] as f32, a[1] as f32]);
        r.reward.push(arm.step(a));
    }
    r
}

/// The "training" policy at progress `p` in [0, 1].
fn policy(p: f64, rng: &mut ChaCha8Rng) -> Controller {
    let p = (p + rng.random_range(-0.15..0.15)).clamp(0.0, 1.0);
    Controller {
        gain: 10f64.powf(0.2 + 1.8 * p),
        damping: 0.15 * p,
        noise: 0.9 * (1.0 - p) + 0.05,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let strategy = match flag("--strategy").as_deref() {
        None | Some("stratified") => QueryStrategy::Stratified,
        Some("disagreement") => QueryStrategy::Disagreement,
        Some(s) => {
            eprintln!("unknown strategy {s}");
            std::process::exit(2)
        }
    };
    let budget: usize = flag("--budget").map_or(400, |v| v.parse().expect("--budget N"));
    let seed: u64 = flag("--seed").map_or(0, |v| v.parse().expect("--seed N"));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);

    // The teacher's thresholds: quartiles of window returns of random controllers.
    let calib: Vec<f64> = (0..400)
        .map(|_| {
            rollout(&Controller::random(&mut rng), WINDOW, &mut rng)
                .reward
                .iter()
                .sum()
        })
        .collect();
    let mut sorted = calib.clone();
    sorted.sort_by(f64::total_cmp);
    let thresholds = [sorted[100], sorted[200], sorted[300]];
    let rate = |ret: f64| thresholds.iter().filter(|&&t| ret >= t).count() as u32;
    // Held-out windows for TAC.
    let test: Vec<Rollout> = (0..300)
        .map(|_| rollout(&Controller::random(&mut rng), WINDOW, &mut rng))
        .collect();
    let test_true: Vec<f64> = test.iter().map(|r| r.reward.iter().sum()).collect();

    let cfg = OnlineConfig {
        train: TrainConfig {
            ensemble: 2,
            seed,
            threads: 1,
            ..TrainConfig::default()
        },
        segment_len: WINDOW,
        strategy,
        ..OnlineConfig::default()
    };
    let mut learner = OnlineLearner::new(OBS_DIM, ACT_DIM, cfg).expect("config");
    let mut schedule = FeedbackSchedule::new(vec![4, 8, 16, 24], 25, budget).expect("schedule");
    let episodes_total = 300;
    let mut buffer: Vec<Rollout> = Vec::new();
    let mut csv = String::from("episode,labels,classes_seen,tac\n");
    println!("episode  labels  classes seen  TAC (held-out tau-b)");
    for e in 0..episodes_total {
        let ctl = policy(e as f64 / episodes_total as f64, &mut rng);
        buffer.push(rollout(&ctl, EPISODE, &mut rng));
        let n = schedule.due(e);
        if n == 0 {
            continue;
        }
        let views: Vec<Episode<'_>> = buffer
            .iter()
            .map(|r| Episode {
                obs: &r.obs,
                act: &r.act,
            })
            .collect();
        for q in learner.select_queries(&views, n) {
            let r = &buffer[q.episode];
            let (s, t) = (q.start, q.start + q.len);
            let ret: f64 = r.reward[s..t].iter().sum();
            learner
                .add(
                    &r.obs[s * OBS_DIM..t * OBS_DIM],
                    &r.act[s * ACT_DIM..t * ACT_DIM],
                    rate(ret),
                )
                .expect("segment");
        }
        if learner.train(300).expect("train").is_none() {
            println!(
                "{e:>7}  {:>6}  {:<12}  (one class so far: nothing to rank)",
                learner.labels(),
                learner.classes()[0]
            );
            continue;
        }
        let pred: Vec<f64> = test
            .iter()
            .map(|r| {
                let mut y = vec![0.0f32; WINDOW];
                learner.relabel(&r.obs, &r.act, &mut y).expect("relabel");
                y.iter().map(|&v| f64::from(v)).sum()
            })
            .collect();
        let tac = kendall_tau_b(&pred, &test_true).unwrap_or(f64::NAN);
        let seen: Vec<String> = learner.classes().iter().map(u32::to_string).collect();
        println!(
            "{e:>7}  {:>6}  {:<12}  {tac:.3}",
            learner.labels(),
            seen.join(",")
        );
        csv += &format!(
            "{e},{},{},{tac}\n",
            learner.labels(),
            learner.classes().len()
        );
    }
    // Relabel the whole replay buffer with the final ensemble (batched).
    let obs: Vec<f32> = buffer.iter().flat_map(|r| r.obs.iter().copied()).collect();
    let act: Vec<f32> = buffer.iter().flat_map(|r| r.act.iter().copied()).collect();
    let mut rewards = vec![0.0f32; buffer.len() * EPISODE];
    learner.relabel(&obs, &act, &mut rewards).expect("relabel");
    println!(
        "relabeled {} replay steps; {} labels used of a budget of {budget}",
        rewards.len(),
        schedule.used()
    );
    if let Some(path) = flag("--csv") {
        std::fs::write(&path, csv).expect("write csv");
        println!("wrote {path}");
    }
}
