//! The trainer: gradient of the whole batched step, determinism, and a
//! learnable task.

use r4_core::MlpShape;
use r4_infer::{Activation, OutputActivation, SoftRankKind};

use r4_train::metrics::kendall_tau_b;
use r4_train::sampler::Sampler;
use r4_train::train::{
    Loss, StepEngine, TrainConfig, inputs, normalization, predict_returns, train,
};
mod common;

use common::synthetic;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn engine_threads_agree_with_one_thread_and_with_themselves() {
    // The engine's threads live across steps and get their buffers back
    // after each one: any thread count gives one thread's loss and gradient
    // up to the order of the final sum, and a step repeated, or taken after
    // other steps, gives the same bits.
    let ds = synthetic(30, 4, 5, true);
    let cfg = TrainConfig {
        hidden: vec![6, 5],
        gamma: 0.95,
        ..TrainConfig::default()
    };
    let (mean, inv) = normalization(&ds, false);
    let x = inputs(&ds, false, &mean, &inv);
    let shape = cfg.shape(7).unwrap();
    let sampler = Sampler::new(&ds.ratings, 4, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let params = r4_train::train::net::init_params(&shape, &mut rng);
    let batches: Vec<Vec<usize>> = (0..3)
        .map(|_| {
            let mut p = Vec::new();
            sampler.sample(&mut rng, 6, &mut p);
            p
        })
        .collect();
    let mut one = StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), 1).unwrap();
    let want: Vec<(f64, Vec<f32>)> = batches
        .iter()
        .map(|b| {
            let (l, g) = one.loss_grad(&params, b);
            (l, g.to_vec())
        })
        .collect();
    // More threads than trajectories too: some shares are empty.
    for threads in [2, 3, 64] {
        let mut engine = StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), threads).unwrap();
        let first: Vec<(f64, Vec<f32>)> = batches
            .iter()
            .map(|b| {
                let (l, g) = engine.loss_grad(&params, b);
                (l, g.to_vec())
            })
            .collect();
        for ((l, g), (wl, wg)) in first.iter().zip(&want) {
            assert_eq!(
                l, wl,
                "threads {threads}: the loss does not depend on shares"
            );
            let scale = wg.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            for (a, b) in g.iter().zip(wg) {
                assert!(
                    (a - b).abs() <= 1e-5 * scale,
                    "threads {threads}: {a} vs {b}"
                );
            }
        }
        // Again, in reverse order, on the same engine: the same bits.
        for (b, (l, g)) in batches.iter().zip(&first).rev() {
            let (l2, g2) = engine.loss_grad(&params, b);
            assert_eq!((l2, g2.to_vec()), (*l, g.clone()), "threads {threads}");
        }
    }
}

