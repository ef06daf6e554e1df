//! The soft certificate: which ratings would have to change.
//!
//! Finding the fewest ratings to change is combinatorial; this finds a small
//! set and *verifies* it:
//!
//! 1. **Relaxation.** Minimise the total hinge violation `Σ ξ_i` with a fixed
//!    margin `δ`: `w·Φ_i + δ − b_k ≤ ξ_i` (upper rows), `−w·Φ_i + δ + b_{k−1}
//!    ≤ ξ_i` (lower rows), `ξ ≥ 0`, with the scale of `w` fixed by the
//!    *anchor* `w·(μ_top − μ_bottom) = 1` (mean features of the highest and
//!    lowest classes). Every separating `w` meets the anchor after positive
//!    scaling, so a zero optimum means feasible; unlike a box on `w`, the
//!    anchor stops the LP from shrinking `w` to spread small violations over
//!    every trajectory.
//! 2. **Exact repair along a direction.** For a fixed `w`, the fewest changes
//!    is a longest subsequence of trajectories, in `w`'s order, whose classes
//!    never decrease (`O(N K)`). Alternating this with the hard certificate
//!    of the kept ratings (which gives a better `w`) shrinks the set.
//! 3. **Verification.** The hard certificate must find the kept ratings
//!    consistent; if ties leave them only weakly ordered, trajectories of its
//!    conflicts are removed greedily until it does.

use serde::Serialize;

use super::features::Features;
use super::lp::{self, Prepared, score_order};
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
    /// Alternations between the exact fixed-direction repair and the hard
    /// certificate of the kept ratings. Default 5.
    pub refinements: usize,
    /// Greedy repair rounds if what is kept is still inconsistent. Default 50.
    pub max_repairs: usize,
}

