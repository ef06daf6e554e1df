//! Differentiable soft ranks, 0-based: for `x ∈ R^n` a vector `R(x) ∈ [0, n-1]^n`
//! that tends to the ascending hard ranks as the regularisation strength `ε → 0`,
//! with an exact vector-Jacobian product (VJP).
//!
//! | operator | what it solves | matches | cost |
//! |---|---|---|---|
//! | [`Pav`] | projection of `x/ε` onto the permutahedron, L2 or KL regularised, by sorting plus pool-adjacent-violators | google-research fast-soft-sort `soft_rank(x, "ASCENDING", ε, reg) - 1` | O(n log n) |
//! | [`Sinkhorn`] | entropic optimal transport from `sigmoid(zscore(x))` to `n` anchors `j/(n-1)` | ott-jax `soft_sort.ranks(x, epsilon=ε)` | O(n²) per iteration |
//! | [`Sinkhorn`] with [`Standardize::ZScore`] | the same transport from `zscore(x)` (unbiased std, no squash) | IRLL/R4 `rMSE_ot.py` `Rank_Sort(..) - 1` | O(n²) per iteration |
//!
//! Both implement [`SoftRanker`]: [`SoftRanker::ranks`] computes and remembers
//! what the VJP needs, [`SoftRanker::vjp`] then maps `∂L/∂R` to `∂L/∂x`.
//!
//! # Contract for bad input
//!
//! * NaN or ±∞ in `x` (or in the incoming gradient): [`SoftRankError::NonFinite`]
//!   with the index of the first one; outputs are not written.
//! * Huge finite values (±1e30, up to `±f64::MAX`) are handled exactly:
//!   [`Pav`] works in the units of `x` (never forms `x/ε`), [`Sinkhorn`]
//!   standardises with a scale-safe z-score. Ranks stay in `[0, n-1]`, finite.
//! * `ε` must be a positive normal number at most `1e300`, else
//!   [`SoftRankError::InvalidEpsilon`] at construction.
//! * `n = 0` is an empty result; `n = 1` gives rank 0 and a zero VJP.
//!
//! # The vanishing gradient of PAV
//!
//! Once the values of `x` are further apart than about `ε` the PAV ranks are
//! exact integers and the VJP is **exactly zero, even when the order is
//! wrong**. Scale matters: z-score the group first (see [`crate::loss::rmse`])
//! or pick `ε` on the scale of the returns.

mod pav;
mod sinkhorn;

pub use pav::{Pav, Regularization};
pub use sinkhorn::{Sinkhorn, SinkhornConfig, Standardize};

use crate::error::SoftRankError;

/// A soft-rank operator with its workspace.
pub trait SoftRanker {
    /// Largest `n` this operator's workspace supports.
    fn capacity(&self) -> usize;

    /// Writes the 0-based soft ranks of `x` into `ranks` (same length) and
    /// remembers what [`Self::vjp`] needs.
    fn ranks(&mut self, x: &[f64], ranks: &mut [f64]) -> Result<(), SoftRankError>;

    /// Given `g = ∂L/∂R` for the last successful [`Self::ranks`] call, writes
    /// `∂L/∂x` into `out`.
    fn vjp(&mut self, g: &[f64], out: &mut [f64]) -> Result<(), SoftRankError>;
}

pub(crate) fn check_eps(eps: f64) -> Result<(), SoftRankError> {
    if eps.is_normal() && eps > 0.0 && eps <= 1e300 {
        Ok(())
    } else {
        Err(SoftRankError::InvalidEpsilon)
    }
}
