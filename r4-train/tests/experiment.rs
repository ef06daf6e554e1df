//! Experiments: noise and re-rating invariants, and deterministic tiny runs
//! that write their CSV and SVG.
#![cfg(feature = "plot")]

use r4_train::data::Dataset;
use r4_train::experiment::{
    self, Method, NoiseModel, Task, add_noise, rerate, summarize, swap_noise, write_csv,
    write_summary_csv,
};
use r4_train::plot::write_experiment_svg;
use r4_train::train::{
    Choice, Knob, OUTPUT_CHOICES, Progress, Scored, Search, SearchError, TrainConfig, best_of,
};

mod common;

/// The one scorer on the single split `cfg.seed` makes.
fn one_split(
    cfg: &TrainConfig,
    ds: &Dataset,
    knob: Knob,
    grid: &[f64],
    each: &mut dyn FnMut(f64, f64),
) -> Result<Vec<(f64, f64)>, SearchError> {
    r4_train::train::validation_scores(
        cfg,
        ds,
        knob,
        grid,
        std::num::NonZeroUsize::MIN,
        &|_, _, _| {},
        &mut |_, v, a| each(v, a),
        &std::sync::atomic::AtomicBool::new(false),
    )
}

/// `search` run for the training `cfg` on `ds`.
fn choose_l2(
    cfg: &TrainConfig,
    ds: &Dataset,
    search: &Search,
    progress: Progress<'_>,
    each: &mut dyn FnMut(&Scored),
    stop: &std::sync::atomic::AtomicBool,
) -> Result<Choice, SearchError> {
    search.run(cfg, ds, progress, each, stop)
}

fn tiny() -> TrainConfig {
    TrainConfig {
        steps: 6,
        batch: 4,
        hidden: vec![8],
        ..TrainConfig::paper()
    }
}

#[test]
fn noise_moves_the_stated_fraction_to_neighbouring_classes() {
    let (ds, _) = r4_train::sim::arm::generate(101, 4, 3);
    for eta in [0.0, 0.1, 0.5, 0.8, 1.0] {
        let noisy = add_noise(&ds, eta, 9);
        let moved: Vec<(u32, u32)> = ds
            .ratings
            .iter()
            .zip(&noisy.ratings)
            .filter(|(a, b)| a != b)
            .map(|(&a, &b)| (a, b))
            .collect();
        assert_eq!(moved.len(), (eta * 101.0_f64).round() as usize, "η {eta}");
        for (a, b) in moved {
            assert_eq!(a.abs_diff(b), 1);
            assert!(b < 4);
        }
        assert_eq!(noisy.obs, ds.obs);
        assert_eq!(noisy.true_return, ds.true_return);
    }
    assert_eq!(add_noise(&ds, 0.3, 1), add_noise(&ds, 0.3, 1));
    assert_ne!(
        add_noise(&ds, 0.3, 1).ratings,
        add_noise(&ds, 0.3, 2).ratings
    );
}

#[test]
fn swap_noise_keeps_class_sizes_and_swaps_neighbours_only() {
    let (ds, _) = r4_train::sim::arm::generate(101, 4, 3);
    for eta in [0.0, 0.1, 0.5, 0.8] {
        let noisy = swap_noise(&ds, eta, 9);
        assert_eq!(noisy.class_counts(), ds.class_counts(), "η {eta}");
        let changed: Vec<(u32, u32)> = ds
            .ratings
            .iter()
            .zip(&noisy.ratings)
            .filter(|(a, b)| a != b)
            .map(|(&a, &b)| (a, b))
            .collect();
        // At most two labels per swap change, and none at η = 0.
        assert!(changed.len() <= 2 * (eta * 101.0_f64).floor() as usize);
        if eta == 0.0 {
            assert!(changed.is_empty());
        } else {
            assert!(!changed.is_empty());
        }
        assert_eq!(noisy.obs, ds.obs);
    }
    // One swap moves exactly two labels, between neighbouring classes.
    let one = swap_noise(&ds, 1.0 / 101.0, 4);
    let changed: Vec<(u32, u32)> = ds
        .ratings
        .iter()
        .zip(&one.ratings)
        .filter(|(a, b)| a != b)
        .map(|(&a, &b)| (a, b))
        .collect();
    assert_eq!(changed.len(), 2);
    assert_eq!(changed[0].0.abs_diff(changed[0].1), 1);
    assert_eq!((changed[0].0, changed[0].1), (changed[1].1, changed[1].0));
    assert_eq!(swap_noise(&ds, 0.3, 1), swap_noise(&ds, 0.3, 1));
    assert_eq!(NoiseModel::Swap.apply(&ds, 0.3, 1), swap_noise(&ds, 0.3, 1));
    assert_eq!(NoiseModel::Move.apply(&ds, 0.3, 1), add_noise(&ds, 0.3, 1));
}

