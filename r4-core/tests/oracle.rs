//! Soft ranks and VJPs against the reference implementations' own numbers
//! (fast-soft-sort for PAV, ott-jax for Sinkhorn, IRLL/R4 `rMSE_ot.py` for the
//! z-scored Sinkhorn and the rMSE loss itself): see `tests/data/README.md`.

use r4_core::loss::{rmse, rmse_scratch_len};
use r4_core::softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig, SoftRanker};

use serde_json::Value;

struct Case {
    op: String,
    eps: f64,
    x: Vec<f64>,
    g: Vec<f64>,
    ranks: Vec<f64>,
    vjp: Vec<f64>,
}

/// The numbers of field `k` of case `c`.
fn nums(c: &Value, k: &str) -> Vec<f64> {
    c[k].as_array()
        .unwrap_or_else(|| panic!("field {k}"))
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn cases() -> Vec<Case> {
    cases_in("softrank_cases.json")
}

fn cases_in(file: &str) -> Vec<Case> {
    let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(path).expect("read oracle file");
    let v: Value = serde_json::from_str(&text).expect("parse oracle file");
    v["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|c| Case {
            op: c["op"].as_str().expect("op").to_string(),
            eps: c["eps"].as_f64().expect("eps"),
            x: nums(c, "x"),
            g: nums(c, "g"),
            ranks: nums(c, "ranks"),
            vjp: nums(c, "vjp"),
        })
        .collect()
}

/// Largest error, absolute or relative to the case's largest magnitude when that exceeds 1.
fn err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    got.iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs() / scale)
        .fold(0.0, f64::max)
}

fn run(op: &mut dyn SoftRanker, c: &Case) -> (f64, f64) {
    let n = c.x.len();
    let mut r = vec![0.0; n];
    op.ranks(&c.x, &mut r).unwrap();
    let want = &c.ranks;
    let mut d = vec![0.0; n];
    op.vjp(&c.g, &mut d).unwrap();
    (err(&r, want), err(&d, &c.vjp))
}

#[test]
fn pav_matches_fast_soft_sort() {
    let mut worst = (0.0f64, 0.0f64);
    let mut count = 0;
    for c in cases().iter().filter(|c| c.op.starts_with("pav")) {
        let reg = if c.op == "pav_l2" {
            Regularization::L2
        } else {
            Regularization::Kl
        };
        let mut op = Pav::<64>::new(c.eps, reg).unwrap();
        let (er, ev) = run(&mut op, c);
        assert!(
            er <= 1e-4,
            "{} eps {} n {}: rank error {er}",
            c.op,
            c.eps,
            c.x.len()
        );
        assert!(
            ev <= 1e-4,
            "{} eps {} n {}: vjp error {ev}",
            c.op,
            c.eps,
            c.x.len()
        );
        worst = (worst.0.max(er), worst.1.max(ev));
        count += 1;
    }
    assert!(count >= 300, "only {count} PAV cases");
    println!(
        "PAV: {count} cases, worst rank error {:.2e}, worst vjp error {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn sinkhorn_matches_ott_jax() {
    let mut worst = std::collections::BTreeMap::<String, (f64, f64)>::new();
    let mut count = 0;
    for c in cases().iter().filter(|c| c.op == "sinkhorn") {
        let n = c.x.len();
        let mut work = vec![0.0; Sinkhorn::work_len(n)];
        let mut op = Sinkhorn::new(SinkhornConfig::with_eps(c.eps), &mut work).unwrap();
        let (er, ev) = run(&mut op, c);
        assert!(er <= 2e-3, "sinkhorn eps {} n {n}: rank error {er}", c.eps);
        assert!(ev <= 2e-3, "sinkhorn eps {} n {n}: vjp error {ev}", c.eps);
        let e = worst.entry(format!("{}", c.eps)).or_default();
        *e = (e.0.max(er), e.1.max(ev));
        count += 1;
    }
    assert!(count >= 100, "only {count} Sinkhorn cases");
    for (eps, (er, ev)) in worst {
        println!("Sinkhorn eps {eps}: worst rank error {er:.2e}, worst vjp error {ev:.2e}");
    }
}

#[test]
fn zscored_sinkhorn_matches_the_r4_authors_ot_code() {
    let cases = cases_in("rmse_ot_cases.json");
    assert!(cases.len() >= 15, "only {} cases", cases.len());
    for c in &cases {
        assert_eq!(c.op, "sinkhorn_zscore");
        let n = c.x.len();
        let mut work = vec![0.0; Sinkhorn::work_len(n)];
        let cfg = SinkhornConfig {
            tol: 1e-12,
            max_iter: 100_000,
            ..SinkhornConfig::zscored(c.eps)
        };
        let mut op = Sinkhorn::new(cfg, &mut work).unwrap();
        let (er, ev) = run(&mut op, c);
        assert!(er <= 1e-6, "eps {} n {n}: rank error {er}", c.eps);
        assert!(ev <= 1e-5, "eps {} n {n}: vjp error {ev}", c.eps);
    }
}

/// The loss value and its gradient against the R4 authors' own loss functions
/// (`rMSE_ot.ranking_mse_ot` and `ranking_mse.ranking_mse`, run by
/// `make_rmse_loss_cases.py`).
#[test]
fn rmse_matches_the_r4_authors_loss_functions() {
    let path = format!(
        "{}/tests/data/rmse_loss_cases.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("parse");
    let (mut ot, mut pav) = (0, 0);
    for c in v["cases"].as_array().expect("cases") {
        let (op, eps) = (
            c["op"].as_str().expect("op"),
            c["eps"].as_f64().expect("eps"),
        );
        let (x, targets, want_grad) = (nums(c, "x"), nums(c, "targets"), nums(c, "grad"));
        let want = c["loss"].as_f64().expect("loss");
        let n = x.len();
        let mut scratch = vec![0.0; rmse_scratch_len(n)];
        let mut grad = vec![0.0; n];
        let (loss, tol) = match op {
            "rmse_ot" => {
                ot += 1;
                let mut work = vec![0.0; Sinkhorn::work_len(n)];
                let cfg = SinkhornConfig {
                    tol: 1e-12,
                    max_iter: 100_000,
                    ..SinkhornConfig::zscored(eps)
                };
                let mut r = Sinkhorn::new(cfg, &mut work).unwrap();
                let l = rmse(&mut r, &x, &targets, false, &mut scratch, &mut grad).unwrap();
                (l, 1e-6)
            }
            "rmse_pav" => {
                pav += 1;
                let mut r = Pav::<64>::new(eps, Regularization::L2).unwrap();
                let l = rmse(&mut r, &x, &targets, false, &mut scratch, &mut grad).unwrap();
                (l, 1e-9)
            }
            other => panic!("unknown op {other}"),
        };
        let scale = want.abs().max(1.0);
        assert!(
            (loss - want).abs() <= tol * scale,
            "{op} eps {eps} n {n}: loss {loss} against their {want}"
        );
        assert!(
            err(&grad, &want_grad) <= 10.0 * tol,
            "{op} eps {eps} n {n}: gradient {grad:?} against their {want_grad:?}"
        );
    }
    assert!(
        ot >= 50 && pav >= 50,
        "only {ot} OT and {pav} PAV loss cases"
    );
}
