//! The online learner: class re-indexing, budget and schedule, query
//! selection, relabeling, determinism, export.

use r4_train::online::{
    Episode, FeedbackSchedule, OnlineConfig, OnlineError, OnlineLearner, QueryStrategy,
    SegmentError,
};
use r4_train::train::{Loss, TrainConfig};

fn cfg(seed: u64) -> OnlineConfig {
    OnlineConfig {
        train: TrainConfig {
            hidden: vec![8],
            ensemble: 2,
            batch: 4,
            lr: 3e-3,
            seed,
            ..TrainConfig::default()
        },
        segment_len: 6,
        recent: 20,
        ..OnlineConfig::default()
    }
}

/// Episode `e` of `len` steps: obs 2, act 1; its reward is obs[0].
fn episode(e: usize, len: usize) -> (Vec<f32>, Vec<f32>) {
    let obs = (0..len)
        .flat_map(|t| [((e * 7 + t * 3) % 11) as f32 / 10.0 - 0.5, (t as f32).sin()])
        .collect();
    let act = (0..len).map(|t| ((e + t) % 5) as f32 / 5.0).collect();
    (obs, act)
}

fn episodes(n: usize, len: usize) -> Vec<(Vec<f32>, Vec<f32>)> {
    (0..n).map(|e| episode(e, len + e % 4)).collect()
}

fn views(eps: &[(Vec<f32>, Vec<f32>)]) -> Vec<Episode<'_>> {
    eps.iter()
        .map(|(o, a)| Episode { obs: o, act: a })
        .collect()
}

/// The teacher: the true return of a window, thresholded into 4 classes.
fn rate(obs: &[f32]) -> u32 {
    let r: f32 = obs.chunks(2).map(|s| s[0]).sum();
    match r {
        r if r < -0.6 => 0,
        r if r < 0.0 => 1,
        r if r < 0.6 => 2,
        _ => 3,
    }
}

#[test]
fn classes_are_reindexed_in_order() {
    let mut l = OnlineLearner::new(2, 1, cfg(0)).unwrap();
    let (o, a) = episode(0, 3);
    for r in [5u32, 0, 2, 2, 0] {
        l.add(&o, &a, r).unwrap();
    }
    assert_eq!(l.classes(), vec![0, 2, 5]);
    let ds = l.dataset().unwrap();
    assert_eq!(ds.num_classes, 3);
    assert_eq!(ds.ratings, vec![2, 0, 1, 1, 0]);
    assert_eq!(ds.offsets, vec![0, 3, 6, 9, 12, 15]);
}

#[test]
fn one_class_is_not_trained_and_bad_segments_are_refused() {
    let mut l = OnlineLearner::new(2, 1, cfg(0)).unwrap();
    assert_eq!(l.train(10).unwrap(), None);
    let (o, a) = episode(1, 4);
    l.add(&o, &a, 3).unwrap();
    l.add(&o, &a, 3).unwrap();
    assert_eq!(l.train(10).unwrap(), None);
    assert_eq!(l.steps_done(), 0);
    assert!(matches!(
        l.add(&o[..3], &a, 0),
        Err(OnlineError::Segment(_))
    ));
    assert!(matches!(
        l.add(&o, &a[..2], 0),
        Err(OnlineError::Segment(_))
    ));
    let mut bad = o.clone();
    bad[1] = f32::NAN;
    assert!(matches!(l.add(&bad, &a, 0), Err(OnlineError::Segment(_))));
    assert_eq!(l.labels(), 2);
    l.add(&o, &a, 1).unwrap();
    assert!(l.train(5).unwrap().unwrap().is_finite());
    assert_eq!(l.steps_done(), 5);
    // Bad configurations.
    assert!(OnlineLearner::new(0, 1, cfg(0)).is_err());
    assert!(OnlineLearner::new(2, 0, cfg(0)).is_err());
    let mut c = cfg(0);
    c.low_share = 1.5;
    assert!(OnlineLearner::new(2, 1, c).is_err());
}

#[test]
fn schedule_spends_the_budget_with_decaying_frequency() {
    let mut s = FeedbackSchedule::new(vec![1, 3, 10], 4, 30).unwrap();
    let rounds: Vec<(usize, usize)> = (0..200)
        .map(|t| (t, s.due(t)))
        .filter(|(_, n)| *n > 0)
        .collect();
    let steps: Vec<usize> = rounds.iter().map(|r| r.0).collect();
    assert_eq!(steps, vec![0, 1, 4, 14, 24, 34, 44, 54]);
    assert_eq!(rounds.iter().map(|r| r.1).sum::<usize>(), 30);
    assert_eq!(rounds.last().unwrap().1, 2);
    assert_eq!(s.remaining(), 0);
    assert!(FeedbackSchedule::new(vec![], 1, 5).is_err());
    assert!(FeedbackSchedule::new(vec![2, 0], 1, 5).is_err());
    assert!(FeedbackSchedule::new(vec![2], 0, 5).is_err());
}