#[test]
fn rerating_fills_classes_by_return_quantiles() {
    let (ds, _) = r4_train::sim::arm::generate(96, 4, 5);
    let tr = ds.true_return.clone().unwrap();
    for n in [2, 3, 6, 8] {
        let r = rerate(&ds, n).unwrap();
        assert_eq!(r.num_classes, n);
        let mut counts = vec![0usize; n];
        for &c in &r.ratings {
            counts[c as usize] += 1;
        }
        assert!(counts.iter().all(|&c| c == 96 / n), "{counts:?}");
        // Ordered by the true return.
        for i in 0..96 {
            for j in 0..96 {
                if tr[i] < tr[j] {
                    assert!(r.ratings[i] <= r.ratings[j]);
                }
            }
        }
    }
    assert!(rerate(&ds, 1).is_err());
    let mut no_truth = ds.clone();
    no_truth.true_return = None;
    assert!(rerate(&no_truth, 3).is_err());
}

#[test]
fn tiny_experiments_are_deterministic_and_write_files() {
    let tasks = [Task::arm_sized(40, 30, 1)];
    let base = tiny();
    let methods = [
        Method::r4_pav(&base),
        Method::r4_sinkhorn(&base),
        Method::rbrl(&base),
        Method::bt(&base),
    ];
    let quiet = |_: experiment::Event<'_>| {};
    let a = experiment::baselines(&tasks, &methods, &[0, 1], 2, &quiet).unwrap();
    let b = experiment::baselines(&tasks, &methods, &[0, 1], 1, &quiet).unwrap();
    assert_eq!(a.len(), 8);
    let tacs = |r: &[experiment::Row]| r.iter().map(|x| x.tac.to_bits()).collect::<Vec<_>>();
    assert_eq!(tacs(&a), tacs(&b), "thread count changed the results");
    assert!(a.iter().all(|r| (-1.0..=1.0).contains(&r.tac)));
    let noise = experiment::noise(
        &tasks,
        &methods[..1],
        experiment::NoiseModel::Swap,
        &[0.0, 0.5],
        &[0],
        2,
        &quiet,
    )
    .unwrap();
    assert_eq!(
        noise.iter().map(|r| r.x).collect::<Vec<_>>(),
        vec![0.0, 0.5]
    );
    let classes = experiment::classes(&tasks, &methods[2..3], &[2, 3], &[0], 2, &quiet).unwrap();
    assert_eq!(classes.len(), 2);
    let sums = summarize(&a);
    assert_eq!(sums.len(), 4);
    assert!(
        sums.iter()
            .all(|s| s.runs == 2 && s.min <= s.mean && s.mean <= s.max)
    );
    let tmp = common::tempdir();
    let dir = tmp.path();
    write_csv(&dir.join("runs.csv"), &a).unwrap();
    write_summary_csv(&dir.join("sum.csv"), &sums).unwrap();
    write_experiment_svg(&dir.join("b.svg"), "baselines", None, &sums).unwrap();
    write_experiment_svg(&dir.join("n.svg"), "noise", Some("η"), &summarize(&noise)).unwrap();
    let csv = std::fs::read_to_string(dir.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    assert!(
        csv.starts_with("experiment,task,method,x,seed,tac,eps,l2,seconds,cpu_seconds,output\n")
    );
    // Each run's own CPU time, where the platform reports it (Linux does).
    if experiment::thread_cpu_seconds().is_some() {
        for r in &a {
            let cpu = r.cpu_seconds.expect("Linux reports a thread's CPU time");
            assert!(cpu.is_finite() && cpu >= 0.0, "{r:?}");
        }
        for line in csv.lines().skip(1) {
            let mut fields = line.rsplit(',');
            assert_eq!(fields.next(), Some(""), "no output chosen: {line}");
            let cpu: f64 = fields.next().unwrap().parse().unwrap();
            assert!(cpu >= 0.0, "{line}");
        }
    }
    for f in ["b.svg", "n.svg"] {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("test TAC"));
    }
}

