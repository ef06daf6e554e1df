//! The certificate: threshold LP against the pairwise LP, realizable and
//! corrupted synthetic data, constraint generation, soft variant, membership
//! and degenerate input.
#![cfg(feature = "certify")]

use r4_train::certify::{
    CertifyConfig, CertifyError, FeatureConfig, Features, SoftConfig, certify, membership,
    pairwise_margin, realizable, soft,
};
use r4_train::data::Dataset;

fn cfg() -> CertifyConfig {
    CertifyConfig::default()
}

/// A tiny deterministic generator (xorshift) for instances.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn threshold_lp_matches_pairwise_lp() {
    let mut feasible = 0;
    let mut infeasible = 0;
    for seed in 1..=24u64 {
        let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let n = 12 + (seed as usize % 5) * 4;
        let d = 1 + seed as usize % 4;
        let k = 2 + seed as u32 % 3;
        let w: Vec<f64> = (0..d).map(|_| rng.next()).collect();
        let phi: Vec<f64> = (0..n * d).map(|_| rng.next() * 3.0).collect();
        // Ratings from a noisy linear return: some instances separable.
        let noise = if seed % 2 == 0 { 0.0 } else { 2.0 };
        let classes: Vec<u32> = phi
            .chunks_exact(d)
            .map(|r| {
                let s: f64 = r.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() + noise * rng.next();
                (((s + 3.0) / 6.0 * k as f64)
                    .floor()
                    .clamp(0.0, k as f64 - 1.0)) as u32
            })
            .collect();
        let f = match Features::from_rows(phi, d, classes) {
            Ok(f) => f,
            Err(e) => panic!("{e}"),
        };
        if f.classes.iter().all(|&c| c == f.classes[0]) {
            continue;
        }
        let c = certify(&f, &cfg()).unwrap();
        let pw = pairwise_margin(&f, &cfg()).unwrap();
        if c.feasible {
            feasible += 1;
            assert!(
                (c.margin - pw).abs() <= 1e-6 * pw.abs().max(1.0),
                "seed {seed}: threshold {} vs pairwise {pw}",
                c.margin
            );
        } else {
            infeasible += 1;
            assert!(
                pw <= 1e-6,
                "seed {seed}: infeasible but pairwise margin {pw}"
            );
            assert!(c.margin_bound <= 1e-5 * 4.0 * 3.0);
            assert!(!c.conflicts.is_empty());
        }
    }
    assert!(
        feasible >= 5 && infeasible >= 5,
        "{feasible} feasible, {infeasible} infeasible"
    );
}

#[test]
fn realizable_data_is_certified_and_swaps_are_found() {
    let (f, w_star) = realizable(400, 6, 3, 0.05, 11);
    let c = certify(&f, &cfg()).unwrap();
    assert!(c.feasible);
    assert!(c.margin > 0.0 && c.smallest_gap > 0.0);
    assert_eq!(c.thresholds.len(), 2);
    assert!(c.thresholds[0] < c.thresholds[1]);
    assert!(c.conflicts.is_empty());
    // The certified w separates (re-checked independently here).
    let m = membership(&f, &c.w, Some(&c)).unwrap();
    assert!(m.inside && m.violating_pairs == 0);
    assert!((m.ratio_to_optimum.unwrap() - 1.0).abs() < 1e-9);
    // w*'s direction is inside the feasible set, with a margin at most the optimum.
    let m = membership(&f, &w_star, Some(&c)).unwrap();
    assert!(m.inside, "{m:?}");
    assert!(m.ratio_to_optimum.unwrap() <= 1.0 + 1e-6);

    // Swap the ratings of the lowest class-0 and the highest class-2 rows, and
    // two more pairs.
    let ret: Vec<f64> = (0..f.n)
        .map(|i| f.row(i).iter().zip(&w_star).map(|(a, b)| a * b).sum())
        .collect();
    let mut by_ret: Vec<usize> = (0..f.n).collect();
    by_ret.sort_by(|&a, &b| ret[a].total_cmp(&ret[b]));
    let swapped = [by_ret[0], by_ret[f.n - 1], by_ret[5], by_ret[f.n - 6]];
    let mut classes = f.classes.clone();
    classes.swap(swapped[0], swapped[1]);
    classes.swap(swapped[2], swapped[3]);
    let g = Features::from_rows(f.phi.clone(), f.d, classes).unwrap();
    let c = certify(&g, &cfg()).unwrap();
    assert!(!c.feasible);
    assert_eq!(c.margin, 0.0);
    let listed: Vec<usize> = c.conflicts.iter().map(|k| k.trajectory).collect();
    for s in swapped {
        assert!(
            listed.contains(&s),
            "swapped {s} not among conflicts {listed:?}"
        );
    }
    let total: f64 = c.conflicts.iter().map(|k| k.weight).sum();
    assert!((total - 1.0).abs() < 1e-3);
    for k in &c.conflicts {
        assert_eq!(k.class, g.classes[k.trajectory]);
    }
    // The soft certificate flags few ratings, among them the swapped ones, and
    // what is left is consistent.
    let s = soft(&g, &cfg(), &SoftConfig::default()).unwrap();
    assert!(s.rest_feasible && s.rest_margin > 0.0);
    let flagged: Vec<usize> = s.flagged.iter().map(|x| x.trajectory).collect();
    assert!(flagged.len() <= 12, "{flagged:?}");
    for s in swapped {
        assert!(flagged.contains(&s), "swapped {s} not flagged: {flagged:?}");
    }
    // And w* now misorders exactly the pairs the swaps broke.
    let m = membership(&g, &w_star, None).unwrap();
    assert!(!m.inside && m.violating_pairs > 0);
}

