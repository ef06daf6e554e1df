//! The search's successive halving against the same search without it: a
//! kept candidate's final scores are exactly the unhalved search's, the
//! progress count is what `Search::steps` says, and the choice is the
//! unhalved one whenever its winner survives the first rung.

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use r4_train::train::{Search, TrainConfig};

/// The default search, its output choice scored although the arm's
/// rollouts all have one length (which the default drops): four candidates.
fn joint() -> Search {
    Search {
        outputs_on_equal_lengths: true,
        ..Search::default()
    }
}

fn by_split(report: &serde_json::Value) -> Vec<Vec<Vec<Option<f64>>>> {
    serde_json::from_value(report["validation_accuracy_by_split"].clone()).unwrap()
}

#[test]
fn halving_keeps_the_unhalved_scores_of_the_candidates_it_keeps() {
    let never = AtomicBool::new(false);
    let cfg = TrainConfig {
        steps: 40,
        hidden: vec![8],
        ensemble: 2,
        threads: 2,
        ..TrainConfig::recommended()
    };
    for (n, classes, seed) in [(60, 3, 0), (80, 4, 1), (50, 3, 2)] {
        let (data, _) = r4_train::sim::arm::generate(n, classes, seed);
        let cfg = TrainConfig {
            seed,
            ..cfg.clone()
        };
        let halved = joint();
        let full = Search { keep: 0, ..joint() };
        let steps = Mutex::new(0usize);
        let count = |_: usize, _: usize, _: &str| *steps.lock().unwrap() += 1;
        let mut lines = 0;
        let h = halved
            .run(&cfg, &data, &count, &mut |_| lines += 1, &never)
            .unwrap();
        assert_eq!(*steps.lock().unwrap(), halved.steps(&cfg, &data));
        assert_eq!(halved.steps(&cfg, &data), 8 * 10 + 4 * 10);
        // 8 first-rung scores, then the 2 kept candidates' on 2 splits.
        assert_eq!(lines, 12);
        let f = full
            .run(&cfg, &data, &|_, _, _| {}, &mut |_| {}, &never)
            .unwrap();
        let (hs, fs) = (by_split(&h.report), by_split(&f.report));
        let mut kept = 0;
        for (hr, fr) in hs.iter().zip(&fs) {
            for (hl, fl) in hr.iter().zip(fr) {
                if hl.iter().all(Option::is_some) {
                    kept += 1;
                    assert_eq!(hl, fl, "a kept candidate scores as without halving");
                } else {
                    assert!(hl.iter().all(Option::is_none));
                }
            }
        }
        assert_eq!(kept, 2);
        assert_eq!(h.report["halving"]["kept"].as_array().unwrap().len(), 2);
        assert_eq!(
            h.report["halving"]["rung_steps"],
            serde_json::json!([10, 20])
        );
        // The unhalved winner, when kept, is the halved choice.
        let winner_kept = h.report["halving"]["kept"]
            .as_array()
            .unwrap()
            .iter()
            .any(|k| {
                k["l2"].as_f64() == Some(f.l2) && k["output"].as_str() == f.output.map(|o| o.name())
            });
        if winner_kept {
            assert_eq!((h.l2, h.output), (f.l2, f.output));
        }
        // The thread count changes nothing.
        let serial = TrainConfig {
            threads: 1,
            ..cfg.clone()
        };
        let s = halved
            .run(&serial, &data, &|_, _, _| {}, &mut |_| {}, &never)
            .unwrap();
        assert_eq!(by_split(&s.report), hs);
    }
}

#[test]
fn a_search_that_keeps_every_candidate_does_not_halve() {
    let never = AtomicBool::new(false);
    let cfg = TrainConfig {
        steps: 20,
        hidden: vec![8],
        ensemble: 1,
        ..TrainConfig::recommended()
    };
    let (data, _) = r4_train::sim::arm::generate(60, 3, 0);
    for keep in [0, 4, 9] {
        let s = Search { keep, ..joint() };
        assert_eq!(s.rung_steps(cfg.steps), [10]);
        let c = s
            .run(&cfg, &data, &|_, _, _| {}, &mut |_| {}, &never)
            .unwrap();
        assert!(c.report.get("halving").is_none());
        assert!(
            by_split(&c.report)
                .iter()
                .flatten()
                .flatten()
                .all(Option::is_some)
        );
    }
    // Keeping one: the best of the first rung goes on alone.
    let one = Search { keep: 1, ..joint() };
    let c = one
        .run(&cfg, &data, &|_, _, _| {}, &mut |_| {}, &never)
        .unwrap();
    assert_eq!(c.report["halving"]["kept"].as_array().unwrap().len(), 1);
    assert!(c.report.get("runner_up").is_none());
}
