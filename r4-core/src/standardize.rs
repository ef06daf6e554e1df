//! Z-scoring a vector, `u = (x - mean(x)) / (std(x) + δ)` with the population
//! standard deviation, and its vector-Jacobian product.
//!
//! The computation is scale-safe: values are divided by `max |x|` first, so
//! inputs near `±f64::MAX` neither overflow the variance nor lose the result.
//!
//! ```
//! use r4_core::standardize::{zscore, zscore_vjp};
//! let x = [1.0, 2.0, 3.0, 6.0];
//! let mut u = [0.0; 4];
//! let stats = zscore(&x, 1e-10, &mut u).unwrap();
//! assert!((u.iter().sum::<f64>()).abs() < 1e-12);           // mean 0
//! assert!((u.iter().map(|v| v * v).sum::<f64>() / 4.0 - 1.0).abs() < 1e-8); // std 1
//! let mut dx = [0.0; 4];
//! zscore_vjp(&stats, &u, &[1.0, 0.0, 0.0, 0.0], &mut dx).unwrap();
//! // Shifting every input leaves u unchanged, so the gradient sums to zero.
//! assert!(dx.iter().sum::<f64>().abs() < 1e-12);
//! ```

use crate::error::SoftRankError;

/// What [`zscore`] measured, needed by [`zscore_vjp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZStats {
    /// Mean of the input.
    pub mean: f64,
    /// Population standard deviation of the input.
    pub std: f64,
    /// The added constant δ.
    pub delta: f64,
    /// `max |x|`, the internal scale.
    scale: f64,
    /// std / scale.
    std_scaled: f64,
    /// (std + δ) / scale.
    denom_scaled: f64,
    n: usize,
}

pub(crate) fn check_finite(x: &[f64]) -> Result<(), SoftRankError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(SoftRankError::NonFinite { index }),
        None => Ok(()),
    }
}

pub(crate) fn check_len(expected: usize, found: usize) -> Result<(), SoftRankError> {
    if expected == found {
        Ok(())
    } else {
        Err(SoftRankError::LengthMismatch { expected, found })
    }
}

/// Writes `(x - mean) / (std + delta)` into `out`.
///
/// Errors: non-finite `x`, `delta` negative or non-finite
/// ([`SoftRankError::InvalidEpsilon`]), or `out.len() != x.len()`. All-equal
/// inputs give all zeros.
pub fn zscore(x: &[f64], delta: f64, out: &mut [f64]) -> Result<ZStats, SoftRankError> {
    check_len(x.len(), out.len())?;
    check_finite(x)?;
    if !(delta.is_finite() && delta >= 0.0) {
        return Err(SoftRankError::InvalidEpsilon);
    }
    let n = x.len();
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if n == 0 || scale == 0.0 {
        out.iter_mut().for_each(|o| *o = 0.0);
        return Ok(ZStats {
            mean: 0.0,
            std: 0.0,
            delta,
            scale: 1.0,
            std_scaled: 0.0,
            denom_scaled: delta,
            n,
        });
    }
    let nf = n as f64;
    let mean_s = x.iter().map(|v| v / scale).sum::<f64>() / nf;
    let var_s = x
        .iter()
        .map(|v| {
            let d = v / scale - mean_s;
            d * d
        })
        .sum::<f64>()
        / nf;
    let std_s = libm::sqrt(var_s);
    let denom_s = std_s + delta / scale;
    if denom_s == 0.0 {
        out.iter_mut().for_each(|o| *o = 0.0);
    } else {
        for (o, v) in out.iter_mut().zip(x) {
            *o = (v / scale - mean_s) / denom_s;
        }
    }
    Ok(ZStats {
        mean: mean_s * scale,
        std: std_s * scale,
        delta,
        scale,
        std_scaled: std_s,
        denom_scaled: denom_s,
        n,
    })
}

/// Vector-Jacobian product of [`zscore`]: given `u` (its output) and `g =
/// ∂L/∂u`, writes `∂L/∂x` into `out`.
///
/// When all inputs were equal the standard deviation has no derivative; the
/// term through it is taken as zero (its limit), leaving `(g - mean g) / δ`.
pub fn zscore_vjp(
    stats: &ZStats,
    u: &[f64],
    g: &[f64],
    out: &mut [f64],
) -> Result<(), SoftRankError> {
    check_len(stats.n, u.len())?;
    check_len(stats.n, g.len())?;
    check_len(stats.n, out.len())?;
    check_finite(g)?;
    let n = stats.n;
    if n == 0 {
        return Ok(());
    }
    let nf = n as f64;
    let g_mean = g.iter().sum::<f64>() / nf;
    let gu_mean = g.iter().zip(u).map(|(a, b)| a * b).sum::<f64>() / nf;
    // (std + δ) / std, the factor of the term through the standard deviation.
    let ratio = if stats.std_scaled > 0.0 {
        stats.denom_scaled / stats.std_scaled
    } else {
        0.0
    };
    let denom = stats.denom_scaled * stats.scale;
    if denom == 0.0 || !denom.is_finite() {
        out.iter_mut().for_each(|o| *o = 0.0);
        return Ok(());
    }
    for ((o, &gk), &uk) in out.iter_mut().zip(g).zip(u) {
        *o = ((gk - g_mean) - gu_mean * uk * ratio) / denom;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vjp_matches_finite_differences() {
        let x = [0.3, -1.2, 2.5, 0.9, 0.0, 4.0];
        let g = [0.5, -0.2, 1.0, 0.3, -0.7, 0.1];
        let mut u = [0.0; 6];
        let st = zscore(&x, 1e-3, &mut u).unwrap();
        let mut dx = [0.0; 6];
        zscore_vjp(&st, &u, &g, &mut dx).unwrap();
        let h = 1e-6;
        for k in 0..6 {
            let mut xp = x;
            xp[k] += h;
            let mut xm = x;
            xm[k] -= h;
            let mut up = [0.0; 6];
            let mut um = [0.0; 6];
            zscore(&xp, 1e-3, &mut up).unwrap();
            zscore(&xm, 1e-3, &mut um).unwrap();
            let fd: f64 = (0..6).map(|i| g[i] * (up[i] - um[i]) / (2.0 * h)).sum();
            assert!((fd - dx[k]).abs() < 1e-7, "k={k}: fd {fd} vs {}", dx[k]);
        }
    }

    #[test]
    fn huge_and_degenerate_inputs() {
        let x = [1e308, -1e308, 5e307];
        let mut u = [0.0; 3];
        let st = zscore(&x, 0.0, &mut u).unwrap();
        assert!(u.iter().all(|v| v.is_finite()));
        assert!(st.std.is_finite());
        let mut z = [1.0; 3];
        zscore(&[2.0, 2.0, 2.0], 1e-10, &mut z).unwrap();
        assert_eq!(z, [0.0; 3]);
        assert_eq!(
            zscore(&[1.0, f64::NAN], 0.0, &mut [0.0; 2]),
            Err(SoftRankError::NonFinite { index: 1 })
        );
        assert_eq!(
            zscore(&[1.0], -1.0, &mut [0.0]),
            Err(SoftRankError::InvalidEpsilon)
        );
        assert!(zscore(&[1.0], 0.0, &mut [0.0; 2]).is_err());
    }
}
