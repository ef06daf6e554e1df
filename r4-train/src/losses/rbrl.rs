//! Rating-based RL's cross-entropy over return intervals.

/// The RbRL steepness `k` of White et al.
pub const RBRL_K: f64 = 30.0;

/// The batch's min–max normalisation `R̃ = (R − min) / (max − min)`, with
/// all-equal returns mapped to 0.
struct MinMax {
    imin: usize,
    imax: usize,
    min: f64,
    range: f64,
    /// Whether the returns differ (else `R̃ = 0` with no gradient).
    spread: bool,
}

impl MinMax {
    fn of(returns: &[f64]) -> Self {
        let (mut imin, mut imax) = (0, 0);
        for (i, &r) in returns.iter().enumerate() {
            if r < returns[imin] {
                imin = i;
            }
            if r > returns[imax] {
                imax = i;
            }
        }
        let range = returns[imax] - returns[imin];
        let spread = range > 1e-12 * returns[imax].abs().max(returns[imin].abs()).max(1e-300);
        Self {
            imin,
            imax,
            min: returns[imin],
            range,
            spread,
        }
    }

    fn normalise(&self, r: f64) -> f64 {
        if self.spread {
            (r - self.min) / self.range
        } else {
            0.0
        }
    }

    /// Adds `∂loss/∂R` to `grad` given `d[i] = ∂loss/∂R̃_i` (through the
    /// min and the max too).
    fn backprop(&self, returns: &[f64], d: &[f64], grad: &mut [f64]) {
        if !self.spread {
            return;
        }
        for (i, &di) in d.iter().enumerate() {
            let rt = self.normalise(returns[i]);
            grad[i] += di / self.range;
            grad[self.imin] += di * (rt - 1.0) / self.range;
            grad[self.imax] += di * (-rt) / self.range;
        }
    }
}

/// Mean RbRL cross-entropy of a batch (`classes` in `0..num_classes`);
/// `grad` receives `∂loss/∂returns` (through the min–max normalisation too).
/// With all returns equal the normalised returns are taken as 0 and the
/// gradient is 0.
///
/// ```
/// use r4_train::losses::{rbrl, RBRL_K};
/// let mut g = [0.0; 4];
/// // Returns ordered like the ratings: lower loss than reversed.
/// let good = rbrl(&[0.0, 1.0, 2.0, 3.0], &[0, 0, 1, 1], 2, RBRL_K, &mut g);
/// let bad = rbrl(&[3.0, 2.0, 1.0, 0.0], &[0, 0, 1, 1], 2, RBRL_K, &mut g);
/// assert!(good < bad);
/// ```
pub fn rbrl(returns: &[f64], classes: &[u32], num_classes: usize, k: f64, grad: &mut [f64]) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let n = returns.len();
    if n == 0 {
        return 0.0;
    }
    let mut counts = vec![0usize; num_classes];
    for &c in classes {
        counts[c as usize] += 1;
    }
    // Interval of each present class: (class, lower, upper).
    let mut bins: Vec<(usize, f64, f64)> = Vec::with_capacity(num_classes);
    let mut lo = 0.0;
    let mut seen = 0usize;
    for (c, &m) in counts.iter().enumerate() {
        if m > 0 {
            seen += m;
            let hi = if seen == n {
                1.0
            } else {
                seen as f64 / n as f64
            };
            bins.push((c, lo, hi));
            lo = hi;
        }
    }
    let slot: Vec<usize> = {
        let mut s = vec![usize::MAX; num_classes];
        for (b, &(c, _, _)) in bins.iter().enumerate() {
            s[c] = b;
        }
        s
    };
    let mm = MinMax::of(returns);
    let mut q = vec![0.0f64; bins.len()];
    let mut loss = 0.0;
    let mut d_rt = vec![0.0f64; n];
    for i in 0..n {
        let rt = mm.normalise(returns[i]);
        let mut qmax = f64::NEG_INFINITY;
        for (qb, &(_, a, b)) in q.iter_mut().zip(&bins) {
            *qb = -k * (rt - a) * (rt - b);
            qmax = qmax.max(*qb);
        }
        let z: f64 = q.iter().map(|v| (v - qmax).exp()).sum();
        let y = slot[classes[i] as usize];
        loss += -(q[y] - qmax - z.ln());
        // ∂/∂rt of −log softmax_y = Σ_b (p_b − [b = y]) ∂Q_b/∂rt.
        let mut d = 0.0;
        for (b, (&qb, &(_, lo, hi))) in q.iter().zip(&bins).enumerate() {
            let p = (qb - qmax).exp() / z;
            let t = if b == y { 1.0 } else { 0.0 };
            d += (p - t) * (-k * (2.0 * rt - lo - hi));
        }
        d_rt[i] = d / n as f64;
    }
    mm.backprop(returns, &d_rt, grad);
    loss / n as f64
}

