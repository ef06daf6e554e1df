//! Bradley–Terry on preferences derived from ratings.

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
    pairwise_logistic(returns, classes, false, grad)
}

/// `softplus(R_lo − R_hi)` summed over the cross-class pairs (only the
/// misordered ones, `R_lo ≥ R_hi`, when `misordered_only`), divided by the
/// number of cross-class pairs, with its gradient in `grad`.
fn pairwise_logistic(
    returns: &[f64],
    classes: &[u32],
    misordered_only: bool,
    grad: &mut [f64],
) -> f64 {
    grad.iter_mut().for_each(|g| *g = 0.0);
    let n = returns.len();
    let mut pairs = 0usize;
    let mut loss = 0.0;
    for i in 0..n {
        for j in 0..n {
            if classes[i] < classes[j] {
                // j preferred: −log σ(R_j − R_i) = softplus(R_i − R_j).
                pairs += 1;
                let z = returns[i] - returns[j];
                if misordered_only && z < 0.0 {
                    continue;
                }
                loss += softplus(z);
                let s = sigmoid(z);
                grad[i] += s;
                grad[j] -= s;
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

/// The logistic term of the R4 hybrid loss ([`Loss::RmseLogistic`]): over the
/// pairs of `returns` with different `classes`, `softplus(R_lo − R_hi)` for
/// the pairs that are misordered (`R_lo ≥ R_hi`), zero for the others, divided
/// by the number of cross-class pairs. It pushes on exactly the pairs whose
/// PAV soft-rank gradient vanishes once they are more than ε apart; correctly
/// ordered pairs are left to the rank loss. `grad` receives
/// `∂loss/∂returns`.
///
/// [`Loss::RmseLogistic`]: crate::train::Loss::RmseLogistic
///
/// ```
/// use r4_train::losses::misordered_logistic;
/// let mut g = [0.0; 2];
/// assert_eq!(misordered_logistic(&[0.0, 1.0], &[0, 1], &mut g), 0.0); // in order
/// let l = misordered_logistic(&[1.0, 0.0], &[0, 1], &mut g);
/// assert!((l - (1.0f64.exp().ln_1p())).abs() < 1e-12);
/// assert!(g[0] > 0.0 && g[1] < 0.0);
/// ```
pub fn misordered_logistic(returns: &[f64], classes: &[u32], grad: &mut [f64]) -> f64 {
    pairwise_logistic(returns, classes, true, grad)
}
