//! Soft ranks as the projection onto the permutahedron (Blondel, Teboul,
//! Berthet, Djolonga 2020), solved by sorting and pool-adjacent-violators.
//!
//! With `x` sorted in descending order (`s_k = x_{π(k)}`) and `w_k = n - k`,
//! the 1-based soft rank is `s/ε - v` where `v` is the non-increasing isotonic
//! fit of `s/ε - w` (L2) or its KL analogue. PAV returns blocks `B` of sorted
//! positions sharing one value, and within a block
//!
//! * L2: `rank_k = (s_k - mean_B s)/ε + mean_B w - 1`, VJP `(g - mean_B g)/ε`;
//! * KL: `rank_k = (Σ_B w) · softmax_B(s/ε)_k - 1`, VJP
//!   `(u - p_k Σ_B u)/ε` with `u = (rank + 1) ∘ g` and `p = softmax_B(s/ε)`.
//!
//! Everything is computed in the units of `x` (block values are
//! `mean_B s - ε mean_B w`, or `max_B s + ε ln Σ_B e^{(s - max_B s)/ε} - ε ln Σ_B w`),
//! so `x/ε` is never
//! formed: values near `f64::MAX` or `ε` near `f64::MIN_POSITIVE` neither
//! overflow nor lose the ranks to cancellation. Singleton blocks give exact
//! integer ranks.

use super::{SoftRanker, check_eps};
use crate::error::SoftRankError;
use crate::standardize::{check_finite, check_len};

/// Regularisation of the permutahedron projection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Regularization {
    /// Quadratic regularisation (fast-soft-sort `"l2"`), the R4 paper's choice.
    L2,
    /// Entropic regularisation (fast-soft-sort `"kl"`).
    Kl,
}

/// PAV soft-rank operator with a workspace for up to `N` elements, kept on the
/// stack or wherever the caller puts it (no allocation).
///
/// ```
/// use r4_core::softrank::{Pav, Regularization, SoftRanker};
/// let mut op = Pav::<8>::new(1.0, Regularization::L2).unwrap();
/// let mut r = [0.0; 4];
/// op.ranks(&[0.3, -1.2, 2.5, 0.9], &mut r).unwrap();
/// // fast-soft-sort gives [1.2, 0, 3, 1.8] (0-based)
/// assert!((r[0] - 1.2).abs() < 1e-12 && r[1].abs() < 1e-12 && r[2] == 3.0);
/// // ranks of a permutahedron point always sum to n(n-1)/2
/// assert!((r.iter().sum::<f64>() - 6.0).abs() < 1e-12);
/// let mut dx = [0.0; 4];
/// op.vjp(&[1.0, 0.0, 0.0, 0.0], &mut dx).unwrap();
/// assert!((dx[0] - 0.5).abs() < 1e-12 && (dx[3] + 0.5).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct Pav<const N: usize> {
    eps: f64,
    reg: Regularization,
    /// Length of the last successful forward pass; `None` before one.
    n: Option<usize>,
    /// Sorted position -> original index (descending values).
    perm: [usize; N],
    /// Start (sorted position) of each block; `blocks` of them are valid.
    block_start: [usize; N],
    /// Per block during PAV: mean of `s` (L2) or the largest `s` (KL).
    block_acc: [f64; N],
    /// KL: per block, `Σ_B exp((s - max_B s)/ε)`, so that the block's
    /// ε-scaled log-sum-exp is `max + ε ln(sum)` without absorbing `ε ln(sum)`
    /// into a huge `max`.
    block_sum: [f64; N],
    blocks: usize,
    /// KL: per sorted position, the within-block softmax weight.
    softmax: [f64; N],
    /// KL: per original index, the 1-based rank (the VJP's factor).
    factor: [f64; N],
}

impl<const N: usize> Pav<N> {
    /// An operator with strength `eps` (must be positive, normal, at most 1e300).
    pub fn new(eps: f64, reg: Regularization) -> Result<Self, SoftRankError> {
        check_eps(eps)?;
        Ok(Self {
            eps,
            reg,
            n: None,
            perm: [0; N],
            block_start: [0; N],
            block_acc: [0.0; N],
            block_sum: [0.0; N],
            blocks: 0,
            softmax: [0.0; N],
            factor: [0.0; N],
        })
    }

    /// The regularisation strength.
    pub const fn eps(&self) -> f64 {
        self.eps
    }

    /// The regularisation.
    pub const fn regularization(&self) -> Regularization {
        self.reg
    }

    fn block_end(&self, b: usize, n: usize) -> usize {
        if b + 1 < self.blocks {
            self.block_start[b + 1]
        } else {
            n
        }
    }

    /// Merges block `b`'s (max, sum of exp) pair into block `a`'s.
    fn lse_merge(&mut self, a: usize, b: usize) {
        let (ma, mb) = (self.block_acc[a], self.block_acc[b]);
        let hi = ma.max(mb);
        self.block_sum[a] = self.block_sum[a] * libm::exp((ma - hi) / self.eps)
            + self.block_sum[b] * libm::exp((mb - hi) / self.eps);
        self.block_acc[a] = hi;
    }