#[test]
fn batched_step_gradient_matches_finite_differences() {
    let ds = synthetic(24, 4, 1, true);
    for (loss, kind, zscore, gamma, threads, leaky_tanh) in [
        (Loss::Rmse, SoftRankKind::PavL2, false, 1.0, 1, false),
        (Loss::Rmse, SoftRankKind::PavKl, true, 0.9, 2, false),
        (Loss::Rmse, SoftRankKind::Sinkhorn, false, 0.95, 2, false),
        (
            Loss::Rmse,
            SoftRankKind::SinkhornZscore,
            false,
            0.9,
            2,
            false,
        ),
        (
            Loss::BradleyTerry,
            SoftRankKind::PavL2,
            false,
            0.9,
            2,
            false,
        ),
        (
            Loss::RmseLogistic,
            SoftRankKind::PavL2,
            false,
            0.95,
            2,
            false,
        ),
        (Loss::RmseBt, SoftRankKind::PavL2, false, 0.95, 2, false),
        // (`Loss::RmseScaled` detaches its batch scale: checked below)
        // (`Loss::Rbrl` detaches its boundaries, as its reference does, so
        // its step gradient is not the full derivative; its loss-level
        // gradient is checked with the boundaries held, in losses::rbrl.)
        (Loss::RbrlFixed, SoftRankKind::PavL2, false, 1.0, 1, false),
        (Loss::RbrlFixed, SoftRankKind::PavL2, false, 0.95, 2, false),
        // White et al.'s activations: leaky ReLU hidden layers, tanh output.
        (Loss::Rmse, SoftRankKind::PavL2, false, 0.95, 2, true),
        (Loss::BradleyTerry, SoftRankKind::PavL2, false, 1.0, 1, true),
        (Loss::RbrlFixed, SoftRankKind::PavL2, false, 0.95, 2, true),
    ] {
        let cfg = TrainConfig {
            loss,
            soft_rank: kind,
            eps: match kind {
                SoftRankKind::Sinkhorn => 0.3,
                SoftRankKind::SinkhornZscore => 0.5,
                _ => 3.0,
            },
            zscore,
            gamma,
            hidden: vec![6, 5],
            activation: if leaky_tanh {
                Activation::LeakyRelu
            } else {
                Activation::Relu
            },
            output_activation: if leaky_tanh {
                OutputActivation::Tanh
            } else {
                OutputActivation::Linear
            },
            ..TrainConfig::default()
        };
        let (mean, inv) = normalization(&ds, false);
        let x = inputs(&ds, false, &mean, &inv);
        let shape = cfg.shape(7).unwrap();
        let sampler = Sampler::new(&ds.ratings, 4, 1);
        // Seed 3's batch sits exactly on a kink of the leaky-ReLU network's
        // loss (there the backward difference matches the gradient to 1e-4,
        // the forward one does not at any step size), so those cases draw
        // another batch.
        let mut rng = ChaCha8Rng::seed_from_u64(if leaky_tanh { 4 } else { 3 });
        let mut picks = Vec::new();
        if loss == Loss::RbrlFixed {
            // A uniform batch, with repeats and (seeded) class shares that vary.
            picks = (0..20).map(|_| rng.random_range(0..ds.len())).collect();
        } else {
            sampler.sample(&mut rng, 5, &mut picks);
        }
        let params = r4_train::train::net::init_params(&shape, &mut rng);
        let mut engine = StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), threads).unwrap();
        let (loss, g) = engine.loss_grad(&params, &picks);
        assert!(loss.is_finite() && loss > 0.0);
        let grad = g.to_vec();
        // Directional derivatives along random directions (robust to f32 noise).
        for trial in 0..4 {
            let v: Vec<f32> = (0..params.len())
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect();
            // ReLU kinks and PAV block changes make the loss piecewise smooth:
            // take the best of a few step sizes.
            let fds: Vec<f64> = [1e-3f32, 3e-4, 1e-4]
                .iter()
                .map(|&h| {
                    let shifted = |sign: f32| -> Vec<f32> {
                        params
                            .iter()
                            .zip(&v)
                            .map(|(p, d)| p + sign * h * d)
                            .collect()
                    };
                    let lp = engine.loss_grad(&shifted(1.0), &picks).0;
                    let lm = engine.loss_grad(&shifted(-1.0), &picks).0;
                    (lp - lm) / (2.0 * h as f64)
                })
                .collect();
            let an: f64 = grad
                .iter()
                .zip(&v)
                .map(|(g, d)| (*g as f64) * (*d as f64))
                .sum();
            let fd = fds
                .iter()
                .copied()
                .min_by(|a, b| (a - an).abs().total_cmp(&(b - an).abs()))
                .unwrap();
            assert!(
                (fd - an).abs() <= 2e-2 * an.abs().max(1e-2),
                "{loss:?} {kind:?} leaky/tanh {leaky_tanh} trial {trial}: finite difference {fd}, gradient {an}"
            );
        }
    }
}