#[test]
fn constraint_generation_matches_the_direct_solve() {
    for (seed, noisy) in [(3u64, false), (4, true)] {
        let (f, _) = realizable(3000, 5, 4, 0.0, seed);
        let f = if noisy {
            let mut c = f.classes.clone();
            for i in (0..c.len()).step_by(97) {
                c[i] = if c[i] == 0 { 1 } else { c[i] - 1 };
            }
            Features::from_rows(f.phi.clone(), f.d, c).unwrap()
        } else {
            f
        };
        let direct = certify(
            &f,
            &CertifyConfig {
                direct_rows: usize::MAX,
                ..cfg()
            },
        )
        .unwrap();
        let generated = certify(
            &f,
            &CertifyConfig {
                direct_rows: 100,
                initial: 200,
                max_add: 100,
                ..cfg()
            },
        )
        .unwrap();
        assert_eq!(direct.stats.rounds, 1);
        assert!(generated.stats.working_rows < generated.stats.total_rows);
        assert_eq!(direct.feasible, generated.feasible);
        assert_eq!(direct.feasible, !noisy);
        if direct.feasible {
            assert!(generated.stats.rounds > 1);
            assert!(
                (direct.margin - generated.margin).abs() <= 1e-6 * direct.margin,
                "{} vs {}",
                direct.margin,
                generated.margin
            );
        } else {
            assert!(!generated.conflicts.is_empty());
        }
    }
}

#[test]
fn same_seed_same_certificate() {
    let (f, _) = realizable(2500, 4, 3, 0.0, 5);
    let small = CertifyConfig {
        direct_rows: 100,
        initial: 300,
        ..cfg()
    };
    let a = certify(&f, &small).unwrap();
    let b = certify(&f, &small).unwrap();
    assert_eq!(a.w, b.w);
    assert_eq!(a.margin, b.margin);
}

#[test]
fn margin_scales_with_the_features_and_ignores_offsets() {
    let (f, _) = realizable(200, 3, 3, 0.05, 9);
    let c = certify(&f, &cfg()).unwrap();
    let scaled: Vec<f64> = f.phi.iter().map(|v| v * 1e6 + 3e7).collect();
    let g = Features::from_rows(scaled, f.d, f.classes.clone()).unwrap();
    let c2 = certify(&g, &cfg()).unwrap();
    assert!(c2.feasible);
    assert!((c2.margin / c.margin / 1e6 - 1.0).abs() < 1e-5);
    // Thresholds are in the shifted units: they separate the raw scores.
    let m = membership(&g, &c2.w, Some(&c2)).unwrap();
    assert!(m.inside);
}