/// The settings a run of `m` with `seed` trains with (one thread, as every
/// experiment run).
fn run_cfg(m: &Method, seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        threads: 1,
        ..m.cfg().clone()
    }
}

#[test]
fn l2_tuned_methods_choose_lambda_on_the_training_data_only() {
    let mut tasks = vec![Task::arm_sized(48, 30, 3)];
    let base = tiny();
    let grid = [0.0, 1e-2, 1.0];
    let methods = [Method::r4_pav(&base).tuned_l2(&grid)];
    assert_eq!(methods[0].name, "r4-pav-l2-tuned");
    let quiet = |_: experiment::Event<'_>| {};
    let a = experiment::baselines(&tasks, &methods, &[0, 1], 2, &quiet).unwrap();
    for r in &a {
        assert_eq!(r.eps, None, "an L2-tuned run keeps its ε");
        let l2 = r.l2.expect("a tuned run records its λ");
        assert!(grid.contains(&l2));
        let cfg = run_cfg(&methods[0], r.seed);
        let (want, _) = experiment::choose(&cfg, &tasks[0].train, Knob::L2, &grid).unwrap();
        assert_eq!(l2, want);
        // The run trained with the chosen λ: its TAC is that of a plain run
        // at that λ.
        let fixed = TrainConfig { l2, ..cfg };
        let (tac, _) = experiment::run_one(&fixed, &tasks[0].train, &tasks[0].test).unwrap();
        assert_eq!(r.tac, tac);
    }
    // A penalty that large ruins the fit, so the validation split must
    // prefer something else.
    let long = TrainConfig {
        steps: 300,
        seed: 0,
        threads: 1,
        ..methods[0].cfg().clone()
    };
    let (v, _) = experiment::choose(&long, &tasks[0].train, Knob::L2, &[1e3, 0.0]).unwrap();
    assert_eq!(v, 0.0);
    let truth = tasks[0].test.true_return.as_mut().unwrap();
    truth.reverse();
    let b = experiment::baselines(&tasks, &methods, &[0, 1], 1, &quiet).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.l2, y.l2);
    }
}

#[test]
fn tuned_methods_choose_eps_on_the_training_data_only() {
    let mut tasks = vec![Task::arm_sized(48, 30, 2)];
    let base = tiny();
    let grid = [0.05, 0.5];
    let methods = [Method::r4_ot(&base, 0.1).tuned(&grid)];
    assert_eq!(methods[0].name, "r4-ot-tuned");
    let quiet = |_: experiment::Event<'_>| {};
    let a = experiment::baselines(&tasks, &methods, &[0, 1], 2, &quiet).unwrap();
    for r in &a {
        let eps = r.eps.expect("a tuned run records its ε");
        assert!(grid.contains(&eps));
        // The choice is the one choose_eps makes on the training set alone.
        let cfg = run_cfg(&methods[0], r.seed);
        let (want, acc) = experiment::choose_eps(&cfg, &tasks[0].train, &grid).unwrap();
        assert_eq!(eps, want);
        assert!((0.0..=1.0).contains(&acc));
    }
    // Scrambling the test set's true returns changes TAC but never the choice.
    let truth = tasks[0].test.true_return.as_mut().unwrap();
    truth.reverse();
    let b = experiment::baselines(&tasks, &methods, &[0, 1], 1, &quiet).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.eps, y.eps);
    }
    assert!(matches!(
        experiment::choose_eps(&base, &tasks[0].train, &[]),
        Err(experiment::ExperimentError::EmptyGrid)
    ));
}

