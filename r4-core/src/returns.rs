//! Discounted returns `G = Σ_t γ^t r_t` of per-step rewards, and their gradient
//! `∂G/∂r_t = γ^t`.
//!
//! Rewards are `f32` (model outputs); the sum is accumulated in `f64` by
//! Horner's rule from the last step, `G ← r_t + γ G`, which needs no powers.
//! `γ` is expected in `[0, 1]` (1 = undiscounted, the R4 paper's default); any
//! finite value is computed as written.

/// `Σ_t γ^t r_t` in `f64`.
///
/// ```
/// use r4_core::returns::discounted_return;
/// assert_eq!(discounted_return(&[1.0, 2.0, 3.0], 1.0), 6.0);
/// assert_eq!(discounted_return(&[1.0, 2.0, 4.0], 0.5), 3.0);
/// assert_eq!(discounted_return(&[], 0.9), 0.0);
/// ```
pub fn discounted_return(rewards: &[f32], gamma: f64) -> f64 {
    rewards
        .iter()
        .rev()
        .fold(0.0f64, |g, &r| r as f64 + gamma * g)
}

/// Writes `∂G/∂r_t = γ^t` for `t = 0..out.len()`.
///
/// ```
/// use r4_core::returns::discount_weights;
/// let mut w = [0.0; 3];
/// discount_weights(0.5, &mut w);
/// assert_eq!(w, [1.0, 0.5, 0.25]);
/// ```
pub fn discount_weights(gamma: f64, out: &mut [f64]) {
    let mut w = 1.0;
    for o in out.iter_mut() {
        *o = w;
        w *= gamma;
    }
}

/// Back-propagates `d_return = ∂L/∂G` to the per-step rewards:
/// `out[t] = d_return · γ^t`.
pub fn return_vjp(gamma: f64, d_return: f64, out: &mut [f64]) {
    let mut w = d_return;
    for o in out.iter_mut() {
        *o = w;
        w *= gamma;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_finite_differences() {
        let r = [0.5f32, -1.0, 2.0, 0.25, 3.0];
        let gamma = 0.9;
        let mut w = [0.0; 5];
        discount_weights(gamma, &mut w);
        let mut v = [0.0; 5];
        return_vjp(gamma, 2.0, &mut v);
        for t in 0..5 {
            let h = 1e-3f32;
            let mut up = r;
            up[t] += h;
            let mut dn = r;
            dn[t] -= h;
            let fd =
                (discounted_return(&up, gamma) - discounted_return(&dn, gamma)) / (2.0 * h as f64);
            assert!((fd - w[t]).abs() < 1e-4, "t={t} fd={fd} w={}", w[t]);
            assert!((v[t] - 2.0 * w[t]).abs() < 1e-12);
        }
    }

    #[test]
    fn long_sums_accumulate_in_f64() {
        let r = [0.1f32; 100_000];
        let g = discounted_return(&r, 1.0);
        assert!((g - 100_000.0 * 0.1f32 as f64).abs() < 1e-6, "{g}");
    }
}
