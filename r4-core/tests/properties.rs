//! Properties of the soft ranks and the rMSE: limits, invariants, gradients
//! against finite differences, and the contract for bad input.

use r4_core::SoftRankError;
use r4_core::loss::{rmse, rmse_scratch_len};
use r4_core::softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig, SoftRanker, Standardize};

struct Rng(u64);
impl Rng {
    fn unif(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.unif().max(1e-300), self.unif());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
    fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| self.normal() * scale).collect()
    }
}

/// Hard ranks, ties sharing the mean of their positions.
fn hard_ranks(x: &[f64]) -> Vec<f64> {
    x.iter()
        .map(|&v| {
            let less = x.iter().filter(|&&u| u < v).count() as f64;
            let equal = x.iter().filter(|&&u| u == v).count() as f64;
            less + (equal - 1.0) / 2.0
        })
        .collect()
}

fn ranks_of(op: &mut dyn SoftRanker, x: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; x.len()];
    op.ranks(x, &mut r).unwrap();
    r
}

fn pav(eps: f64, reg: Regularization) -> Box<Pav<256>> {
    Box::new(Pav::<256>::new(eps, reg).unwrap())
}

#[test]
fn small_eps_recovers_hard_ranks_with_ties() {
    let mut rng = Rng(11);
    for n in [1usize, 2, 3, 7, 20, 256] {
        let mut x: Vec<f64> = rng
            .vec(n, 1.0)
            .iter()
            .map(|v| (v * 4.0).round() / 4.0)
            .collect();
        if n > 3 {
            x[1] = x[0]; // a guaranteed tie
        }
        let want = hard_ranks(&x);
        for reg in [Regularization::L2, Regularization::Kl] {
            let got = ranks_of(&mut *pav(1e-6, reg), &x);
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-6, "{reg:?} n={n}: {g} vs {w}");
            }
        }
        if (2..=64).contains(&n) {
            let mut work = vec![0.0; Sinkhorn::work_len(n)];
            let cfg = SinkhornConfig {
                eps: 1e-4,
                max_iter: 20_000,
                ..SinkhornConfig::default()
            };
            // Distinct values: the squashed points must be further apart than
            // the anchors' spacing for entropic OT to reach the hard ranks.
            let xd: Vec<f64> = (0..n).map(|i| ((i * 7919) % n) as f64).collect();
            let got = ranks_of(&mut Sinkhorn::new(cfg, &mut work).unwrap(), &xd);
            for (g, w) in got.iter().zip(&hard_ranks(&xd)) {
                assert!((g - w).abs() < 0.5, "sinkhorn n={n}: {g} vs {w}");
            }
        }
    }
}

#[test]
fn pav_ranks_sum_to_n_choose_2_and_stay_in_range() {
    let mut rng = Rng(5);
    for &eps in &[1e-3, 0.1, 1.0, 10.0, 1e3] {
        for n in [1usize, 2, 5, 33, 256] {
            let x = rng.vec(n, 2.0);
            for reg in [Regularization::L2, Regularization::Kl] {
                let r = ranks_of(&mut *pav(eps, reg), &x);
                let sum: f64 = r.iter().sum();
                let want = (n * (n - 1)) as f64 / 2.0;
                assert!(
                    (sum - want).abs() < 1e-9 * (1.0 + want),
                    "{reg:?} eps={eps} n={n}: {sum}"
                );
                assert!(r.iter().all(|v| *v >= -1e-9 && *v <= (n - 1) as f64 + 1e-9));
            }
        }
    }
}