#[test]
fn validation_scores_report_every_candidate_and_refuse_splits_without_pairs() {
    let task = Task::arm_sized(48, 30, 4);
    let cfg = TrainConfig {
        threads: 1,
        ..tiny()
    };
    let grid = [0.1, 0.0, 1e-2];
    let mut seen = Vec::new();
    let scores = one_split(&cfg, &task.train, Knob::L2, &grid, &mut |v, a| {
        seen.push((v, a))
    })
    .unwrap();
    // In grid order, each reported as it finished, and choose picks from them.
    assert_eq!(seen, scores);
    assert_eq!(scores.iter().map(|s| s.0).collect::<Vec<_>>(), grid);
    assert!(scores.iter().all(|s| (0.0..=1.0).contains(&s.1)));
    let chosen = experiment::choose(&cfg, &task.train, Knob::L2, &grid).unwrap();
    assert_eq!(Some(chosen), best_of(&scores));
    assert!(matches!(
        one_split(&cfg, &task.train, Knob::L2, &[], &mut |_, _| {}),
        Err(SearchError::EmptyGrid)
    ));
    // Two trajectories a class leave none for the validation split.
    let few: Vec<usize> = (0..task.train.num_classes)
        .flat_map(|c| {
            task.train
                .ratings
                .iter()
                .enumerate()
                .filter(move |(_, r)| **r as usize == c)
                .map(|(i, _)| i)
                .take(2)
        })
        .collect();
    let small = task.train.subset(&few);
    let mut called = false;
    let e = one_split(&cfg, &small, Knob::L2, &grid, &mut |_, _| called = true);
    assert!(matches!(e, Err(SearchError::NoValidation { .. })), "{e:?}");
    assert!(!called, "refused before any training");
}

#[test]
fn pooled_methods_choose_one_lambda_per_task_from_every_seeds_split() {
    let mut tasks = vec![Task::arm_sized(48, 30, 5)];
    let grid = [0.0, 1e-2, 1.0];
    let methods = [Method::r4_pav(&tiny()).pooled_l2(&grid)];
    let quiet = |_: experiment::Event<'_>| {};
    let seeds = [0, 1, 2];
    // What it reports: every validation training, the choice, then the runs.
    let events = std::sync::Mutex::new(Vec::new());
    let record = |e: experiment::Event<'_>| {
        let tag = match e {
            experiment::Event::Search {
                done, total, value, ..
            } => format!("search {done}/{total} {value}"),
            experiment::Event::Chosen { value, splits, .. } => format!("chosen {value} {splits}"),
            experiment::Event::Run { done, total, .. } => format!("run {done}/{total}"),
        };
        events.lock().unwrap().push(tag);
    };
    let a = experiment::baselines(&tasks, &methods, &seeds, 2, &record).unwrap();
    let events = events.into_inner().unwrap();
    let searches = grid.len() * seeds.len();
    assert_eq!(events.len(), searches + 1 + seeds.len(), "{events:?}");
    assert!(events[..searches].iter().all(|e| e.starts_with("search ")));
    let last = format!("search {searches}/{searches} ");
    assert!(events[..searches].iter().any(|e| e.starts_with(&last)));
    assert!(events[searches + 1..].iter().all(|e| e.starts_with("run ")));
    // The choice by hand: accuracies summed over the seeds' own splits.
    let mut sum = vec![0.0; grid.len()];
    for &seed in &seeds {
        let cfg = run_cfg(&methods[0], seed);
        let s = one_split(&cfg, &tasks[0].train, Knob::L2, &grid, &mut |_, _| {}).unwrap();
        for (t, (_, acc)) in sum.iter_mut().zip(s) {
            *t += acc;
        }
    }
    let pooled: Vec<(f64, f64)> = grid.iter().cloned().zip(sum).collect();
    let (want, _) = best_of(&pooled).unwrap();
    // `r4 train --l2-splits 3` for seed 0 scores the same splits: the same
    // means, so the same choice.
    let over_splits = r4_train::train::validation_scores(
        &run_cfg(&methods[0], 0),
        &tasks[0].train,
        Knob::L2,
        &grid,
        std::num::NonZeroUsize::new(seeds.len()).unwrap(),
        &|_, _, _| {},
        &mut |_, _, _| {},
        &std::sync::atomic::AtomicBool::new(false),
    )
    .unwrap();
    for ((v, mean), (w, sum)) in over_splits.iter().zip(&pooled) {
        assert_eq!((*v, *mean), (*w, sum / seeds.len() as f64));
    }
    assert_eq!(best_of(&over_splits).unwrap().0, want);
    assert_eq!(events[searches], format!("chosen {want} {}", seeds.len()));
    assert_eq!(a.len(), seeds.len());
    for r in &a {
        assert_eq!(
            r.l2,
            Some(want),
            "every seed trains with the task's one choice"
        );
        let fixed = TrainConfig {
            l2: want,
            ..run_cfg(&methods[0], r.seed)
        };
        let (tac, _) = experiment::run_one(&fixed, &tasks[0].train, &tasks[0].test).unwrap();
        assert_eq!(r.tac, tac);
    }
    // The test set never moves the choice.
    tasks[0].test.true_return.as_mut().unwrap().reverse();
    let b = experiment::baselines(&tasks, &methods, &seeds, 1, &quiet).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.l2, y.l2);
    }
}

