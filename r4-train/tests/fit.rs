//! One recipe, one fit: `r4 train` and the library's `fit` give the same
//! model bytes and the same choice for the same recipe, data and seed (the
//! default search included); `r4.train` in Python is compared with `r4
//! train` in python/tests/test_train.py.
#![cfg(feature = "cli")]

use std::sync::atomic::AtomicBool;

use r4_train::data::Dataset;
use r4_train::fit::{Recipe, SearchOptions, fit};
use r4_train::train::TrainConfig;

#[path = "common/cli.rs"]
mod cli_util;
mod common;
use cli_util::r4;

fn library_bytes(recipe: &Recipe, data: &Dataset) -> (Vec<u8>, serde_json::Value) {
    let fitted = fit(recipe, data, None, &(), &AtomicBool::new(false)).unwrap();
    (fitted.bytes().to_vec(), fitted.report())
}

#[test]
fn the_command_and_the_library_fit_the_same_recipe_to_the_same_bytes() {
    let tmp = common::tempdir();
    let data_path = tmp.path().join("data.npz");
    let (ok, out, err) = r4(&[
        "gen",
        "--env",
        "reacher",
        "--n",
        "60",
        "--seed",
        "5",
        "--out",
        data_path.to_str().unwrap(),
    ]);
    assert!(ok, "{out}{err}");
    let data = Dataset::load(&data_path).unwrap();
    let small = TrainConfig {
        steps: 30,
        hidden: vec![8],
        ensemble: 2,
        seed: 7,
        threads: 2,
        ..Recipe::default().train
    };
    let cases: [(&[&str], SearchOptions); 5] = [
        // The default search: λ and the output chosen on two short splits.
        (&[], SearchOptions::default()),
        // A fixed λ: no search, a linear output.
        (
            &["--l2", "0.05"],
            SearchOptions {
                l2: Some(0.05),
                ..SearchOptions::default()
            },
        ),
        // A given grid on two splits, with two members each.
        (
            &[
                "--l2-choose",
                "0,0.1",
                "--l2-splits",
                "2",
                "--l2-members",
                "2",
            ],
            SearchOptions {
                l2_choose: Some(vec![0.0, 0.1]),
                l2_splits: Some(2),
                l2_members: Some(2),
                ..SearchOptions::default()
            },
        ),
        // The default search, halved to the best one, or not halved.
        (
            &["--l2-keep", "1"],
            SearchOptions {
                l2_keep: Some(1),
                ..SearchOptions::default()
            },
        ),
        (
            &["--l2-keep", "0"],
            SearchOptions {
                l2_keep: Some(0),
                ..SearchOptions::default()
            },
        ),
    ];
    for (i, (flags, options)) in cases.iter().enumerate() {
        let model = tmp.path().join(format!("m{i}.r4"));
        let mut args = vec![
            "train",
            "--data",
            data_path.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
            "--quiet",
            "--steps",
            "30",
            "--hidden",
            "8",
            "--ensemble",
            "2",
            "--seed",
            "7",
            "--threads",
            "2",
        ];
        args.extend_from_slice(flags);
        let (ok, out, err) = r4(&args);
        assert!(ok, "{flags:?}: {out}{err}");
        let recipe = Recipe::from_options(small.clone(), options).unwrap();
        assert_eq!(recipe.search.is_some(), options.l2.is_none());
        let (bytes, report) = library_bytes(&recipe, &data);
        assert_eq!(std::fs::read(&model).unwrap(), bytes, "{flags:?}");
        let cli: serde_json::Value = serde_json::from_slice(
            &std::fs::read(tmp.path().join(format!("m{i}.r4.report.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(cli["l2_choice"], report["l2_choice"], "{flags:?}");
        assert_eq!(cli["reward_stats"], report["reward_stats"], "{flags:?}");
        assert!(
            cli["reward_stats"]["std"].as_f64().unwrap() > 0.0,
            "{flags:?}"
        );
        assert_eq!(
            cli["search_seconds"].is_number(),
            options.l2.is_none(),
            "{flags:?}"
        );
    }
}

#[test]
fn one_candidate_trains_at_once_without_a_search() {
    use std::sync::atomic::{AtomicUsize, Ordering};

    struct Count(AtomicUsize, AtomicUsize);
    impl r4_train::fit::Observer for Count {
        fn step(&self, _: usize, _: usize, _: &str) {
            self.0.fetch_add(1, Ordering::Relaxed);
        }
        fn scored(&self, _: &r4_train::train::Scored, _: usize) {
            self.1.fetch_add(1, Ordering::Relaxed);
        }
    }
    // Too small for a validation split: a one-candidate search needs none.
    let (data, _) = r4_train::sim::arm::generate(6, 3, 0);
    let train = TrainConfig {
        steps: 10,
        hidden: vec![4],
        ensemble: 2,
        ..Recipe::default().train
    };
    let options = SearchOptions {
        l2_choose: Some(vec![0.1]),
        output_activation: Some(r4_infer::OutputActivation::Softplus),
        ..SearchOptions::default()
    };
    let recipe = Recipe::from_options(train.clone(), &options).unwrap();
    assert_eq!(recipe.total_steps(&data), 2 * 10);
    let seen = Count(AtomicUsize::new(0), AtomicUsize::new(0));
    let fitted = fit(&recipe, &data, None, &seen, &AtomicBool::new(false)).unwrap();
    // Only the final training's steps, nothing scored.
    assert_eq!(seen.0.load(Ordering::Relaxed), 2 * 10);
    assert_eq!(seen.1.load(Ordering::Relaxed), 0);
    let c = fitted.choice.as_ref().unwrap();
    assert!(
        c.skipped.as_deref().unwrap().starts_with("one candidate"),
        "{c:?}"
    );
    assert_eq!(
        (fitted.train.l2, fitted.train.output_activation),
        (0.1, r4_infer::OutputActivation::Softplus)
    );
    // The same model as the fixed λ, bit for bit.
    let fixed = Recipe::from_options(
        train,
        &SearchOptions {
            l2: Some(0.1),
            output_activation: Some(r4_infer::OutputActivation::Softplus),
            ..SearchOptions::default()
        },
    )
    .unwrap();
    let (bytes, _) = library_bytes(&fixed, &data);
    assert_eq!(fitted.bytes(), bytes.as_slice());
}