#[test]
fn batch_scaled_rmse_ignores_the_output_scale_and_descends() {
    let ds = synthetic(24, 4, 1, true);
    let cfg = TrainConfig {
        loss: Loss::RmseScaled,
        eps: 0.3,
        hidden: vec![6, 5],
        ..TrainConfig::default()
    };
    let (mean, inv) = normalization(&ds, false);
    let x = inputs(&ds, false, &mean, &inv);
    let shape = MlpShape::new(7, &[6, 5]).unwrap();
    let sampler = Sampler::new(&ds.ratings, 4, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut picks = Vec::new();
    sampler.sample(&mut rng, 5, &mut picks);
    let params = r4_train::train::net::init_params(&shape, &mut rng);
    let mut engine = StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), 1).unwrap();
    let (loss, g) = engine.loss_grad(&params, &picks);
    let grad = g.to_vec();
    assert!(loss.is_finite() && loss > 0.0);
    assert!(grad.iter().any(|&v| v != 0.0));
    // Scaling the output layer by 4 scales every return by 4: the loss and
    // the gradient of the hidden layers stay (the scale is detached).
    let out = shape.layer(2).unwrap();
    let mut scaled = params.clone();
    for v in &mut scaled[out.offset..] {
        *v *= 4.0;
    }
    let (loss4, g4) = engine.loss_grad(&scaled, &picks);
    assert!((loss4 - loss).abs() <= 1e-6 * loss, "{loss4} vs {loss}");
    for (a, b) in grad[..out.offset].iter().zip(&g4[..out.offset]) {
        assert!((a - b).abs() <= 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
    }
    // A small step against the gradient lowers the loss.
    let step: Vec<f32> = params
        .iter()
        .zip(&grad)
        .map(|(p, g)| p - 1e-3 * g)
        .collect();
    assert!(engine.loss_grad(&step, &picks).0 < loss);
}