/// The class boundaries of White et al.'s reference code
/// (`reward_model.py`, `train_reward`): the sorted min–max-normalised
/// returns taken at the cumulative class counts of the batch, one per class
/// but the last (whose upper end is 1). Boundary `c` is `sorted[m_c − 1]`
/// where `m_c` counts the batch's trajectories in classes `0..=c`; like the
/// reference (a Python list index), `−1` wraps to the largest value when
/// class 0 is absent. The boundaries are detached: no gradient flows
/// through them.
///
/// ```
/// use r4_train::losses::rbrl_bounds;
/// // Normalised returns 0, .25, .5, 1; two trajectories in class 0.
/// let b = rbrl_bounds(&[0.0, 0.25, 0.5, 1.0], &[0, 0, 1, 1], 2);
/// assert_eq!(b, vec![0.25]);
/// ```
pub fn rbrl_bounds(normalised: &[f64], classes: &[u32], num_classes: usize) -> Vec<f64> {
    let n = normalised.len();
    let mut sorted = normalised.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut counts = vec![0usize; num_classes];
    for &c in classes {
        counts[c as usize] += 1;
    }
    let mut cum = 0usize;
    (0..num_classes.saturating_sub(1))
        .map(|c| {
            cum += counts[c];
            // Python's `np_pred[cum - 1]`: −1 is the last element.
            let at = if cum == 0 { n - 1 } else { cum - 1 };
            sorted[at]
        })
        .collect()
}

/// RbRL as White et al. wrote it (github Dev1nW/Rating-based-Reinforcement-
/// Learning, `reward_model.py`): returns min–max normalised within the
/// batch, class boundaries from [`rbrl_bounds`] (they follow the
/// predictions), logits `Q_c = −k (R̃ − lo_c)(R̃ − hi_c)` with `lo_0 = 0`
/// and `hi_{n−1} = 1` for every class of the scale, present or not, and the
/// mean cross-entropy of the ratings. `grad` receives `∂loss/∂returns` with
/// the boundaries held fixed (they are detached in the reference) and the
/// normalisation differentiated (it is not detached there). With all returns
/// equal (where the reference divides by zero) the loss is taken at
/// `R̃ = 0` and the gradient is 0.
///
/// ```
/// use r4_train::losses::{rbrl_adaptive, RBRL_K};
/// let mut g = [0.0; 4];
/// let good = rbrl_adaptive(&[0.0, 1.0, 2.0, 3.0], &[0, 0, 1, 1], 2, RBRL_K, &mut g);
/// let bad = rbrl_adaptive(&[3.0, 2.0, 1.0, 0.0], &[0, 0, 1, 1], 2, RBRL_K, &mut g);
/// assert!(good < bad);
/// ```
pub fn rbrl_adaptive(
    returns: &[f64],
    classes: &[u32],
    num_classes: usize,
    k: f64,
    grad: &mut [f64],
) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let n = returns.len();
    if n == 0 || num_classes == 0 {
        return 0.0;
    }
    let mm = MinMax::of(returns);
    let pred: Vec<f64> = returns.iter().map(|&r| mm.normalise(r)).collect();
    let bounds = rbrl_bounds(&pred, classes, num_classes);
    let (loss, d_pred) = rbrl_fixed_bounds(&pred, classes, &bounds, k);
    mm.backprop(returns, &d_pred, grad);
    loss
}