fn fd_check(make: &mut dyn FnMut() -> Box<dyn SoftRanker>, x: &[f64], g: &[f64], h: f64, tol: f64) {
    let n = x.len();
    let mut op = make();
    let mut r = vec![0.0; n];
    op.ranks(x, &mut r).unwrap();
    let mut d = vec![0.0; n];
    op.vjp(g, &mut d).unwrap();
    for k in 0..n {
        let mut xp = x.to_vec();
        xp[k] += h;
        let mut xm = x.to_vec();
        xm[k] -= h;
        let rp = ranks_of(&mut *make(), &xp);
        let rm = ranks_of(&mut *make(), &xm);
        let fd: f64 = (0..n).map(|i| g[i] * (rp[i] - rm[i]) / (2.0 * h)).sum();
        let scale = 1.0 + d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(
            (fd - d[k]).abs() <= tol * scale,
            "k={k}: fd {fd} vs vjp {}",
            d[k]
        );
    }
}

#[test]
fn vjps_match_finite_differences() {
    let mut rng = Rng(77);
    for trial in 0..20 {
        let n = 2 + trial % 9;
        let x = rng.vec(n, 1.0);
        let g = rng.vec(n, 1.0);
        for &eps in &[0.3, 1.0, 5.0] {
            for reg in [Regularization::L2, Regularization::Kl] {
                fd_check(
                    &mut || Box::new(Pav::<16>::new(eps, reg).unwrap()),
                    &x,
                    &g,
                    1e-6,
                    1e-5,
                );
            }
        }
        for (&eps, standardize) in [0.05, 0.3, 1.0]
            .iter()
            .flat_map(|e| [(e, Standardize::SigmoidZScore), (e, Standardize::ZScore)])
        {
            let cfg = SinkhornConfig {
                eps,
                standardize,
                tol: 1e-12,
                max_iter: 100_000,
                ..SinkhornConfig::default()
            };
            fd_check(
                &mut || {
                    let work = Box::leak(vec![0.0; Sinkhorn::work_len(16)].into_boxed_slice());
                    Box::new(Sinkhorn::new(cfg, work).unwrap())
                },
                &x,
                &g,
                1e-5,
                1e-4,
            );
        }
    }
}

#[test]
fn rmse_gradient_matches_finite_differences() {
    let mut rng = Rng(3);
    for trial in 0..30 {
        let n = 2 + trial % 6;
        let x = rng.vec(n, 1.5);
        let targets: Vec<f64> = (0..n).map(|i| i as f64).collect();
        for zs in [false, true] {
            for kind in 0..3 {
                let make = || -> Box<dyn SoftRanker> {
                    match kind {
                        0 => Box::new(Pav::<8>::new(1.0, Regularization::L2).unwrap()),
                        1 => Box::new(Pav::<8>::new(0.5, Regularization::Kl).unwrap()),
                        _ => {
                            let work =
                                Box::leak(vec![0.0; Sinkhorn::work_len(8)].into_boxed_slice());
                            let cfg = SinkhornConfig {
                                eps: 0.2,
                                tol: 1e-12,
                                max_iter: 100_000,
                                ..SinkhornConfig::default()
                            };
                            Box::new(Sinkhorn::new(cfg, work).unwrap())
                        }
                    }
                };
                let mut scratch = vec![0.0; rmse_scratch_len(n)];
                let mut grad = vec![0.0; n];
                let mut op = make();
                let loss = rmse(&mut *op, &x, &targets, zs, &mut scratch, &mut grad).unwrap();
                assert!(loss >= 0.0);
                let h = 1e-6;
                for k in 0..n {
                    let mut xp = x.clone();
                    xp[k] += h;
                    let mut xm = x.clone();
                    xm[k] -= h;
                    let mut tmp = vec![0.0; n];
                    let lp = rmse(&mut *make(), &xp, &targets, zs, &mut scratch, &mut tmp).unwrap();
                    let lm = rmse(&mut *make(), &xm, &targets, zs, &mut scratch, &mut tmp).unwrap();
                    let fd = (lp - lm) / (2.0 * h);
                    assert!(
                        (fd - grad[k]).abs() < 1e-5 * (1.0 + grad[k].abs()),
                        "kind {kind} zscore {zs} k={k}: fd {fd} vs {}",
                        grad[k]
                    );
                }
            }
        }
    }
}