#[test]
fn joint_methods_choose_the_output_and_lambda_that_r4_train_would() {
    use r4_infer::OutputActivation;
    let mut tasks = vec![Task::arm_sized(48, 30, 6)];
    let grid = [0.01, 0.1];
    let outputs = OUTPUT_CHOICES;
    let methods = [Method::r4_bt(&tiny()).joint(&grid, &outputs)];
    let seeds = [0, 1, 2];
    let events = std::sync::Mutex::new(Vec::new());
    let record = |e: experiment::Event<'_>| {
        let tag = match e {
            experiment::Event::Search {
                seed,
                value,
                output,
                total,
                ..
            } => format!(
                "search {seed} {} {value} of {total}",
                output.unwrap().name()
            ),
            experiment::Event::Chosen { value, output, .. } => {
                format!("chosen {} {value}", output.unwrap().name())
            }
            experiment::Event::Run { .. } => "run".into(),
        };
        events.lock().unwrap().push(tag);
    };
    let a = experiment::baselines(&tasks, &methods, &seeds, 2, &record).unwrap();
    let events = events.into_inner().unwrap();
    let searches = grid.len() * outputs.len() * seeds.len();
    assert_eq!(events.len(), searches + 1 + seeds.len(), "{events:?}");
    // Each seed's candidates in the order ties are broken: the outputs, each
    // over the grid.
    for seed in seeds {
        let mine: Vec<&String> = events[..searches]
            .iter()
            .filter(|e| e.starts_with(&format!("search {seed} ")))
            .collect();
        let want: Vec<String> = outputs
            .iter()
            .flat_map(|o| grid.map(|l| format!("search {seed} {} {l} of {searches}", o.name())))
            .collect();
        assert_eq!(mine, want.iter().collect::<Vec<_>>());
    }
    // `r4 train`'s search with as many splits as seeds, from seed 0, scores
    // the same splits: the same choice.
    let search = Search {
        grid: grid.to_vec(),
        splits: std::num::NonZeroUsize::new(seeds.len()).unwrap(),
        members: None,
        fallback: None,
        outputs: outputs.to_vec(),
        budget: 1.0,
        margin: 0.0,
        keep: 0,
        outputs_on_equal_lengths: true,
    };
    // `r4 train`'s choice for `m` with `seed` under `search`.
    let train_choice = |m: &Method, seed: u64, search: &Search| {
        let never = std::sync::atomic::AtomicBool::new(false);
        let cfg = run_cfg(m, seed);
        choose_l2(
            &cfg,
            &tasks[0].train,
            search,
            &|_, _, _| {},
            &mut |_| {},
            &never,
        )
        .unwrap()
    };
    let c = train_choice(&methods[0], 0, &search);
    let output = c.output.unwrap();
    assert_eq!(
        events[searches],
        format!("chosen {} {}", output.name(), c.l2)
    );
    for r in &a {
        assert_eq!((r.l2, r.output), (Some(c.l2), Some(output)), "{r:?}");
        // Trained with that pair: a plain run with it gives the same TAC.
        let fixed = c.apply(&run_cfg(&methods[0], r.seed));
        let (tac, _) = experiment::run_one(&fixed, &tasks[0].train, &tasks[0].test).unwrap();
        assert_eq!(r.tac, tac);
    }
    let line = experiment::csv_line(&a[0]);
    assert!(line.ends_with(&format!(",{}\n", output.name())), "{line}");
    // A per-run search over outputs chooses what that seed's own split says.
    let mut per_run = Method::r4_bt(&tiny()).tuned_l2(&grid);
    per_run.recipe.search.as_mut().unwrap().outputs = outputs.to_vec();
    let b = experiment::baselines(&tasks, &[per_run.clone()], &[1], 1, &|_| {}).unwrap();
    let one = Search {
        splits: std::num::NonZeroUsize::MIN,
        ..search.clone()
    };
    let c1 = train_choice(&per_run, 1, &one);
    assert_eq!((b[0].l2, b[0].output), (Some(c1.l2), c1.output));
    // The test set never moves the choice.
    tasks[0].test.true_return.as_mut().unwrap().reverse();
    let again = experiment::baselines(&tasks, &methods, &seeds, 1, &|_| {}).unwrap();
    for (x, y) in a.iter().zip(&again) {
        assert_eq!((x.l2, x.output), (y.l2, y.output));
    }
    // Outputs that cannot be searched are refused before any training (an
    // output choice without a λ search cannot be written: outputs live in
    // the recipe's search).
    let twice = Method::bt(&tiny()).joint(&grid, &[OutputActivation::Linear; 2]);
    let e = experiment::baselines(&tasks, &[twice], &[0], 1, &|_| {});
    assert!(
        matches!(e, Err(experiment::ExperimentError::Outputs { .. })),
        "{e:?}"
    );
}

