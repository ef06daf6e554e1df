//! How far raters agree: Kendall's tau-b between each pair of raters on the
//! trajectories both rated, Krippendorff's alpha for ordinal data over all
//! raters, and the trajectories on which they disagree most.
//!
//! ```
//! use r4_train::studio::agreement::krippendorff_alpha_ordinal;
//! // Two raters, three units; `None` where a rater gave no rating.
//! let units = vec![vec![Some(0), Some(0)], vec![Some(1), Some(1)], vec![Some(2), Some(1)]];
//! let a = krippendorff_alpha_ordinal(&units, 3).unwrap();
//! assert!(a > 0.5 && a < 1.0);
//! ```

use serde::Serialize;

use crate::metrics::kendall_tau_b;

/// Krippendorff's alpha with the ordinal difference function, over `units`
/// (`units[u][rater]`: the class `0..classes` a rater gave unit `u`, or
/// `None`). Units with fewer than two ratings are not pairable and are left
/// out. `None` when fewer than two pairable values exist or every value is
/// the same (alpha is undefined then).
///
/// Following Krippendorff (2011), "Computing Krippendorff's alpha-
/// reliability": the coincidence matrix `o_ck` counts the ordered pairs of
/// values within each unit, each unit weighted by `1/(m_u − 1)`; the ordinal
/// distance is `δ²_ck = (Σ_{g=c..k} n_g − (n_c + n_k)/2)²`; and
/// `α = 1 − (n − 1) Σ o_ck δ²_ck / Σ n_c n_k δ²_ck`.
pub fn krippendorff_alpha_ordinal(units: &[Vec<Option<u32>>], classes: usize) -> Option<f64> {
    let mut o = vec![0.0f64; classes * classes];
    for u in units {
        let vals: Vec<usize> = u
            .iter()
            .flatten()
            .map(|&v| v as usize)
            .filter(|&v| v < classes)
            .collect();
        let m = vals.len();
        if m < 2 {
            continue;
        }
        let w = 1.0 / (m - 1) as f64;
        for (i, &a) in vals.iter().enumerate() {
            for (j, &b) in vals.iter().enumerate() {
                if i != j {
                    o[a * classes + b] += w;
                }
            }
        }
    }
    let nc: Vec<f64> = (0..classes)
        .map(|c| (0..classes).map(|k| o[c * classes + k]).sum())
        .collect();
    let n: f64 = nc.iter().sum();
    if n < 2.0 {
        return None;
    }
    let delta2 = |c: usize, k: usize| -> f64 {
        let (lo, hi) = (c.min(k), c.max(k));
        let s: f64 = nc[lo..=hi].iter().sum::<f64>() - (nc[c] + nc[k]) / 2.0;
        s * s
    };
    let (mut d_o, mut d_e) = (0.0, 0.0);
    for c in 0..classes {
        for k in 0..classes {
            let d = delta2(c, k);
            d_o += o[c * classes + k] * d;
            d_e += nc[c] * nc[k] * d;
        }
    }
    if d_e == 0.0 {
        return None;
    }
    Some(1.0 - (n - 1.0) * d_o / d_e)
}

/// Tau-b between two raters.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PairAgreement {
    /// First rater.
    pub a: String,
    /// Second rater.
    pub b: String,
    /// Trajectories both rated.
    pub common: usize,
    /// Kendall's tau-b of their ratings on those (`None` with fewer than two
    /// or when one rater gave one class to all).
    pub tau_b: Option<f64>,
}

/// A trajectory the raters disagree on.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Disagreement {
    /// Trajectory.
    pub traj: usize,
    /// Highest minus lowest rating.
    pub spread: u32,
    /// Each rater's rating.
    pub ratings: Vec<(String, u32)>,
}

/// Agreement among all raters.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Agreement {
    /// Raters.
    pub raters: Vec<String>,
    /// Every pair of raters.
    pub pairs: Vec<PairAgreement>,
    /// Krippendorff's alpha (ordinal) over every trajectory with two or more
    /// ratings.
    pub alpha: Option<f64>,
    /// Trajectories with two or more ratings.
    pub multiply_rated: usize,
    /// The trajectories with the largest spread, largest first (at most
    /// `top`; ties by trajectory index).
    pub disagreements: Vec<Disagreement>,
}

