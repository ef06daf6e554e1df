//! Rating-based RL's cross-entropy over return intervals.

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
