//! The ranking mean squared error (rMSE) of one group, and its gradient.
//!
//! For predicted returns `x` of the `n` trajectories of a group and their
//! target ranks `c` (the rating classes `0..n-1` when the group holds one
//! trajectory per class; the class's mid-rank when it holds several):
//!
//! ```text
//! L(x) = (1/n) Σ_i (R_i(x̃) - c_i)²,   x̃ = x  or  x̃ = zscore(x)
//! ```
//!
//! where `R` is any [`SoftRanker`]. Z-scoring (`(x - mean) / (std + 1e-8)`)
//! makes the loss invariant to the scale and offset of the returns, which keeps
//! the PAV gradient from vanishing when returns grow far apart.

use crate::error::SoftRankError;
use crate::softrank::SoftRanker;
use crate::standardize::{check_finite, check_len, zscore, zscore_vjp};

/// The constant added to the standard deviation when z-scoring a group.
pub const ZSCORE_DELTA: f64 = 1e-8;

/// Scratch length [`rmse`] needs for a group of `n`.
pub const fn rmse_scratch_len(n: usize) -> usize {
    3 * n
}

/// rMSE of one group; writes `∂L/∂x` into `grad` and returns `L`.
///
/// `scratch` must hold at least [`rmse_scratch_len(n)`](rmse_scratch_len)
/// values. Errors: lengths disagree, non-finite returns or targets, a group
/// larger than the ranker's capacity, or a too-small scratch buffer. On error
/// `grad` is not written.
///
/// ```
/// use r4_core::softrank::{Pav, Regularization};
/// use r4_core::loss::rmse;
/// let mut op = Pav::<4>::new(1.0, Regularization::L2).unwrap();
/// let mut scratch = [0.0; 12];
/// let mut grad = [0.0; 4];
/// // Correctly ordered and well separated: zero loss, zero gradient.
/// let l = rmse(&mut op, &[0.0, 5.0, 10.0, 15.0], &[0.0, 1.0, 2.0, 3.0], false, &mut scratch, &mut grad).unwrap();
/// assert_eq!(l, 0.0);
/// // Wrong order at a scale below ε: positive loss, and the gradient pushes
/// // the return of the class-3 trajectory up.
/// let l = rmse(&mut op, &[0.3, 0.2, 0.1, 0.0], &[0.0, 1.0, 2.0, 3.0], false, &mut scratch, &mut grad).unwrap();
/// assert!(l > 0.0 && grad[3] < 0.0);
/// ```
pub fn rmse<R: SoftRanker + ?Sized>(
    ranker: &mut R,
    returns: &[f64],
    targets: &[f64],
    zscore_group: bool,
    scratch: &mut [f64],
    grad: &mut [f64],
) -> Result<f64, SoftRankError> {
    let n = returns.len();
    check_len(n, targets.len())?;
    check_len(n, grad.len())?;
    if scratch.len() < rmse_scratch_len(n) {
        return Err(SoftRankError::ScratchTooSmall {
            needed: rmse_scratch_len(n),
            found: scratch.len(),
        });
    }
    check_finite(returns)?;
    check_finite(targets)?;
    if n == 0 {
        return Ok(0.0);
    }
    let (xr, rest) = scratch.split_at_mut(n);
    let (ranks, rest) = rest.split_at_mut(n);
    let d_ranks = &mut rest[..n];
    let stats = if zscore_group {
        Some(zscore(returns, ZSCORE_DELTA, xr)?)
    } else {
        xr.copy_from_slice(returns);
        None
    };
    ranker.ranks(xr, ranks)?;
    let nf = n as f64;
    let mut loss = 0.0;
    for ((d, &r), &c) in d_ranks.iter_mut().zip(ranks.iter()).zip(targets) {
        let e = r - c;
        loss += e * e;
        *d = 2.0 * e / nf;
    }
    match stats {
        None => ranker.vjp(d_ranks, grad)?,
        Some(st) => {
            // ranks are no longer needed: reuse them for ∂L/∂x̃.
            ranker.vjp(d_ranks, ranks)?;
            zscore_vjp(&st, xr, ranks, grad)?;
        }
    }
    Ok(loss / nf)
}