#[test]
fn degenerate_input_gives_errors_or_verdicts() {
    // One class.
    let f = Features::from_rows(vec![1.0, 2.0, 3.0], 1, vec![2, 2, 2]).unwrap();
    assert!(matches!(
        certify(&f, &cfg()),
        Err(CertifyError::OneClass {
            class: 2,
            trajectories: 3
        })
    ));
    // Identical trajectories in different classes: infeasible, both listed.
    let f = Features::from_rows(vec![1.0, 2.0, 1.0, 2.0], 2, vec![0, 1]).unwrap();
    let c = certify(&f, &cfg()).unwrap();
    assert!(!c.feasible);
    assert_eq!(c.conflicts.len(), 2);
    // Zero features everywhere: nothing can separate.
    let f = Features::from_rows(vec![0.0; 8], 2, vec![0, 1, 0, 1]).unwrap();
    assert!(!certify(&f, &cfg()).unwrap().feasible);
    // Identical trajectories within one class are fine.
    let f = Features::from_rows(vec![0.0, 0.0, 1.0, 1.0], 1, vec![0, 0, 1, 1]).unwrap();
    assert!(certify(&f, &cfg()).unwrap().feasible);
    // No features, no trajectories, NaN, wrong shape.
    assert_eq!(
        Features::from_rows(vec![], 0, vec![0, 1]).unwrap_err(),
        CertifyError::NoFeatures
    );
    assert_eq!(
        Features::from_rows(vec![], 3, vec![]).unwrap_err(),
        CertifyError::Empty
    );
    assert!(matches!(
        Features::from_rows(vec![0.0, f64::INFINITY], 1, vec![0, 1]),
        Err(CertifyError::NonFinite {
            trajectory: 1,
            feature: 0
        })
    ));
    assert!(matches!(
        Features::from_rows(vec![0.0], 1, vec![0, 1]),
        Err(CertifyError::Shape(_))
    ));
    // Huge but finite values: a verdict in the right units.
    let f = Features::from_rows(vec![-1e300, 1e300], 1, vec![0, 1]).unwrap();
    let c = certify(&f, &cfg()).unwrap();
    assert!(c.feasible && (c.margin / 1e300 - 1.0).abs() < 1e-6);
    // Values whose centring overflows: a clear error.
    let f = Features::from_rows(vec![-f64::MAX, f64::MAX, f64::MAX], 1, vec![0, 1, 1]).unwrap();
    assert_eq!(certify(&f, &cfg()).unwrap_err(), CertifyError::Overflow);
    // A gap in the class indices is skipped (classes 0 and 3 only).
    let f = Features::from_rows(vec![0.0, 1.0], 1, vec![0, 3]).unwrap();
    let c = certify(&f, &cfg()).unwrap();
    assert_eq!(c.classes, vec![0, 3]);
    assert_eq!(c.thresholds.len(), 1);
    assert!((c.thresholds[0] - 0.5).abs() < 1e-9);
    // A solver that stops early is an error naming clarabel's status, never a verdict.
    let (g, _) = realizable(200, 4, 3, 0.05, 2);
    let early = CertifyConfig {
        max_iter: 2,
        ..cfg()
    };
    match certify(&g, &early) {
        Err(CertifyError::Solver { status, .. }) => {
            assert!(status.contains("MaxIterations"), "{status}")
        }
        other => panic!("expected a solver error, got {other:?}"),
    }
    assert!(
        CertifyError::Solver {
            stage: "certificate LP",
            status: "MaxIterations".into()
        }
        .to_string()
        .contains("MaxIterations")
    );
    // Bad settings.
    for bad in [0.0, 1.0, f64::NAN] {
        let c = CertifyConfig {
            tolerance: bad,
            ..cfg()
        };
        assert!(matches!(certify(&f, &c), Err(CertifyError::Config(_))));
    }
}

#[test]
fn features_from_a_dataset() {
    let path = std::path::Path::new("inline");
    // Two trajectories: 3 steps and 1 step; obs 2, act 1.
    let data = Dataset::from_trajectories(
        path,
        2,
        1,
        vec![
            (
                vec![1.0, 0.0, 1.0, 0.0, 1.0, 0.0],
                vec![1.0, 2.0, 3.0],
                0,
                None,
            ),
            (vec![0.0, 5.0], vec![7.0], 1, None),
        ],
    )
    .unwrap();
    let f = Features::from_dataset(&data, FeatureConfig::default()).unwrap();
    assert_eq!(f.names, ["s0", "s1", "a0"]);
    assert_eq!(f.row(0), &[3.0, 0.0, 6.0]);
    let g = FeatureConfig {
        state_only: true,
        constant: true,
        gamma: 0.5,
    };
    let f = Features::from_dataset(&data, g).unwrap();
    assert_eq!(f.names, ["s0", "s1", "const"]);
    assert_eq!(f.row(0), &[1.75, 0.0, 1.75]);
    assert_eq!(f.row(1), &[0.0, 5.0, 1.0]);
    assert_eq!(f.discount_sums, [1.75, 1.0]);
    for gamma in [0.0, 1.5, f64::NAN] {
        let g = FeatureConfig {
            gamma,
            ..FeatureConfig::default()
        };
        assert!(matches!(
            Features::from_dataset(&data, g),
            Err(CertifyError::Gamma(_))
        ));
    }
}
