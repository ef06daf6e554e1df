//! The soft certificate: which ratings would have to change.
//!
//! Minimise the total hinge violation `Σ ξ_i` with a fixed margin `δ`:
//! `w·Φ_i + δ − b_k ≤ ξ_i` (upper rows), `−w·Φ_i + δ + b_{k−1} ≤ ξ_i` (lower
//! rows), `ξ ≥ 0`, with the scale of `w` fixed by the *anchor* `w·(μ_top −
//! μ_bottom) = 1` (the mean features of the highest and lowest classes).
//! Every separating `w` meets the anchor after positive scaling, so a zero
//! optimum means feasible; unlike a box on `w`, the anchor stops the LP from
//! shrinking `w` to spread small violations over every trajectory. Its support is the L1 relaxation of the
//! smallest set of ratings to change (the exact problem is combinatorial);
//! the flagged set is then *verified*: the hard certificate must find the
//! remaining ratings consistent, and trajectories of its conflicts are added
//! greedily until it does.

use serde::Serialize;

use super::features::Features;
use super::lp::{self, Prepared};
use super::{CertifyConfig, CertifyError, certify};

/// Soft-certificate settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SoftConfig {
    /// The fixed margin `δ`, in units of the anchor (the score difference
    /// between the highest and lowest class means). Default `1e-3`.
    pub margin: f64,
    /// Most trajectories (the LP has one variable per trajectory). Default
    /// 50 000.
    pub max_trajectories: usize,
    /// Greedy repair rounds after the relaxation. Default 50.
    pub max_repairs: usize,
}

impl Default for SoftConfig {
    fn default() -> Self {
        Self {
            margin: 1e-3,
            max_trajectories: 50_000,
            max_repairs: 50,
        }
    }
}

/// A rating the soft certificate would change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Flagged {
    /// Row index in the input.
    pub trajectory: usize,
    /// Its current rating.
    pub class: u32,
    /// Its hinge violation in the relaxation, in anchor units (0 for ones
    /// added in repair).
    pub violation: f64,
}

/// The soft verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoftResult {
    /// `δ` (anchor units).
    pub margin_used: f64,
    /// `Σ ξ` (anchor units).
    pub total_violation: f64,
    /// Ratings to change, largest violation first.
    pub flagged: Vec<Flagged>,
    /// Whether the ratings left after removing `flagged` are certified
    /// consistent.
    pub rest_feasible: bool,
    /// The certified margin of the rest (0 if not feasible).
    pub rest_margin: f64,
}