impl Default for SoftConfig {
    fn default() -> Self {
        Self {
            margin: 1e-3,
            max_trajectories: 50_000,
            refinements: 5,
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
    /// A rating consistent with the kept ones: the class of the nearest kept
    /// trajectory below it in `w`'s order.
    pub suggested_class: u32,
    /// Its return under `w` (original units).
    pub score: f64,
}

/// The soft verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoftResult {
    /// `δ` (anchor units).
    pub margin_used: f64,
    /// `Σ ξ` of the relaxation (anchor units).
    pub total_violation: f64,
    /// Trajectories with a positive violation in the relaxation.
    pub relaxation_support: usize,
    /// Ratings to change, by trajectory index.
    pub flagged: Vec<Flagged>,
    /// The direction whose order the kept ratings follow.
    pub w: Vec<f64>,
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
    lp::push_threshold_rows(&p, &rows, 1, &mut cols);
    for (r, &(i, _)) in rows.iter().enumerate() {
        cols[d + k - 1 + i].push((1 + r, -1.0));
    }
    for i in 0..n {
        cols[d + k - 1 + i].push((1 + m_c + i, -1.0));
    }
    lp::push_box(&mut cols, d, 1 + m_c + n);
    let mut rhs = vec![0.0; 1 + m_c + n + 2 * d];
    rhs[0] = 1.0;
    rhs[1..=m_c].fill(-delta);
    rhs[1 + m_c + n..].fill(wmax);
    let mut q = vec![0.0; nv];
    q[d + k - 1..].fill(1.0);
    let sol = lp::solve("soft certificate LP", &q, cols, &rhs, 1, cfg.opts())?;
    let xi = &sol.x[d + k - 1..];
    let total_violation = xi.iter().map(|v| v.max(0.0)).sum::<f64>();
    let relaxation_support = xi.iter().filter(|v| **v > 1e-3 * delta).count();

    // For a fixed w the fewest changes is exact: keep a longest subsequence
    // whose classes never decrease in w's score order. Alternate with the
    // hard certificate of what is kept.
    let mut w = sol.x[..d].to_vec();
    let mut best_keep = keep_along(&p.scores(&w), &p.cls, k);
    let mut best_w = w.clone();
    for _ in 0..sc.refinements {
        let idx: Vec<usize> = (0..n).filter(|&i| best_keep[i]).collect();
        let c = match certify_rest(f, &idx, cfg)? {
            Some(c) if c.feasible => c,
            _ => break,
        };
        w = c.w;
        let keep = keep_along(&p.scores(&w), &p.cls, k);
        if count(&keep) <= count(&best_keep) {
            break;
        }
        best_keep = keep;
        best_w = w.clone();
    }

    // Verify, repairing greedily with the hard certificate's conflicts (ties
    // in score can leave the kept ratings only weakly ordered).
    let mut rest_margin = 0.0;
    let mut rest_feasible = false;
    for _ in 0..=sc.max_repairs {
        let idx: Vec<usize> = (0..n).filter(|&i| best_keep[i]).collect();
        match certify_rest(f, &idx, cfg)? {
            None => {
                rest_feasible = true;
                break;
            }
            Some(c) if c.feasible => {
                rest_feasible = true;
                rest_margin = c.margin;
                break;
            }
            Some(c) => {
                let top = c.conflicts.first().map_or(0.0, |k| k.weight);
                for k in c.conflicts.iter().filter(|k| k.weight >= 0.5 * top) {
                    best_keep[idx[k.trajectory]] = false;
                }
            }
        }
    }
    let scores = p.scores(&best_w);
    let shift = lp::dot(&best_w, &p.mean);
    let suggested = suggest(&scores, &p.cls, &best_keep);
    let flagged = (0..n)
        .filter(|&i| !best_keep[i])
        .map(|i| Flagged {
            trajectory: i,
            class: f.classes[i],
            suggested_class: p.present[suggested[i]],
            score: scores[i] * p.scale + shift,
        })
        .collect();
    Ok(SoftResult {
        margin_used: delta,
        total_violation,
        relaxation_support,
        flagged,
        w: best_w,
        rest_feasible,
        rest_margin,
    })
}

fn count(keep: &[bool]) -> usize {
    keep.iter().filter(|k| **k).count()
}

/// The hard certificate of the rows `idx` (`None` when fewer than two
/// classes remain: trivially consistent).
fn certify_rest(
    f: &Features,
    idx: &[usize],
    cfg: &CertifyConfig,
) -> Result<Option<super::Certificate>, CertifyError> {
    let sub = f.subset(idx);
    let first = sub.classes.first().copied();
    if sub.classes.iter().all(|&c| Some(c) == first) {
        return Ok(None);
    }
    certify(&sub, cfg).map(Some)
}

/// A longest subsequence of rows, in score order, whose classes never
/// decrease: `O(n k)` dynamic programming with back-pointers.
pub(crate) fn keep_along(scores: &[f64], cls: &[usize], k: usize) -> Vec<bool> {
    let order = score_order(scores, cls);
    let n = scores.len();
    let mut len = vec![0usize; n];
    let mut pred = vec![usize::MAX; n];
    // Best (length, row) of a subsequence ending in class exactly c.
    let mut end: Vec<(usize, usize)> = vec![(0, usize::MAX); k];
    for &i in &order {
        let c = cls[i];
        let (l, j) = end[..=c]
            .iter()
            .copied()
            .fold((0, usize::MAX), |a, b| if b.0 > a.0 { b } else { a });
        len[i] = l + 1;
        pred[i] = j;
        if len[i] > end[c].0 {
            end[c] = (len[i], i);
        }
    }
    let mut keep = vec![false; n];
    let mut at = end
        .iter()
        .copied()
        .fold((0, usize::MAX), |a, b| if b.0 > a.0 { b } else { a })
        .1;
    while at != usize::MAX {
        keep[at] = true;
        at = pred[at];
    }
    keep
}

/// For each row not kept, the class of the nearest kept row below it in
/// score order (above it when none is below); kept rows keep their class.
fn suggest(scores: &[f64], cls: &[usize], keep: &[bool]) -> Vec<usize> {
    let order = score_order(scores, cls);
    let mut out: Vec<usize> = cls.to_vec();
    let first_kept = order.iter().find(|&&i| keep[i]).map_or(0, |&i| cls[i]);
    let mut last = first_kept;
    for &i in &order {
        if keep[i] {
            last = cls[i];
        } else {
            out[i] = last;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::keep_along;

    /// Longest non-decreasing subsequence length by brute force.
    fn brute(cls: &[usize]) -> usize {
        let n = cls.len();
        (0u32..1 << n)
            .filter(|mask| {
                let picked: Vec<usize> = (0..n)
                    .filter(|i| mask & (1 << i) != 0)
                    .map(|i| cls[i])
                    .collect();
                picked.windows(2).all(|w| w[0] <= w[1])
            })
            .map(|m| m.count_ones() as usize)
            .max()
            .unwrap_or(0)
    }

    #[test]
    fn keep_along_is_a_longest_non_decreasing_subsequence() {
        let mut state = 0x1234_5678_9abc_def1u64;
        for _ in 0..200 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let n = 1 + (state % 12) as usize;
            let k = 2 + (state >> 8) as usize % 3;
            let cls: Vec<usize> = (0..n)
                .map(|i| (state >> (16 + 2 * i)) as usize % k)
                .collect();
            // Scores in index order, so the order is the index order.
            let scores: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let keep = keep_along(&scores, &cls, k);
            let kept: Vec<usize> = (0..n).filter(|&i| keep[i]).map(|i| cls[i]).collect();
            assert!(kept.windows(2).all(|w| w[0] <= w[1]), "{cls:?} -> {kept:?}");
            assert_eq!(kept.len(), brute(&cls), "{cls:?}");
        }
        // Equal scores of different classes are never both kept.
        let keep = keep_along(&[0.0, 0.0], &[0, 1], 2);
        assert_eq!(keep.iter().filter(|k| **k).count(), 1);
    }
}