    /// `Σ_{k=start}^{end-1} (n - k)` as f64 (exact for any realistic n).
    fn w_sum(n: usize, start: usize, end: usize) -> f64 {
        let len = (end - start) as f64;
        // mean of n-start .. n-end+1
        len * ((n - start) as f64 + (n - end + 1) as f64) / 2.0
    }

    fn block_value(&self, n: usize, b: usize, end: usize) -> f64 {
        let start = self.block_start[b];
        let len = (end - start) as f64;
        match self.reg {
            Regularization::L2 => self.block_acc[b] - self.eps * Self::w_sum(n, start, end) / len,
            Regularization::Kl => {
                self.block_acc[b]
                    + self.eps
                        * (libm::log(self.block_sum[b]) - libm::log(Self::w_sum(n, start, end)))
            }
        }
    }
}

impl<const N: usize> SoftRanker for Pav<N> {
    fn capacity(&self) -> usize {
        N
    }

    fn ranks(&mut self, x: &[f64], ranks: &mut [f64]) -> Result<(), SoftRankError> {
        let n = x.len();
        check_len(n, ranks.len())?;
        if n > N {
            return Err(SoftRankError::TooLarge { n, capacity: N });
        }
        check_finite(x)?;
        self.n = None;
        for (i, p) in self.perm[..n].iter_mut().enumerate() {
            *p = i;
        }
        self.perm[..n].sort_unstable_by(|&a, &b| x[b].total_cmp(&x[a]));

        // Pool adjacent violators on the stack of blocks; the fit must be
        // non-increasing, so a block whose value is >= its predecessor's merges.
        self.blocks = 0;
        for k in 0..n {
            let s = x[self.perm[k]];
            let b = self.blocks;
            self.block_start[b] = k;
            self.block_acc[b] = s;
            self.block_sum[b] = 1.0;
            self.blocks += 1;
            while self.blocks >= 2 {
                let cur = self.blocks - 1;
                let prev = cur - 1;
                let end = k + 1;
                let v_cur = self.block_value(n, cur, end);
                let v_prev = self.block_value(n, prev, self.block_start[cur]);
                if v_prev > v_cur {
                    break;
                }
                // merge cur into prev
                let len_prev = (self.block_start[cur] - self.block_start[prev]) as f64;
                let len_cur = (end - self.block_start[cur]) as f64;
                match self.reg {
                    Regularization::L2 => {
                        let (mp, mc) = (self.block_acc[prev], self.block_acc[cur]);
                        self.block_acc[prev] = mp + (mc - mp) * (len_cur / (len_prev + len_cur));
                    }
                    Regularization::Kl => self.lse_merge(prev, cur),
                }
                self.blocks -= 1;
            }
        }

        for b in 0..self.blocks {
            let start = self.block_start[b];
            let end = self.block_end(b, n);
            let acc = self.block_acc[b];
            if end - start == 1 {
                let i = self.perm[start];
                ranks[i] = (n - start - 1) as f64;
                self.softmax[start] = 1.0;
                self.factor[i] = (n - start) as f64;
                continue;
            }
            match self.reg {
                Regularization::L2 => {
                    let mean_w = Self::w_sum(n, start, end) / (end - start) as f64;
                    for k in start..end {
                        let i = self.perm[k];
                        ranks[i] = (x[i] - acc) / self.eps + mean_w - 1.0;
                    }
                }
                Regularization::Kl => {
                    let total = Self::w_sum(n, start, end);
                    let sum = self.block_sum[b];
                    for k in start..end {
                        let i = self.perm[k];
                        let p = libm::exp((x[i] - acc) / self.eps) / sum;
                        self.softmax[k] = p;
                        self.factor[i] = total * p;
                        ranks[i] = total * p - 1.0;
                    }
                }
            }
        }
        self.n = Some(n);
        Ok(())
    }

    fn vjp(&mut self, g: &[f64], out: &mut [f64]) -> Result<(), SoftRankError> {
        let n = self.n.ok_or(SoftRankError::NotComputed)?;
        if g.len() != n {
            return Err(SoftRankError::NotComputed);
        }
        check_len(n, out.len())?;
        check_finite(g)?;
        let inv_eps = 1.0 / self.eps;
        for b in 0..self.blocks {
            let start = self.block_start[b];
            let end = self.block_end(b, n);
            if end - start == 1 {
                out[self.perm[start]] = 0.0;
                continue;
            }
            match self.reg {
                Regularization::L2 => {
                    let mean = self.perm[start..end].iter().map(|&i| g[i]).sum::<f64>()
                        / (end - start) as f64;
                    for &i in &self.perm[start..end] {
                        out[i] = (g[i] - mean) * inv_eps;
                    }
                }
                Regularization::Kl => {
                    let total: f64 = self.perm[start..end]
                        .iter()
                        .map(|&i| self.factor[i] * g[i])
                        .sum();
                    for k in start..end {
                        let i = self.perm[k];
                        out[i] = (self.factor[i] * g[i] - self.softmax[k] * total) * inv_eps;
                    }
                }
            }
        }
        Ok(())
    }
}