#[test]
fn rmse_bt_step_is_the_rank_loss_plus_bradley_terry() {
    let ds = synthetic(24, 4, 1, true);
    let (mean, inv) = normalization(&ds, false);
    let x = inputs(&ds, false, &mean, &inv);
    let shape = MlpShape::new(7, &[6, 5]).unwrap();
    let sampler = Sampler::new(&ds.ratings, 4, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut picks = Vec::new();
    sampler.sample(&mut rng, 5, &mut picks);
    let params = r4_train::train::net::init_params(&shape, &mut rng);
    let step = |loss, pair_weight| {
        let cfg = TrainConfig {
            loss,
            pair_weight,
            hidden: vec![6, 5],
            ..TrainConfig::default()
        };
        let mut engine = StepEngine::new(shape, &ds, &x, &cfg, sampler.targets(), 1).unwrap();
        let (l, g) = engine.loss_grad(&params, &picks);
        (l, g.to_vec())
    };
    let (rank, g_rank) = step(Loss::Rmse, 1.0);
    let (bt, g_bt) = step(Loss::BradleyTerry, 1.0);
    assert!(rank > 0.0 && bt > 0.0);
    // `pair_weight` w: rMSE + w · Bradley–Terry, and at 0 rMSE bit for bit.
    for w in [1.0, 0.25, 3.0, 0.0] {
        let (both, g_both) = step(Loss::RmseBt, w);
        assert!(
            (both - (rank + w * bt)).abs() <= 1e-9 * both,
            "w {w}: {both} vs {rank} + {w} × {bt}"
        );
        for ((a, r), b) in g_both.iter().zip(&g_rank).zip(&g_bt) {
            assert!(
                (a - (r + w as f32 * b)).abs() <= 1e-5 * (1.0 + a.abs()),
                "w {w}: {a} vs {r} + {w} × {b}"
            );
        }
        if w == 0.0 {
            assert_eq!(both.to_bits(), rank.to_bits());
            assert!(
                g_both
                    .iter()
                    .zip(&g_rank)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
    }
}

fn tiny(threads: usize, seed: u64) -> TrainConfig {
    TrainConfig {
        steps: 30,
        batch: 8,
        hidden: vec![12, 12],
        ensemble: 2,
        threads,
        seed,
        val_frac: 0.2,
        eval_every: 10,
        ..TrainConfig::default()
    }
}

#[test]
fn same_seed_same_data_same_threads_give_the_same_model() {
    let ds = synthetic(60, 4, 2, true);
    for threads in [1, 2] {
        let a = train(&tiny(threads, 7), &ds, None, &|_, _, _| {}).unwrap();
        let b = train(&tiny(threads, 7), &ds, None, &|_, _, _| {}).unwrap();
        assert_eq!(
            r4_infer::encode(&a.parts()).unwrap(),
            r4_infer::encode(&b.parts()).unwrap(),
            "threads {threads}"
        );
        let c = train(&tiny(threads, 8), &ds, None, &|_, _, _| {}).unwrap();
        assert_ne!(
            a.params, c.params,
            "a different seed gives a different model"
        );
    }
    // Single-member training with one thread per row chunk count is also stable.
    let cfg = TrainConfig {
        ensemble: 1,
        ..tiny(2, 1)
    };
    let a = train(&cfg, &ds, None, &|_, _, _| {}).unwrap();
    let b = train(&cfg, &ds, None, &|_, _, _| {}).unwrap();
    assert_eq!(a.params, b.params);
}

#[test]
fn bad_configurations_are_refused() {
    let ds = synthetic(20, 4, 3, false);
    let bad = [
        TrainConfig {
            steps: 0,
            ..TrainConfig::default()
        },
        TrainConfig {
            batch: 0,
            ..TrainConfig::default()
        },
        TrainConfig {
            lr: f32::NAN,
            ..TrainConfig::default()
        },
        TrainConfig {
            eps: 0.0,
            ..TrainConfig::default()
        },
        TrainConfig {
            gamma: 1.5,
            ..TrainConfig::default()
        },
        TrainConfig {
            hidden: vec![10; 5],
            ..TrainConfig::default()
        },
        TrainConfig {
            hidden: vec![0],
            ..TrainConfig::default()
        },
        TrainConfig {
            ensemble: 0,
            ..TrainConfig::default()
        },
        TrainConfig {
            per_class: 100,
            ..TrainConfig::default()
        },
        TrainConfig {
            val_frac: 1.0,
            ..TrainConfig::default()
        },
        TrainConfig {
            loss: Loss::RmseBt,
            pair_weight: -1.0,
            ..TrainConfig::default()
        },
        // A pairwise weight for a loss without a pairwise term.
        TrainConfig {
            loss: Loss::Rmse,
            pair_weight: 2.0,
            ..TrainConfig::default()
        },
    ];
    // Each refusal names what is wrong, in the field's own words.
    let names = [
        "steps",
        "batch",
        "lr",
        "eps",
        "gamma",
        "hidden",
        "hidden",
        "ensemble",
        "per class",
        "val_frac",
        "pair_weight",
        "pair_weight` has no effect without a loss with a pairwise term",
    ];
    assert_eq!(bad.len(), names.len());
    for (cfg, name) in bad.iter().zip(names) {
        let e = train(cfg, &ds, None, &|_, _, _| {})
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
    let other = synthetic(20, 4, 3, false).subset(&[0, 1, 2, 3]);
    let mut wrong = other.clone();
    wrong.obs_dim = 4;
    wrong.obs.truncate(wrong.total_steps() * 4);
    let e = train(&tiny(1, 0), &ds, Some(&wrong), &|_, _, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("observation") || e.contains("obs"), "{e}");
}

#[test]
#[ignore = "statistical: run in release (scripts/test.sh)"]
fn learns_a_realizable_reward_and_orders_held_out_trajectories() {
    let train_ds = synthetic(400, 4, 10, false);
    let test_ds = synthetic(300, 4, 11, false);
    // Linear reward: in the model class.
    let cfg = TrainConfig {
        hidden: vec![],
        ensemble: 1,
        steps: 1500,
        lr: 3e-3,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &train_ds, Some(&test_ds), &|_, _, _| {}).unwrap();
    let x = inputs(&test_ds, false, &t.input_mean, &t.input_inv_std);
    let pred = predict_returns(&t.shape(), &t.params, &test_ds, &x, 1.0);
    let tau = kendall_tau_b(&pred, test_ds.true_return.as_ref().unwrap()).unwrap();
    assert!(tau > 0.95, "linear: held-out tau-b {tau}");
    // A nonlinear reward with the default MLP ensemble.
    let train_ds = synthetic(400, 4, 12, true);
    let test_ds = synthetic(300, 4, 13, true);
    let cfg = TrainConfig {
        steps: 1500,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &train_ds, None, &|_, _, _| {}).unwrap();
    let x = inputs(&test_ds, false, &t.input_mean, &t.input_inv_std);
    let p = t.shape().param_count();
    let mut pred = vec![0.0; test_ds.len()];
    for k in 0..t.spec.members as usize {
        let r = predict_returns(&t.shape(), &t.params[k * p..(k + 1) * p], &test_ds, &x, 1.0);
        pred.iter_mut().zip(r).for_each(|(a, b)| *a += b);
    }
    let tau = kendall_tau_b(&pred, test_ds.true_return.as_ref().unwrap()).unwrap();
    assert!(tau > 0.85, "nonlinear: held-out tau-b {tau}");
}

#[test]
fn held_out_split_keeps_the_best_checkpoint_and_stops_early() {
    let ds = synthetic(80, 4, 5, true);
    let cfg = TrainConfig {
        steps: 200,
        batch: 8,
        hidden: vec![8],
        ensemble: 1,
        val_frac: 0.25,
        eval_every: 10,
        patience: Some(3),
        lr: 1e-2,
        ..TrainConfig::default()
    };
    let t = train(&cfg, &ds, Some(&ds), &|_, _, _| {}).unwrap();
    assert_eq!(t.val_trajectories, 20);
    assert_eq!(t.train_trajectories, 60);
    let best = t.best_step[0];
    let evals: Vec<_> = t.history.iter().filter(|e| e.val.is_some()).collect();
    assert!(!evals.is_empty() && evals.iter().all(|e| e.test.is_some()));
    // The kept step has the best validation accuracy seen (first one on ties).
    let top = evals
        .iter()
        .map(|e| e.val.unwrap().pairwise_accuracy.unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    let kept = evals
        .iter()
        .find(|e| e.step == best)
        .expect("kept step was evaluated");
    assert_eq!(kept.val.unwrap().pairwise_accuracy.unwrap(), top);
    // Patience: training stopped at most 3 evaluations after the best one.
    let last = evals.last().unwrap().step;
    assert!(last <= best + 3 * 10, "stopped at {last}, best {best}");
}

#[test]
fn predicted_order_targets_cost_only_cross_class_misorders_and_have_the_gradient() {
    use r4_train::train::WithinClass;
    let ds = synthetic(24, 4, 1, true);
    let (mean, inv) = normalization(&ds, false);
    let x = inputs(&ds, false, &mean, &inv);
    let base = TrainConfig {
        eps: 3.0,
        hidden: vec![6, 5],
        per_class: 2,
        ..TrainConfig::default()
    };
    let predicted = TrainConfig {
        within_class: WithinClass::Predicted,
        ..base.clone()
    };
    let shape = base.shape(7).unwrap();
    let sampler = Sampler::new(&ds.ratings, 4, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut picks = Vec::new();
    sampler.sample(&mut rng, 5, &mut picks);
    let params = r4_train::train::net::init_params(&shape, &mut rng);
    let mut mid = StepEngine::new(shape, &ds, &x, &base, sampler.targets(), 1).unwrap();
    let mut pred = StepEngine::new(shape, &ds, &x, &predicted, sampler.targets(), 2).unwrap();
    let (l_mid, _) = mid.loss_grad(&params, &picks);
    let (l_pred, g) = pred.loss_grad(&params, &picks);
    let grad = g.to_vec();
    assert!(l_pred.is_finite() && l_pred != l_mid, "{l_pred} vs {l_mid}");
    // The targets are piecewise constant in the parameters (detached): the
    // gradient is the loss's derivative away from within-class ties.
    for _ in 0..3 {
        let v: Vec<f32> = (0..params.len())
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect();
        let h = 3e-4f32;
        let at =
            |s: f32| -> Vec<f32> { params.iter().zip(&v).map(|(p, d)| p + s * h * d).collect() };
        let fd = (pred.loss_grad(&at(1.0), &picks).0 - pred.loss_grad(&at(-1.0), &picks).0)
            / (2.0 * h as f64);
        let an: f64 = grad
            .iter()
            .zip(&v)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum();
        assert!((fd - an).abs() <= 2e-2 * an.abs().max(1e-2), "{fd} vs {an}");
    }
    // Refused where it means nothing.
    let bad = TrainConfig {
        per_class: 1,
        ..predicted.clone()
    };
    assert_eq!(bad.validate().unwrap_err().field(), "within_class");
    let bad = TrainConfig {
        loss: Loss::BradleyTerry,
        ..predicted
    };
    assert_eq!(bad.validate().unwrap_err().field(), "within_class");
}
