//! Ranking metrics of predicted returns: Kendall's tau-b against true returns
//! (the Trajectory Alignment Coefficient of the R4 paper) and pairwise accuracy
//! against rating classes.

/// Kendall's tau-b of `x` against `y`, O(n log n), ties handled as in
/// `scipy.stats.kendalltau`. `None` when undefined (n < 2, or one side constant).
///
/// ```
/// use r4_train::metrics::kendall_tau_b;
/// assert_eq!(kendall_tau_b(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), Some(1.0));
/// assert_eq!(kendall_tau_b(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), Some(-1.0));
/// assert_eq!(kendall_tau_b(&[1.0, 1.0], &[1.0, 2.0]), None);
/// ```
pub fn kendall_tau_b(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len();
    if n != y.len() || n < 2 || x.iter().chain(y).any(|v| v.is_nan()) {
        return None;
    }
    // Dense ranks of y (1-based), then sort by (x, y).
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| y[a].total_cmp(&y[b]));
    let mut yr = vec![0usize; n];
    let mut r = 0;
    for (k, &i) in idx.iter().enumerate() {
        if k == 0 || y[i] != y[idx[k - 1]] {
            r += 1;
        }
        yr[i] = r;
    }
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]).then(yr[a].cmp(&yr[b])));
    let xs: Vec<f64> = idx.iter().map(|&i| x[i]).collect();
    let ys: Vec<usize> = idx.iter().map(|&i| yr[i]).collect();
    // Discordant pairs with a Fenwick tree over y ranks.
    let sup = r + 1;
    let mut tree = vec![0u64; sup];
    let (mut i, mut k) = (0usize, 0usize);
    let mut dis: i128 = 0;
    while i < n {
        while k < n && xs[i] == xs[k] {
            dis += i as i128;
            let mut j = ys[k];
            while j != 0 {
                dis -= tree[j] as i128;
                j &= j - 1;
            }
            k += 1;
        }
        while i < k {
            let mut j = ys[i];
            while j < sup {
                tree[j] += 1;
                j += j & j.wrapping_neg();
            }
            i += 1;
        }
    }
    let pairs = |runs: &mut dyn Iterator<Item = usize>| -> i128 {
        runs.map(|c| (c as i128) * (c as i128 - 1) / 2).sum()
    };
    let run_lengths = |same: &dyn Fn(usize) -> bool| {
        let mut out = Vec::new();
        let mut c = 1;
        for j in 1..n {
            if same(j) {
                c += 1;
            } else {
                out.push(c);
                c = 1;
            }
        }
        out.push(c);
        out
    };
    let ntie = pairs(&mut run_lengths(&|j| xs[j] == xs[j - 1] && ys[j] == ys[j - 1]).into_iter());
    let xtie = pairs(&mut run_lengths(&|j| xs[j] == xs[j - 1]).into_iter());
    let mut ysorted = ys.clone();
    ysorted.sort_unstable();
    let ytie = pairs(&mut run_lengths(&|j| ysorted[j] == ysorted[j - 1]).into_iter());
    let tot = (n as i128) * (n as i128 - 1) / 2;
    if tot == xtie || tot == ytie {
        return None;
    }
    let con_minus_dis = tot - xtie - ytie + ntie - 2 * dis;
    let tau = con_minus_dis as f64 / ((tot - xtie) as f64).sqrt() / ((tot - ytie) as f64).sqrt();
    Some(tau.clamp(-1.0, 1.0))
}