/// Agreement of `raters` given `current[traj][rater]` ratings.
///
/// ```
/// use r4_train::studio::agreement::agreement;
/// let raters = vec!["ann".to_string(), "bob".to_string()];
/// let cur = vec![vec![Some(0), Some(0)], vec![Some(2), Some(0)], vec![Some(1), None]];
/// let a = agreement(&raters, &cur, 3, 10);
/// assert_eq!(a.pairs[0].common, 2);
/// assert_eq!(a.disagreements[0].traj, 1);
/// ```
pub fn agreement(
    raters: &[String],
    current: &[Vec<Option<u32>>],
    classes: usize,
    top: usize,
) -> Agreement {
    let mut pairs = Vec::new();
    for a in 0..raters.len() {
        for b in a + 1..raters.len() {
            let (x, y): (Vec<f64>, Vec<f64>) = current
                .iter()
                .filter_map(|row| match (row.get(a).copied()?, row.get(b).copied()?) {
                    (Some(p), Some(q)) => Some((p as f64, q as f64)),
                    _ => None,
                })
                .unzip();
            pairs.push(PairAgreement {
                a: raters[a].clone(),
                b: raters[b].clone(),
                common: x.len(),
                tau_b: if x.len() >= 2 {
                    kendall_tau_b(&x, &y)
                } else {
                    None
                },
            });
        }
    }
    let mut dis: Vec<Disagreement> = current
        .iter()
        .enumerate()
        .filter_map(|(t, row)| {
            let r: Vec<(String, u32)> = row
                .iter()
                .enumerate()
                .filter_map(|(k, g)| g.map(|g| (raters[k].clone(), g)))
                .collect();
            if r.len() < 2 {
                return None;
            }
            let hi = r.iter().map(|x| x.1).max()?;
            let lo = r.iter().map(|x| x.1).min()?;
            Some(Disagreement {
                traj: t,
                spread: hi - lo,
                ratings: r,
            })
        })
        .collect();
    let multiply_rated = dis.len();
    dis.retain(|d| d.spread > 0);
    dis.sort_by(|p, q| q.spread.cmp(&p.spread).then(p.traj.cmp(&q.traj)));
    dis.truncate(top);
    Agreement {
        raters: raters.to_vec(),
        pairs,
        alpha: krippendorff_alpha_ordinal(current, classes),
        multiply_rated,
        disagreements: dis,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Krippendorff (2011)'s example reliability data: 4 observers, 12
    /// units, values 1..5 (shifted to 0..4 here). The reference values, from
    /// the `krippendorff` Python package 0.8 (`level_of_measurement=
    /// "ordinal"`) and the paper: ordinal alpha = 0.8153875037548814.
    #[test]
    fn matches_krippendorffs_example() {
        let n = None;
        let obs: [[Option<u32>; 12]; 4] = [
            [
                Some(1),
                Some(2),
                Some(3),
                Some(3),
                Some(2),
                Some(1),
                Some(4),
                Some(1),
                Some(2),
                n,
                n,
                n,
            ],
            [
                Some(1),
                Some(2),
                Some(3),
                Some(3),
                Some(2),
                Some(2),
                Some(4),
                Some(1),
                Some(2),
                Some(5),
                n,
                Some(3),
            ],
            [
                n,
                Some(3),
                Some(3),
                Some(3),
                Some(2),
                Some(3),
                Some(4),
                Some(2),
                Some(2),
                Some(5),
                Some(1),
                n,
            ],
            [
                Some(1),
                Some(2),
                Some(3),
                Some(3),
                Some(2),
                Some(4),
                Some(4),
                Some(1),
                Some(2),
                Some(5),
                Some(1),
                n,
            ],
        ];
        let units: Vec<Vec<Option<u32>>> = (0..12)
            .map(|u| obs.iter().map(|r| r[u].map(|v| v - 1)).collect())
            .collect();
        let a = krippendorff_alpha_ordinal(&units, 5).unwrap();
        assert!((a - 0.8153875037548814).abs() < 1e-12, "{a}");
    }

    /// A second case from the same package: 3 raters, 6 units, values in
    /// `0..3` (`value_domain=[0, 1, 2]`): 0.7666666666666666.
    #[test]
    fn matches_the_reference_on_a_small_case() {
        let n = None;
        let raters = [
            [Some(0), Some(1), Some(2), n, Some(1), Some(0)],
            [Some(0), Some(2), Some(2), Some(1), Some(1), n],
            [Some(1), Some(1), Some(2), Some(1), n, Some(0)],
        ];
        let units: Vec<Vec<Option<u32>>> = (0..6)
            .map(|u| raters.iter().map(|r| r[u]).collect())
            .collect();
        let a = krippendorff_alpha_ordinal(&units, 3).unwrap();
        assert!((a - 0.7666666666666666).abs() < 1e-12, "{a}");
    }

    #[test]
    fn undefined_cases_are_none() {
        assert_eq!(krippendorff_alpha_ordinal(&[], 3), None);
        let same = vec![vec![Some(1), Some(1)], vec![Some(1), Some(1)]];
        assert_eq!(krippendorff_alpha_ordinal(&same, 3), None);
        let perfect = vec![vec![Some(0), Some(0)], vec![Some(2), Some(2)]];
        assert_eq!(krippendorff_alpha_ordinal(&perfect, 3), Some(1.0));
    }
}