#[test]
fn zscored_rmse_is_scale_and_shift_invariant() {
    let x = [0.3, -1.2, 2.5, 0.9];
    let t = [0.0, 1.0, 2.0, 3.0];
    let mut s = [0.0; 12];
    let mut g1 = [0.0; 4];
    let mut g2 = [0.0; 4];
    let mut op = Pav::<4>::new(1.0, Regularization::L2).unwrap();
    let l1 = rmse(&mut op, &x, &t, true, &mut s, &mut g1).unwrap();
    let x2: Vec<f64> = x.iter().map(|v| v * 1e6 + 42.0).collect();
    let l2 = rmse(&mut op, &x2, &t, true, &mut s, &mut g2).unwrap();
    // Equal up to the 1e-8 added to the standard deviation.
    assert!((l1 - l2).abs() < 1e-7, "{l1} vs {l2}");
    for (a, b) in g1.iter().zip(&g2) {
        assert!(
            (a - b * 1e6).abs() < 1e-6 * (1.0 + a.abs()),
            "{a} vs {}",
            b * 1e6
        );
    }
}

#[test]
fn non_finite_inputs_are_errors_and_leave_outputs_untouched() {
    let mut work = vec![0.0; Sinkhorn::work_len(4)];
    let mut sk = Sinkhorn::new(SinkhornConfig::default(), &mut work).unwrap();
    let mut p = Pav::<4>::new(1.0, Regularization::L2).unwrap();
    let mut k = Pav::<4>::new(1.0, Regularization::Kl).unwrap();
    let ops: [&mut dyn SoftRanker; 3] = [&mut p, &mut k, &mut sk];
    for op in ops {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut r = [7.0; 4];
            assert_eq!(
                op.ranks(&[0.0, 1.0, bad, 2.0], &mut r),
                Err(SoftRankError::NonFinite { index: 2 })
            );
            assert_eq!(r, [7.0; 4]);
        }
        // vjp without a successful forward pass
        let mut d = [0.0; 4];
        assert_eq!(op.vjp(&[1.0; 4], &mut d), Err(SoftRankError::NotComputed));
        let mut r = [0.0; 4];
        op.ranks(&[0.0, 1.0, 3.0, 2.0], &mut r).unwrap();
        assert_eq!(
            op.vjp(&[1.0, f64::NAN, 0.0, 0.0], &mut d),
            Err(SoftRankError::NonFinite { index: 1 })
        );
        assert_eq!(op.vjp(&[1.0; 3], &mut d), Err(SoftRankError::NotComputed));
        assert!(op.ranks(&[0.0; 5], &mut [0.0; 5]).is_err(), "capacity");
        assert!(op.ranks(&[0.0; 4], &mut [0.0; 3]).is_err(), "length");
    }
    for eps in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-320, 1e301] {
        assert_eq!(
            Pav::<4>::new(eps, Regularization::L2).unwrap_err(),
            SoftRankError::InvalidEpsilon
        );
        let mut w = [0.0; 64];
        assert!(Sinkhorn::new(SinkhornConfig::with_eps(eps), &mut w).is_err());
    }
    let mut scratch = [0.0; 11];
    let mut g = [0.0; 4];
    assert!(matches!(
        rmse(
            &mut p_new(),
            &[0.0; 4],
            &[0.0; 4],
            false,
            &mut scratch,
            &mut g
        ),
        Err(SoftRankError::ScratchTooSmall {
            needed: 12,
            found: 11
        })
    ));
    let mut scratch = [0.0; 12];
    assert!(
        rmse(
            &mut p_new(),
            &[0.0; 4],
            &[0.0, f64::NAN, 0.0, 0.0],
            false,
            &mut scratch,
            &mut g
        )
        .is_err()
    );
}