#[test]
fn queries_are_recent_windows_stratified_by_predicted_return() {
    let eps = episodes(40, 10);
    let mut l = OnlineLearner::new(2, 1, cfg(1)).unwrap();
    // Untrained: uniform, but still valid windows among the recent episodes.
    let qs = l.select_queries(&views(&eps), 9);
    assert_eq!(qs.len(), 9);
    for q in &qs {
        assert!(q.episode >= 20, "{q:?} is not recent");
        let rows = eps[q.episode].1.len();
        assert_eq!(q.len, 6);
        assert!(q.start + q.len <= rows);
    }
    for q in &qs {
        let (o, a) = &eps[q.episode];
        l.add(
            &o[q.start * 2..(q.start + q.len) * 2],
            &a[q.start..q.start + q.len],
            rate(&o[q.start * 2..(q.start + q.len) * 2]),
        )
        .unwrap();
    }
    // Make sure at least two classes exist.
    let (o, a) = episode(3, 6);
    l.add(&o, &a, 0).unwrap();
    l.add(&o, &a, 3).unwrap();
    l.train(30).unwrap();
    // Trained: a third of the queries from the lowest-predicted 30% (6 of 20).
    let qs = l.select_queries(&views(&eps), 9);
    assert_eq!(qs.len(), 9);
    let mut pred: Vec<(f32, usize)> = (20..40)
        .map(|e| {
            let (o, a) = &eps[e];
            let mut r = vec![0.0; a.len()];
            l.relabel(o, a, &mut r).unwrap();
            (r.iter().sum::<f32>(), e)
        })
        .collect();
    pred.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let low: Vec<usize> = pred.iter().take(6).map(|p| p.1).collect();
    let from_low = qs.iter().filter(|q| low.contains(&q.episode)).count();
    assert_eq!(from_low, 3, "{qs:?} low {low:?}");
    // Short episodes give whole-episode windows.
    let short = episodes(3, 2);
    for q in l.select_queries(&views(&short), 4) {
        assert_eq!((q.start, q.len), (0, short[q.episode].1.len()));
    }
    // Disagreement: n windows, distinct episodes first.
    let mut c = cfg(1);
    c.strategy = QueryStrategy::Disagreement;
    let mut d = OnlineLearner::new(2, 1, c).unwrap();
    for e in 0..8 {
        let (o, a) = episode(e, 6);
        d.add(&o, &a, rate(&o)).unwrap();
    }
    d.add(&o, &a, 0).unwrap();
    d.add(&o, &a, 3).unwrap();
    d.train(20).unwrap();
    let qs = d.select_queries(&views(&eps), 12);
    assert_eq!(qs.len(), 12);
    let mut distinct: Vec<usize> = qs.iter().map(|q| q.episode).collect();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(distinct.len(), 12);
}