#[test]
fn a_search_on_single_models_chooses_for_the_whole_ensemble() {
    let tasks = vec![Task::arm_sized(48, 30, 5)];
    let grid = [0.0, 1e-2, 1.0];
    let pair = TrainConfig {
        ensemble: 2,
        ..tiny()
    };
    let seeds = [0, 1];
    let quiet = |_: experiment::Event<'_>| {};
    // Pooled and per-run choices, each searched on single models for a
    // 2-member method, beside the same searches of the 1-member method.
    let methods = [
        Method::r4_pav(&pair).pooled_l2(&grid).searched_with(1),
        Method::bt(&pair).tuned_l2(&grid).searched_with(1),
    ];
    let singles = [
        Method::r4_pav(&tiny()).pooled_l2(&grid),
        Method::bt(&tiny()).tuned_l2(&grid),
    ];
    let a = experiment::baselines(&tasks, &methods, &seeds, 2, &quiet).unwrap();
    let b = experiment::baselines(&tasks, &singles, &seeds, 2, &quiet).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((&x.method, x.seed), (&y.method, y.seed));
        assert_eq!(x.l2, y.l2, "the same validation trainings, the same choice");
        // The chosen λ trains both members.
        let m = methods.iter().find(|m| m.name == x.method).unwrap();
        let fixed = TrainConfig {
            l2: x.l2.unwrap(),
            ..run_cfg(m, x.seed)
        };
        assert_eq!(fixed.ensemble, 2);
        let (tac, _) = experiment::run_one(&fixed, &tasks[0].train, &tasks[0].test).unwrap();
        assert_eq!(x.tac, tac);
    }
}

