//! The baselines' losses on predicted returns, with exact gradients.
//!
//! * [`bradley_terry`]: preferences derived from ratings. Every pair from
//!   different classes says the higher-rated trajectory is preferred:
//!   `−log σ(R_hi − R_lo)`, averaged over pairs.
//! * [`rbrl`]: rating-based RL (White et al., AAAI 2024). Returns are
//!   normalised to `[0, 1]` within the batch, class `i` owns the interval
//!   `[R̄_i, R̄_{i+1}]` whose width is its share of the batch, the logits are
//!   `Q_i = −k (R̃ − R̄_i)(R̃ − R̄_{i+1})`, and the loss is the cross-entropy
//!   of the rating. A class absent from the batch owns no interval and takes
//!   no part in the softmax (the reference code leaves it in with a
//!   zero-width interval, whose logit `−k (R̃ − R̄_i)²` still draws
//!   probability).
//!
//! The R4 loss itself (rMSE over soft ranks) is in `r4_core::loss`.

/// `log(1 + e^x)` without overflow.
fn softplus(x: f64) -> f64 {
    if x > 30.0 {
        x
    } else if x < -30.0 {
        x.exp()
    } else {
        x.exp().ln_1p()
    }
}

fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Mean Bradley–Terry loss over the pairs of `returns` with different
/// `classes`; `grad` receives `∂loss/∂returns`. Returns 0 (and a zero
/// gradient) when every class is the same.
///
/// ```
/// use r4_train::losses::bradley_terry;
/// let mut g = [0.0; 2];
/// let l = bradley_terry(&[0.0, 0.0], &[0, 1], &mut g);
/// assert!((l - std::f64::consts::LN_2).abs() < 1e-12);
/// assert!(g[0] > 0.0 && g[1] < 0.0); // push the better one up
/// ```
pub fn bradley_terry(returns: &[f64], classes: &[u32], grad: &mut [f64]) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let n = returns.len();
    let mut pairs = 0usize;
    let mut loss = 0.0;
    for i in 0..n {
        for j in 0..n {
            if classes[i] < classes[j] {
                // j preferred: −log σ(R_j − R_i) = softplus(R_i − R_j).
                let z = returns[i] - returns[j];
                loss += softplus(z);
                let s = sigmoid(z);
                grad[i] += s;
                grad[j] -= s;
                pairs += 1;
            }
        }
    }
    if pairs == 0 {
        return 0.0;
    }
    let inv = 1.0 / pairs as f64;
    grad.iter_mut().for_each(|g| *g *= inv);
    loss * inv
}

/// The RbRL steepness `k` of White et al.
pub const RBRL_K: f64 = 30.0;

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
    let normalised = range > 1e-12 * returns[imax].abs().max(returns[imin].abs()).max(1e-300);
    let mut q = vec![0.0f64; bins.len()];
    let mut loss = 0.0;
    let mut d_rt = vec![0.0f64; n];
    for i in 0..n {
        let rt = if normalised {
            (returns[i] - returns[imin]) / range
        } else {
            0.0
        };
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
    if normalised {
        for i in 0..n {
            let rt = (returns[i] - returns[imin]) / range;
            grad[i] += d_rt[i] / range;
            grad[imin] += d_rt[i] * (rt - 1.0) / range;
            grad[imax] += d_rt[i] * (-rt) / range;
        }
    }
    loss / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(f: &dyn Fn(&[f64], &mut [f64]) -> f64, x: &[f64]) {
        let mut g = vec![0.0; x.len()];
        f(x, &mut g);
        let mut scratch = vec![0.0; x.len()];
        for i in 0..x.len() {
            let h = 1e-6;
            let mut a = x.to_vec();
            let mut b = x.to_vec();
            a[i] += h;
            b[i] -= h;
            let fd = (f(&a, &mut scratch) - f(&b, &mut scratch)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() <= 1e-6 * (1.0 + fd.abs()),
                "coordinate {i}: analytic {} vs finite difference {fd}",
                g[i]
            );
        }
    }

    #[test]
    fn bradley_terry_gradient_matches_finite_differences() {
        let classes = [0u32, 2, 1, 1, 0, 2];
        let x = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1];
        fd_check(&|r, g| bradley_terry(r, &classes, g), &x);
        // Large gaps stay finite.
        let mut g = [0.0; 2];
        assert!(bradley_terry(&[1e6, -1e6], &[0, 1], &mut g).is_finite());
        assert_eq!(bradley_terry(&[1.0, 2.0], &[1, 1], &mut g), 0.0);
        assert_eq!(g, [0.0, 0.0]);
    }

    #[test]
    fn rbrl_gradient_matches_finite_differences() {
        // Distinct returns; min and max are unique so the normalisation is
        // differentiable.
        let classes = [0u32, 1, 2, 1, 0, 2, 3, 3];
        let x = [0.1, 0.45, 0.9, 0.3, -0.2, 0.7, 1.3, 0.95];
        fd_check(&|r, g| rbrl(r, &classes, 4, RBRL_K, g), &x);
        fd_check(&|r, g| rbrl(r, &classes, 4, 2.0, g), &x);
    }

    #[test]
    fn rbrl_handles_a_missing_class() {
        // Class 1 absent: classes 0 and 2 split [0, 1] by their shares, and
        // the softmax runs over two classes only.
        let classes = [0u32, 0, 2, 2];
        let x = [0.0, 0.2, 0.8, 1.0];
        let mut g = [0.0; 4];
        let with_gap = rbrl(&x, &classes, 3, RBRL_K, &mut g);
        let compact = rbrl(&x, &[0, 0, 1, 1], 2, RBRL_K, &mut g);
        assert!((with_gap - compact).abs() < 1e-12);
        fd_check(
            &|r, g| rbrl(r, &classes, 3, RBRL_K, g),
            &[0.0, 0.25, 0.8, 1.0],
        );
        // Perfectly placed returns give a low loss.
        assert!(with_gap < 0.5);
        // All equal: finite, no gradient.
        let l = rbrl(&[1.0; 4], &classes, 3, RBRL_K, &mut g);
        assert!(l.is_finite());
        assert_eq!(g, [0.0; 4]);
    }
}