fn p_new() -> Pav<4> {
    Pav::<4>::new(1.0, Regularization::L2).unwrap()
}

#[test]
fn huge_values_give_finite_exact_ranks() {
    let x = [1e30, -1e30, 3e29, 1e30 * (1.0 + 1e-12), f64::MAX, -f64::MAX];
    let want = hard_ranks(&x);
    for reg in [Regularization::L2, Regularization::Kl] {
        for &eps in &[1e-300, 1.0, 1e10] {
            let mut op = Pav::<8>::new(eps, reg).unwrap();
            let r = ranks_of(&mut op, &x);
            for (g, w) in r.iter().zip(&want) {
                assert!((g - w).abs() < 1e-9, "{reg:?} eps={eps}: {r:?}");
            }
            let mut d = [0.0; 6];
            op.vjp(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], &mut d).unwrap();
            assert!(d.iter().all(|v| v.is_finite()));
        }
    }
    let mut work = vec![0.0; Sinkhorn::work_len(6)];
    let mut sk = Sinkhorn::new(SinkhornConfig::with_eps(0.01), &mut work).unwrap();
    let r = ranks_of(&mut sk, &x);
    assert!(
        r.iter().all(|v| v.is_finite() && *v >= 0.0 && *v <= 5.0),
        "{r:?}"
    );
    let mut d = [0.0; 6];
    sk.vjp(&[1.0; 6], &mut d).unwrap();
    assert!(d.iter().all(|v| v.is_finite()), "{d:?}");
    // All equal: ranks are the mean position, for every operator.
    for reg in [Regularization::L2, Regularization::Kl] {
        let r = ranks_of(&mut *pav(1.0, reg), &[1e30; 5]);
        assert!(r.iter().all(|v| (v - 2.0).abs() < 1e-9), "{r:?}");
    }
    let mut work = vec![0.0; Sinkhorn::work_len(5)];
    let r = ranks_of(
        &mut Sinkhorn::new(SinkhornConfig::default(), &mut work).unwrap(),
        &[3.0; 5],
    );
    assert!(r.iter().all(|v| (v - 2.0).abs() < 1e-6), "{r:?}");
}

#[test]
fn empty_and_single_inputs() {
    for reg in [Regularization::L2, Regularization::Kl] {
        let mut op = pav(1.0, reg);
        assert!(ranks_of(&mut *op, &[]).is_empty());
        assert_eq!(ranks_of(&mut *op, &[5.0]), vec![0.0]);
        let mut d = [9.0];
        op.vjp(&[3.0], &mut d).unwrap();
        assert_eq!(d, [0.0]);
    }
    let mut work = vec![0.0; Sinkhorn::work_len(1)];
    let mut sk = Sinkhorn::new(SinkhornConfig::default(), &mut work).unwrap();
    assert_eq!(ranks_of(&mut sk, &[5.0]), vec![0.0]);
    let mut d = [9.0];
    sk.vjp(&[3.0], &mut d).unwrap();
    assert_eq!(d, [0.0]);
}

#[test]
fn pav_gradient_vanishes_once_returns_spread_beyond_eps() {
    // Documented trap: wrong order, far apart => exactly zero gradient.
    let mut op = Pav::<4>::new(1.0, Regularization::L2).unwrap();
    let mut s = [0.0; 12];
    let mut g = [1.0; 4];
    let t = [0.0, 1.0, 2.0, 3.0];
    let l = rmse(&mut op, &[30.0, 20.0, 10.0, 0.0], &t, false, &mut s, &mut g).unwrap();
    assert!(l > 4.0);
    assert_eq!(g, [0.0; 4]);
    // Z-scoring the group restores a useful gradient.
    rmse(&mut op, &[30.0, 20.0, 10.0, 0.0], &t, true, &mut s, &mut g).unwrap();
    assert!(g[3] < 0.0 && g[0] > 0.0, "{g:?}");
}