/// Fraction of pairs of trajectories from different classes whose predicted
/// returns are ordered like their classes (ties count one half). `None` when
/// there is no such pair.
///
/// ```
/// use r4_train::metrics::pairwise_accuracy;
/// assert_eq!(pairwise_accuracy(&[0.1, 0.5, 0.9], &[0, 1, 2]), Some(1.0));
/// assert_eq!(pairwise_accuracy(&[0.5, 0.5], &[0, 1]), Some(0.5));
/// ```
pub fn pairwise_accuracy(pred: &[f64], class: &[u32]) -> Option<f64> {
    if pred.len() != class.len() || pred.is_empty() {
        return None;
    }
    let k = class.iter().max().map_or(0, |&m| m as usize + 1);
    let mut idx: Vec<usize> = (0..pred.len()).collect();
    idx.sort_by(|&a, &b| pred[a].total_cmp(&pred[b]));
    let mut seen = vec![0u64; k];
    let mut group = vec![0u64; k];
    let (mut correct, mut i) = (0.0f64, 0);
    while i < idx.len() {
        let mut j = i;
        while j < idx.len() && pred[idx[j]] == pred[idx[i]] {
            j += 1;
        }
        group.iter_mut().for_each(|g| *g = 0);
        for &t in &idx[i..j] {
            let c = class[t] as usize;
            correct += seen[..c].iter().sum::<u64>() as f64;
            group[c] += 1;
        }
        // Ties inside the group between different classes: one half each.
        let gsum: u64 = group.iter().sum();
        let same: u64 = group.iter().map(|g| g * g.saturating_sub(1) / 2).sum();
        correct += 0.5 * ((gsum * gsum.saturating_sub(1) / 2 - same) as f64);
        for c in 0..k {
            seen[c] += group[c];
        }
        i = j;
    }
    let mut counts = vec![0u64; k];
    for &c in class {
        counts[c as usize] += 1;
    }
    let total: u64 = (0..k)
        .flat_map(|a| (a + 1..k).map(move |b| (a, b)))
        .map(|(a, b)| counts[a] * counts[b])
        .sum();
    if total == 0 {
        None
    } else {
        Some(correct / total as f64)
    }
}

/// Metrics of predicted returns on one dataset.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, Default)]
pub struct Metrics {
    /// Pairwise accuracy across classes.
    pub pairwise_accuracy: Option<f64>,
    /// Kendall's tau-b against the true return (when the data has it).
    pub tau_b: Option<f64>,
}

impl Metrics {
    /// Metrics of `pred` (one predicted return per trajectory) on `ds`.
    ///
    /// ```
    /// use r4_train::metrics::Metrics;
    /// let (ds, _) = r4_train::sim::arm::generate(8, 2, 0);
    /// let truth = ds.true_return.clone().unwrap();
    /// let m = Metrics::of(&truth, &ds);
    /// assert_eq!(m.pairwise_accuracy, Some(1.0));
    /// assert!((m.tau_b.unwrap() - 1.0).abs() < 1e-12);
    /// ```
    pub fn of(pred: &[f64], ds: &crate::data::Dataset) -> Self {
        Self {
            pairwise_accuracy: pairwise_accuracy(pred, &ds.ratings),
            tau_b: ds.true_return.as_ref().and_then(|t| kendall_tau_b(pred, t)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tau_naive(x: &[f64], y: &[f64]) -> Option<f64> {
        let n = x.len();
        let (mut c, mut d, mut tx, mut ty) = (0i64, 0i64, 0i64, 0i64);
        for i in 0..n {
            for j in i + 1..n {
                let a = (x[i] - x[j]).signum() as i64 * ((x[i] != x[j]) as i64);
                let b = (y[i] - y[j]).signum() as i64 * ((y[i] != y[j]) as i64);
                if a == 0 && b == 0 {
                } else if a == 0 {
                    tx += 1;
                } else if b == 0 {
                    ty += 1;
                } else if a == b {
                    c += 1;
                } else {
                    d += 1;
                }
            }
        }
        let den = (((c + d + tx) * (c + d + ty)) as f64).sqrt();
        if den == 0.0 {
            None
        } else {
            Some((c - d) as f64 / den)
        }
    }

    #[test]
    fn tau_b_matches_the_quadratic_definition() {
        let mut s = 7u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            ((s >> 33) % 7) as f64
        };
        for n in [2usize, 3, 10, 57, 200] {
            let x: Vec<f64> = (0..n).map(|_| r()).collect();
            let y: Vec<f64> = (0..n).map(|_| r()).collect();
            let (a, b) = (kendall_tau_b(&x, &y), tau_naive(&x, &y));
            match (a, b) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12, "n={n}: {a} vs {b}"),
                (a, b) => assert_eq!(a, b),
            }
        }
    }

    #[test]
    fn pairwise_accuracy_matches_brute_force() {
        let pred = [0.3, 0.1, 0.1, 0.9, 0.5, 0.5, 0.2];
        let class = [1u32, 0, 1, 2, 2, 0, 1];
        let (mut good, mut tot) = (0.0, 0.0);
        for i in 0..7 {
            for j in 0..7 {
                if class[i] < class[j] {
                    tot += 1.0;
                    if pred[i] < pred[j] {
                        good += 1.0;
                    } else if pred[i] == pred[j] {
                        good += 0.5;
                    }
                }
            }
        }
        assert!((pairwise_accuracy(&pred, &class).unwrap() - good / tot).abs() < 1e-12);
    }
}
