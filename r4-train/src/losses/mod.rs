//! The baselines' losses on predicted returns, with exact gradients.
//!
//! * [`bradley_terry`]: preferences derived from ratings. Every pair from
//!   different classes says the higher-rated trajectory is preferred:
//!   `−log σ(R_hi − R_lo)`, averaged over pairs.
//! * [`misordered_logistic`]: the same logistic loss on the misordered
//!   cross-class pairs only, added to rMSE by `Loss::RmseLogistic`.
//! * [`rbrl_adaptive`]: rating-based RL as White et al. (AAAI 2024) wrote
//!   it (`reward_model.py`): the boundaries are the sorted normalised
//!   returns at the batch's cumulative class counts, detached, so they move
//!   with the predictions ([`rbrl_bounds`]). This is `Loss::Rbrl`.
//! * [`rbrl`]: the fixed-boundary variant (`Loss::RbrlFixed`). Returns are
//!   normalised to `[0, 1]` within the batch, class `i` owns the interval
//!   `[R̄_i, R̄_{i+1}]` whose width is its share of the batch, the logits are
//!   `Q_i = −k (R̃ − R̄_i)(R̃ − R̄_{i+1})`, and the loss is the cross-entropy
//!   of the rating. A class absent from the batch owns no interval and takes
//!   no part in the softmax (the reference code leaves it in with a
//!   zero-width interval, whose logit `−k (R̃ − R̄_i)²` still draws
//!   probability).
//!
//! The R4 loss itself (rMSE over soft ranks) is in `r4_core::loss`.

mod bradley_terry;
mod rbrl;

pub use bradley_terry::{bradley_terry, misordered_logistic};
pub use rbrl::{RBRL_K, rbrl, rbrl_adaptive, rbrl_bounds};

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
    fn misordered_logistic_gradient_matches_finite_differences() {
        // Some cross-class pairs misordered (class 2 at -1.2 below every
        // other), none exactly tied, so the term is smooth here.
        let classes = [0u32, 2, 1, 1, 0, 2];
        let x = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1];
        fd_check(&|r, g| misordered_logistic(r, &classes, g), &x);
        let mut g = [0.0; 6];
        let l = misordered_logistic(&x, &classes, &mut g);
        assert!(l > 0.0 && l < bradley_terry(&x, &classes, &mut [0.0; 6]));
        // A perfect order costs nothing.
        let sorted = [0.0, 3.0, 1.0, 1.5, 0.5, 4.0];
        assert_eq!(misordered_logistic(&sorted, &classes, &mut g), 0.0);
        assert!(g.iter().all(|&v| v == 0.0));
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