/// The mean cross-entropy of `classes` under logits
/// `Q_c = −k (x − lo_c)(x − hi_c)` with the intervals that `bounds` (one per
/// class but the last) cut out of `[0, 1]`, and its gradient in `x`.
fn rbrl_fixed_bounds(x: &[f64], classes: &[u32], bounds: &[f64], k: f64) -> (f64, Vec<f64>) {
    let c = bounds.len() + 1;
    let lo = |j: usize| if j == 0 { 0.0 } else { bounds[j - 1] };
    let hi = |j: usize| if j + 1 == c { 1.0 } else { bounds[j] };
    let n = x.len() as f64;
    let mut q = vec![0.0f64; c];
    let mut loss = 0.0;
    let mut d = vec![0.0f64; x.len()];
    for (i, &xi) in x.iter().enumerate() {
        let mut qmax = f64::NEG_INFINITY;
        for (j, qj) in q.iter_mut().enumerate() {
            *qj = -k * (xi - lo(j)) * (xi - hi(j));
            qmax = qmax.max(*qj);
        }
        let z: f64 = q.iter().map(|v| (v - qmax).exp()).sum();
        let y = classes[i] as usize;
        loss += -(q[y] - qmax - z.ln());
        let mut g = 0.0;
        for (j, &qj) in q.iter().enumerate() {
            let p = (qj - qmax).exp() / z;
            let t = if j == y { 1.0 } else { 0.0 };
            g += (p - t) * (-k * (2.0 * xi - lo(j) - hi(j)));
        }
        d[i] = g / n;
    }
    (loss / n, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from a line-by-line numpy transcription of
    /// `train_reward` in Dev1nW/Rating-based-Reinforcement-Learning
    /// `reward_model.py` (the `num_ratings == 3` and `== 4` branches):
    ///
    /// ```python
    /// pred = (r - r.min()) / (r.max() - r.min())
    /// s = np.sort(pred); cum = np.cumsum(counts)
    /// ub = [s[m - 1] for m in cum[:-1]]        # Python index: -1 wraps
    /// lo = [0] + ub; hi = ub + [1]
    /// Q = np.stack([-(pred - lo[c]) * (pred - hi[c]) * 30 for c in range(C)], 1)
    /// loss = np.mean(-(Q[np.arange(n), y] - logsumexp(Q, axis=1)))
    /// ```
    #[test]
    fn matches_white_et_al_on_fixed_inputs() {
        let r = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1, 0.05, 1.7];
        let y3 = [1u32, 0, 1, 2, 0, 2, 0, 1];
        let mut g = [0.0; 8];
        let l3 = rbrl_adaptive(&r, &y3, 3, RBRL_K, &mut g);
        assert!((l3 - REF_3).abs() < 1e-12, "{l3}");
        // Class 0 absent: its boundary wraps to the largest value, as in the
        // reference.
        let y4 = [1u32, 1, 2, 3, 1, 3, 2, 2];
        let l4 = rbrl_adaptive(&r, &y4, 4, RBRL_K, &mut g);
        assert!((l4 - REF_4).abs() < 1e-12, "{l4}");
    }
    const REF_3: f64 = 0.6563391515207615;
    const REF_4: f64 = 6.663337703555057;

    #[test]
    fn gradient_matches_finite_differences_with_bounds_held() {
        let r = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1, 0.05, 1.7];
        let y = [1u32, 0, 1, 2, 0, 2, 0, 1];
        let mut g = [0.0; 8];
        rbrl_adaptive(&r, &y, 3, RBRL_K, &mut g);
        // The same loss with the boundaries frozen at their values here.
        let (m, big) = (-1.2f64, 2.0f64);
        let pred: Vec<f64> = r.iter().map(|v| (v - m) / (big - m)).collect();
        let bounds = rbrl_bounds(&pred, &y, 3);
        let f = |x: &[f64]| {
            let (lo, hi) = x
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let p: Vec<f64> = x.iter().map(|v| (v - lo) / (hi - lo)).collect();
            rbrl_fixed_bounds(&p, &y, &bounds, RBRL_K).0
        };
        for i in 0..r.len() {
            let h = 1e-6;
            let (mut a, mut b) = (r.to_vec(), r.to_vec());
            a[i] += h;
            b[i] -= h;
            let fd = (f(&a) - f(&b)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{i}: {} vs {fd}",
                g[i]
            );
        }
        // Equal returns: no gradient, a finite loss.
        let l = rbrl_adaptive(&[1.0; 4], &[0, 1, 2, 0], 3, RBRL_K, &mut g[..4]);
        assert!(l.is_finite());
        assert!(g[..4].iter().all(|&v| v == 0.0));
    }
}
