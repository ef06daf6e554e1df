//! The O(N²) pairwise LP, the reference the threshold LP is tested against.

use super::features::Features;
use super::lp::{self, Prepared};
use super::{CertifyConfig, CertifyError};

/// Largest pairwise rows accepted (the LP has one row per pair of
/// trajectories from different classes).
pub const MAX_PAIRS: usize = 2_000_000;

/// The optimal margin of the pairwise LP: maximise `s` subject to
/// `w·(Φ_j − Φ_i) ≥ s` for every pair with `class_i < class_j` and `‖w‖_∞ ≤
/// 1`, returned as `s / 2` so that it is comparable with
/// [`Certificate::margin`](super::Certificate::margin). Negative or zero
/// means infeasible.
///
/// ```
/// use r4_train::certify::{Features, pairwise_margin, CertifyConfig};
/// let f = Features::from_rows(vec![0.0, 1.0, 2.0, 3.0], 1, vec![0, 0, 1, 1]).unwrap();
/// let m = pairwise_margin(&f, &CertifyConfig::default()).unwrap();
/// assert!((m - 0.5).abs() < 1e-6);
/// ```
pub fn pairwise_margin(f: &Features, cfg: &CertifyConfig) -> Result<f64, CertifyError> {
    let p = Prepared::new(f)?;
    let mut counts = vec![0usize; p.k];
    for &c in &p.cls {
        counts[c] += 1;
    }
    let pairs: usize = (0..p.k)
        .map(|a| counts[a] * counts[a + 1..].iter().sum::<usize>())
        .sum();
    if pairs > MAX_PAIRS {
        return Err(CertifyError::Config(format!(
            "{pairs} pairs: the pairwise LP is limited to {MAX_PAIRS}"
        )));
    }
    let d = p.d;
    let mut cols: Vec<Vec<(usize, f64)>> = (0..=d).map(|_| Vec::new()).collect();
    let mut r = 0;
    for i in 0..p.n {
        for j in 0..p.n {
            if p.cls[i] < p.cls[j] {
                for (col, (a, b)) in cols.iter_mut().zip(p.row(i).iter().zip(p.row(j))) {
                    if a != b {
                        col.push((r, a - b));
                    }
                }
                cols[d].push((r, 1.0));
                r += 1;
            }
        }
    }
    lp::push_box(&mut cols, d, r);
    let mut rhs = vec![0.0; r + 2 * d];
    rhs[r..].fill(1.0);
    let mut q = vec![0.0; d + 1];
    q[d] = -1.0;
    let sol = lp::solve("pairwise LP", &q, cols, &rhs, 0, cfg.opts())?;
    Ok(sol.x[d] / 2.0 * p.scale)
}