#[test]
fn same_seed_same_learner_and_export_matches() {
    let eps = episodes(30, 12);
    let run = |seed: u64, loss: Loss| {
        let mut c = cfg(seed);
        c.train.loss = loss;
        let mut l = OnlineLearner::new(2, 1, c).unwrap();
        let mut s = FeedbackSchedule::new(vec![2, 4], 6, 24).unwrap();
        for step in 0..12 {
            let n = s.due(step);
            if n > 0 {
                for q in l.select_queries(&views(&eps[..10 + step]), n) {
                    let (o, a) = &eps[q.episode];
                    let seg = &o[q.start * 2..(q.start + q.len) * 2];
                    l.add(seg, &a[q.start..q.start + q.len], rate(seg)).unwrap();
                }
            }
            l.train(5).unwrap();
        }
        l
    };
    for loss in [Loss::Rmse, Loss::Rbrl, Loss::BradleyTerry] {
        let (a, b) = (run(4, loss), run(4, loss));
        assert_eq!(a.labels(), 24);
        let (o, act) = &eps[0];
        let mut ra = vec![0.0; act.len()];
        let mut rb = vec![0.0; act.len()];
        a.relabel(o, act, &mut ra).unwrap();
        b.relabel(o, act, &mut rb).unwrap();
        assert_eq!(ra, rb, "{loss:?}");
        // Export: the model file gives the rewards relabel gives (its output
        // scale included), up to rounding.
        let t = a.to_trained().unwrap().unwrap();
        let bytes = r4_infer::encode(&t.parts()).unwrap();
        let m = r4_infer::OwnedModel::from_bytes(&bytes).unwrap();
        assert_ne!(m.spec().output_scale, 1.0);
        for (step, &r) in ra.iter().enumerate() {
            let f = m
                .model()
                .reward(&o[step * 2..step * 2 + 2], &act[step..step + 1])
                .unwrap();
            assert!((f - r).abs() <= 1e-4 * (1.0 + f.abs()), "{f} vs {r}");
        }
        // ...and that scale makes the rewards of the labelled steps unit-std.
        let ds = a.dataset().unwrap();
        let mut all = vec![0.0f32; ds.total_steps()];
        a.relabel(&ds.obs, &ds.act, &mut all).unwrap();
        let n = all.len() as f64;
        let mean = all.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = all.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(
            (var.sqrt() - 1.0).abs() < 1e-3,
            "{loss:?}: std {}",
            var.sqrt()
        );
    }
    // A different seed gives a different learner.
    let (a, b) = (run(4, Loss::Rmse), run(5, Loss::Rmse));
    let (o, act) = &eps[0];
    let mut ra = vec![0.0; act.len()];
    let mut rb = vec![0.0; act.len()];
    a.relabel(o, act, &mut ra).unwrap();
    b.relabel(o, act, &mut rb).unwrap();
    assert_ne!(ra, rb);
    // Relabel checks its input.
    assert!(a.relabel(&o[..3], act, &mut ra).is_err());
}

#[test]
fn reset_optimizer_keeps_weights_and_restarts_adam() {
    let eps = episodes(12, 8);
    let learner = || {
        let mut l = OnlineLearner::new(2, 1, cfg(9)).unwrap();
        for (o, a) in &eps {
            l.add(o, a, rate(o)).unwrap();
        }
        l.train(10).unwrap();
        l
    };
    let rewards = |l: &OnlineLearner| {
        let (o, a) = &eps[0];
        let mut r = vec![0.0; a.len()];
        l.relabel(o, a, &mut r).unwrap();
        r
    };
    let (mut kept, mut reset) = (learner(), learner());
    reset.reset_optimizer();
    // The weights are untouched by the reset itself...
    assert_eq!(rewards(&kept), rewards(&reset));
    // ...but the next steps start from fresh moments (Adam's bias correction
    // restarts), so they differ from continuing, and stay finite.
    kept.train(3).unwrap();
    reset.train(3).unwrap();
    let (rk, rr) = (rewards(&kept), rewards(&reset));
    assert_ne!(rk, rr);
    assert!(rr.iter().all(|v| v.is_finite()));
    assert_eq!(reset.steps_done(), kept.steps_done());
}

#[test]
fn ratings_are_rebinned_in_place_keeping_the_weights() {
    // Fine classes 0..6 merged pairwise into coarse ones, as the R4 authors'
    // loop does at 40 labels; the learner keeps its weights across the switch.
    let mut l = OnlineLearner::new(2, 1, cfg(4)).unwrap();
    for e in 0..6 {
        let (o, a) = episode(e, 5);
        l.add(&o, &a, e as u32).unwrap();
    }
    l.train(20).unwrap().unwrap();
    let rows: Vec<f32> = (0..8).map(|i| i as f32 * 0.1).collect();
    let acts = vec![0.5f32; 4];
    let mut before = vec![0.0f32; 4];
    l.relabel(&rows, &acts, &mut before).unwrap();
    assert_eq!(l.ratings(), &[0, 1, 2, 3, 4, 5]);
    let coarse: Vec<u32> = l.ratings().iter().map(|r| r / 2).collect();
    l.set_ratings(&coarse).unwrap();
    assert_eq!(l.ratings(), &[0, 0, 1, 1, 2, 2]);
    assert_eq!(l.classes(), vec![0, 1, 2]);
    assert_eq!(l.dataset().unwrap().num_classes, 3);
    let mut after = vec![0.0f32; 4];
    l.relabel(&rows, &acts, &mut after).unwrap();
    assert_eq!(after, before);
    assert_eq!(l.steps_done(), 20);
    // The wrong number of ratings is refused and changes nothing.
    assert!(matches!(
        l.set_ratings(&[0, 1]),
        Err(OnlineError::Segment(SegmentError::Ratings {
            given: 2,
            labels: 6
        }))
    ));
    assert_eq!(l.ratings(), &[0, 0, 1, 1, 2, 2]);
    assert!(l.train(5).unwrap().unwrap().is_finite());
}