/// Runs the soft certificate on `f`.
///
/// ```
/// use r4_train::certify::{soft, CertifyConfig, Features, SoftConfig};
/// // Ordered by the feature except trajectory 2 (rated 0 at x = 5).
/// let x = vec![0.0, 1.0, 5.0, 3.0, 4.0, 6.0];
/// let f = Features::from_rows(x, 1, vec![0, 0, 0, 1, 1, 1]).unwrap();
/// let s = soft(&f, &CertifyConfig::default(), &SoftConfig::default()).unwrap();
/// assert!(s.rest_feasible);
/// assert!(s.flagged.iter().any(|g| g.trajectory == 2));
/// assert!(s.flagged.len() <= 2);
/// ```
pub fn soft(
    f: &Features,
    cfg: &CertifyConfig,
    sc: &SoftConfig,
) -> Result<SoftResult, CertifyError> {
    if !(sc.margin > 0.0 && sc.margin.is_finite()) {
        return Err(CertifyError::Config(format!(
            "soft margin {} is not positive",
            sc.margin
        )));
    }
    if f.n > sc.max_trajectories {
        return Err(CertifyError::Config(format!(
            "{} trajectories: the soft certificate is limited to {}",
            f.n, sc.max_trajectories
        )));
    }
    let p = Prepared::new(f)?;
    let (d, k, n) = (p.d, p.k, p.n);
    // The anchor: the mean score of the highest class exceeds the lowest's by
    // 1. Every separating w satisfies it after positive scaling.
    let mut counts = [0usize; 2];
    for &c in &p.cls {
        if c == 0 {
            counts[0] += 1;
        } else if c == k - 1 {
            counts[1] += 1;
        }
    }
    let mut anchor = vec![0.0f64; d];
    for i in 0..n {
        let c = p.cls[i];
        let (sign, cnt) = if c == 0 {
            (-1.0, counts[0])
        } else if c == k - 1 {
            (1.0, counts[1])
        } else {
            continue;
        };
        for (a, &v) in anchor.iter_mut().zip(p.row(i)) {
            *a += sign * v / cnt as f64;
        }
    }
    let anchor_l1: f64 = anchor.iter().map(|v| v.abs()).sum();
    if anchor_l1 <= 1e-12 {
        return Err(CertifyError::Config(
            "the lowest and highest classes have the same mean features: the soft certificate has no direction to anchor".into(),
        ));
    }
    let delta = sc.margin;
    let wmax = 1e4 / anchor_l1;
    let rows = p.all_rows();
    let m_c = rows.len();
    let nv = d + (k - 1) + n;
    let mut cols: Vec<Vec<(usize, f64)>> = (0..nv).map(|_| Vec::new()).collect();
    // Row 0: the anchor (equality).
    for (j, &a) in anchor.iter().enumerate() {
        if a != 0.0 {
            cols[j].push((0, a));
        }
    }
    for (r0, &(i, upper)) in rows.iter().enumerate() {
        let r = r0 + 1;
        let sign = if upper { 1.0 } else { -1.0 };
        for (j, &v) in p.row(i).iter().enumerate() {
            if v != 0.0 {
                cols[j].push((r, sign * v));
            }
        }
        let c = p.cls[i];
        if upper {
            cols[d + c].push((r, -1.0));
        } else {
            cols[d + c - 1].push((r, 1.0));
        }
        cols[d + k - 1 + i].push((r, -1.0));
    }
    for i in 0..n {
        cols[d + k - 1 + i].push((1 + m_c + i, -1.0));
    }
    for (j, col) in cols.iter_mut().take(d).enumerate() {
        col.push((1 + m_c + n + j, 1.0));
        col.push((1 + m_c + n + d + j, -1.0));
    }
    let mut rhs = vec![0.0; 1 + m_c + n + 2 * d];
    rhs[0] = 1.0;
    rhs[1..=m_c].fill(-delta);
    rhs[1 + m_c + n..].fill(wmax);
    let mut q = vec![0.0; nv];
    q[d + k - 1..].fill(1.0);
    let sol = lp::solve("soft certificate LP", &q, cols, &rhs, 1, cfg.opts())?;
    let xi = &sol.x[d + k - 1..];
    let mut flagged: Vec<Flagged> = xi
        .iter()
        .enumerate()
        .filter(|(_, v)| **v > 1e-3 * delta)
        .map(|(i, v)| Flagged {
            trajectory: i,
            class: f.classes[i],
            violation: *v,
        })
        .collect();
    flagged.sort_by(|a, b| {
        b.violation
            .total_cmp(&a.violation)
            .then(a.trajectory.cmp(&b.trajectory))
    });
    let total_violation = xi.iter().map(|v| v.max(0.0)).sum::<f64>();

    // Verify, repairing greedily with the hard certificate's conflicts.
    let mut removed = vec![false; n];
    for g in &flagged {
        removed[g.trajectory] = true;
    }
    let mut rest_margin = 0.0;
    let mut rest_feasible = false;
    for _ in 0..=sc.max_repairs {
        let keep: Vec<usize> = (0..n).filter(|&i| !removed[i]).collect();
        let sub = f.subset(&keep);
        let classes = {
            let mut c = sub.classes.clone();
            c.sort_unstable();
            c.dedup();
            c.len()
        };
        if classes < 2 {
            rest_feasible = true;
            break;
        }
        let c = certify(&sub, cfg)?;
        if c.feasible {
            rest_feasible = true;
            rest_margin = c.margin;
            break;
        }
        let top = c.conflicts.first().map_or(0.0, |k| k.weight);
        for k in c.conflicts.iter().filter(|k| k.weight >= 0.5 * top) {
            let i = keep[k.trajectory];
            removed[i] = true;
            flagged.push(Flagged {
                trajectory: i,
                class: f.classes[i],
                violation: 0.0,
            });
        }
    }
    Ok(SoftResult {
        margin_used: delta,
        total_violation,
        flagged,
        rest_feasible,
        rest_margin,
    })
}