/// The default λ search refuses what its final training would refuse before
/// it trains anything, and scores every candidate on every split otherwise.
#[test]
fn l2_search_refuses_the_final_training_first() {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
    let never = AtomicBool::new(false);
    let steps = AtomicUsize::new(0);
    // The default's output choice, scored although the arm's rollouts all
    // have one length (`default_search_chooses_the_output_where_lengths_differ`).
    let search = Search {
        outputs_on_equal_lengths: true,
        ..Search::default()
    };
    // Groups too large for the final training: refused, no step taken.
    let bad = TrainConfig {
        per_class: 100,
        ..tiny()
    };
    let r = choose_l2(
        &bad,
        &ds,
        &search,
        &|_, _, _| {
            steps.fetch_add(1, Ordering::Relaxed);
        },
        &mut |_| {},
        &never,
    );
    assert!(
        matches!(
            r,
            Err(SearchError::Train(
                r4_train::train::TrainError::GroupTooLarge { .. }
            ))
        ),
        "{r:?}"
    );
    assert_eq!(steps.load(Ordering::Relaxed), 0);
    // A usable one: 2 outputs × 2 λ × 2 splits, single-member trainings of
    // a quarter of the steps, each scored once, then the best 2 candidates'
    // 4 on to half the steps, scored again.
    let mut scored = Vec::new();
    let c = choose_l2(
        &TrainConfig {
            ensemble: 3,
            ..tiny()
        },
        &ds,
        &search,
        &|_, _, _| {
            steps.fetch_add(1, Ordering::Relaxed);
        },
        &mut |s| scored.push((s.split, s.l2, s.output)),
        &never,
    )
    .unwrap();
    assert_eq!(scored.len(), 8 + 4);
    assert!(scored.iter().all(|s| s.2.is_some()));
    let [first, full] = search.rung_steps(tiny().steps)[..] else {
        panic!("the default search halves")
    };
    assert_eq!(
        (first, full),
        (1, 3),
        "half of 3 validation steps, at least 1"
    );
    assert_eq!(
        steps.load(Ordering::Relaxed),
        8 * first + 4 * (full - first)
    );
    assert_eq!(steps.load(Ordering::Relaxed), search.steps(&tiny(), &ds));
    assert_eq!(c.report["members"], 1);
    assert!(c.skipped.is_none() && c.accuracy.is_some());
    assert_eq!(c.report["chosen_output"], c.output.unwrap().name());
    assert_eq!(search.trainings(&ds), 8);
}

/// A search over outputs scores each output's λ grid exactly as a λ search
/// with that output fixed would (the same splits and seeds), and takes the
/// best pair, the earlier output then the earlier λ of equals.
#[test]
fn output_search_is_each_outputs_own_search_then_the_best_pair() {
    use r4_infer::OutputActivation;
    use std::sync::atomic::AtomicBool;
    let (ds, _) = r4_train::sim::arm::generate(60, 3, 0);
    let never = AtomicBool::new(false);
    let cfg = tiny();
    // Without halving, which scores only the candidates it keeps at the
    // full budget (tests/halving.rs).
    let unhalved = Search {
        keep: 0,
        outputs_on_equal_lengths: true,
        ..Search::default()
    };
    let joint = Search {
        outputs: vec![OutputActivation::Softplus, OutputActivation::Linear],
        ..unhalved.clone()
    };
    let mut seen = Vec::new();
    let c = choose_l2(
        &cfg,
        &ds,
        &joint,
        &|_, _, _| {},
        &mut |s| seen.push(*s),
        &never,
    )
    .unwrap();
    assert_eq!((seen.len(), joint.trainings(&ds)), (8, 8));
    let mut best: Option<(OutputActivation, f64, f64)> = None;
    for o in &joint.outputs {
        let alone = choose_l2(
            &TrainConfig {
                output_activation: *o,
                ..cfg.clone()
            },
            &ds,
            &unhalved,
            &|_, _, _| {},
            &mut |_| {},
            &never,
        )
        .unwrap();
        let row = &c.report["validation_accuracy_by_output"][o.name()];
        assert_eq!(row, &alone.report["validation_accuracy"], "{o:?}");
        // Every score reported was of one of the outputs searched.
        assert_eq!(seen.iter().filter(|s| s.output == Some(*o)).count(), 4);
        let grid = alone.report["grid"].as_array().unwrap();
        for (l2, acc) in grid.iter().zip(row.as_array().unwrap()) {
            let (l2, acc) = (l2.as_f64().unwrap(), acc.as_f64().unwrap());
            if best.is_none_or(|b| acc > b.2) {
                best = Some((*o, l2, acc));
            }
        }
    }
    let (o, l2, acc) = best.unwrap();
    assert_eq!((c.output, c.l2, c.accuracy), (Some(o), l2, Some(acc)));
    assert_eq!(c.report["chosen_output"], o.name());
    assert_eq!(
        c.report["outputs"],
        serde_json::json!(["softplus", "linear"])
    );
    let trained = c.apply(&cfg);
    assert_eq!((trained.output_activation, trained.l2), (o, l2));
    // Data too small for a split: the fallback λ with the first output.
    let (small, _) = r4_train::sim::arm::generate(6, 3, 0);
    let f = choose_l2(&cfg, &small, &joint, &|_, _, _| {}, &mut |_| {}, &never).unwrap();
    assert_eq!((f.output, f.l2), (Some(OutputActivation::Softplus), 0.01));
    assert_eq!(f.report["chosen_output"], "softplus");
    assert!(f.skipped.is_some());
}

/// The default search chooses the output with λ where trajectories differ in
/// length, and keeps the first (linear) output alone where they all have one:
/// ratings cannot see a per-step offset there. The report says which.
#[test]
fn default_search_chooses_the_output_where_lengths_differ() {
    use r4_infer::OutputActivation;
    use std::sync::atomic::AtomicBool;
    let never = AtomicBool::new(false);
    let cfg = tiny();
    let search = Search::default();
    // One length: λ alone, 2 candidates × 2 splits, no halving.
    let (arm, _) = r4_train::sim::arm::generate(60, 3, 0);
    let len = arm.traj_len(0);
    assert_eq!(Search::one_length(&arm), Some(len));
    assert_eq!(search.drops_outputs(&arm), Some(len));
    assert_eq!(search.on_data(&arm).outputs, [OutputActivation::Linear]);
    let mut n = 0;
    let c = choose_l2(&cfg, &arm, &search, &|_, _, _| {}, &mut |_| n += 1, &never).unwrap();
    assert_eq!((n, search.trainings(&arm)), (4, 4));
    assert_eq!(
        search.steps(&cfg, &arm),
        4 * search.validation_steps(cfg.steps)
    );
    assert_eq!(c.output, Some(OutputActivation::Linear));
    assert_eq!(c.report["outputs"], serde_json::json!(["linear"]));
    assert_eq!(
        c.report["outputs_dropped"]["outputs"],
        serde_json::json!(["softplus"])
    );
    assert_eq!(
        c.report["outputs_dropped"]["trajectory_length"].as_u64(),
        Some(len as u64)
    );
    assert!(c.report["halving"].is_null());
    // The same λ search with the output fixed to linear chooses alike.
    let fixed = Search {
        outputs: vec![],
        ..Search::default()
    };
    let f = choose_l2(&cfg, &arm, &fixed, &|_, _, _| {}, &mut |_| {}, &never).unwrap();
    assert_eq!(
        (f.l2, f.report["validation_accuracy"].clone()),
        (c.l2, c.report["validation_accuracy"].clone())
    );
    // Lengths that differ: both outputs, halved, and nothing dropped.
    let varied = common::synthetic(80, 3, 5, true);
    assert_eq!(
        (Search::one_length(&varied), search.drops_outputs(&varied)),
        (None, None)
    );
    let mut n = 0;
    let c = choose_l2(
        &cfg,
        &varied,
        &search,
        &|_, _, _| {},
        &mut |_| n += 1,
        &never,
    )
    .unwrap();
    assert_eq!((n, search.trainings(&varied)), (8 + 4, 8));
    assert_eq!(
        c.report["outputs"],
        serde_json::json!(["linear", "softplus"])
    );
    assert!(c.report["outputs_dropped"].is_null() && !c.report["halving"].is_null());
}
