//! Soft ranks by entropic optimal transport (Cuturi, Teboul, Vert 2019), as
//! ott-jax `soft_sort.ranks`.
//!
//! 1. Standardise ([`Standardize`]): by default squash,
//!    `z = sigmoid((x - mean x) / (std x + 1e-10))` with the population std
//!    (ott-jax); or, as the R4 authors' `rMSE_ot.py` does, only z-score,
//!    `z = (x - mean x) / (std x + 1e-8)` with the unbiased std.
//! 2. Anchors `y_j = j / (n-1)`, cost `C_ij = (z_i - y_j)²`, uniform marginals
//!    `a = b = 1/n`, absolute strength `ε`.
//! 3. Log-domain Sinkhorn on the potentials: alternately
//!    `β_j = -ln n - lse_i(α_i - C_ij/ε)` and `α_i = -ln n - lse_j(β_j - C_ij/ε)`,
//!    the row update last, so that rows of `P_ij = exp(α_i + β_j - C_ij/ε)` sum
//!    to exactly `1/n`. Every [`SinkhornConfig::check_every`] iterations the
//!    column marginal error `Σ_j |Σ_i P_ij - 1/n|` is compared with
//!    [`SinkhornConfig::tol`].
//! 4. `R = n · P · [0, 1, .., n-1]`, a convex combination of `0..n-1` per row.
//!
//! The VJP differentiates the optimality conditions (implicit function
//! theorem) rather than unrolling iterations: with `H_ij = n g_i j`, solve
//! `(diag(c) - Pᵀ diag(1/r) P) u_c = h_c - Pᵀ (h_r / r)` by conjugate gradients
//! (`r`, `c` the row and column sums of `P`, `h_r = g ∘ R`, `h_c = Pᵀ H`
//! column-wise), set `u_r = (h_r - P u_c) / r`; then
//! `∂L/∂C_ij = P_ij (u_r,i + u_c,j - H_ij) / ε`, chained through the cost,
//! the sigmoid (when squashing) and the z-score.
//!
//! A formulation with the cost between `x` and itself (`C_ij = |x_i - x_j|`)
//! would be degenerate (its optimum is the identity, giving positions rather
//! than ranks); the anchors above are what make this a rank.

use super::{SoftRanker, check_eps};
use crate::error::SoftRankError;
use crate::standardize::{ZStats, check_finite, check_len, zscore, zscore_vjp};

/// How [`Sinkhorn`] puts the input on the anchors' scale before transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Standardize {
    /// `sigmoid((x - mean) / (std + 1e-10))`, population std: every point in
    /// `(0, 1)` like the anchors, as ott-jax `soft_sort.ranks` (the default).
    #[default]
    SigmoidZScore,
    /// `(x - mean) / (std + 1e-8)`, unbiased std (`n - 1`), no squash: the R4
    /// authors' `lossFunctions/rMSE_ot.py` (IRLL/R4), whose points spread
    /// beyond the anchors' `[0, 1]`.
    ZScore,
}

/// Settings of [`Sinkhorn`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SinkhornConfig {
    /// Absolute entropic strength on the standardised scale (with the default
    /// squash, costs lie in `[0, 1]`).
    pub eps: f64,
    /// How the input is standardised. Default [`Standardize::SigmoidZScore`].
    pub standardize: Standardize,
    /// Iteration cap (one iteration = column then row update). Default 2000.
    pub max_iter: usize,
    /// Stop once the column marginal L1 error is below this. Default 1e-7.
    pub tol: f64,
    /// Check convergence every this many iterations. Default 10.
    pub check_every: usize,
    /// Conjugate-gradient iteration cap of the VJP. Default 500.
    pub cg_max_iter: usize,
    /// Relative residual at which the VJP's conjugate gradients stop. Default 1e-12.
    pub cg_tol: f64,
}

impl Default for SinkhornConfig {
    fn default() -> Self {
        Self {
            eps: 1e-2,
            standardize: Standardize::SigmoidZScore,
            max_iter: 2000,
            tol: 1e-7,
            check_every: 10,
            cg_max_iter: 500,
            cg_tol: 1e-12,
        }
    }
}

impl SinkhornConfig {
    /// The defaults with strength `eps`.
    pub fn with_eps(eps: f64) -> Self {
        Self {
            eps,
            ..Self::default()
        }
    }

    /// The R4 authors' OT variant (`rMSE_ot.py`): z-scored with the unbiased
    /// std, no squash, at strength `eps` (theirs is 0.1).
    ///
    /// ```
    /// use r4_core::softrank::{Sinkhorn, SinkhornConfig, SoftRanker};
    /// let mut work = [0.0; 4 * 4 + 12 * 4];
    /// let mut op = Sinkhorn::new(SinkhornConfig::zscored(0.1), &mut work).unwrap();
    /// let mut r = [0.0; 4];
    /// op.ranks(&[0.3, -1.2, 2.5, 0.9], &mut r).unwrap();
    /// assert!((r[2] - 2.9732438).abs() < 1e-6); // their Rank_Sort - 1: 2.9732438
    /// ```
    pub fn zscored(eps: f64) -> Self {
        Self {
            eps,
            standardize: Standardize::ZScore,
            ..Self::default()
        }
    }
}

/// Sinkhorn soft-rank operator over a caller-provided workspace of at least
/// [`Sinkhorn::work_len(n)`](Sinkhorn::work_len) `f64`s.
///
/// ```
/// use r4_core::softrank::{Sinkhorn, SinkhornConfig, SoftRanker};
/// let mut work = [0.0; 4 * 4 + 12 * 4];
/// let mut op = Sinkhorn::new(SinkhornConfig::with_eps(0.01), &mut work).unwrap();
/// let mut r = [0.0; 4];
/// op.ranks(&[0.3, -1.2, 2.5, 0.9], &mut r).unwrap();
/// assert!((r[0] - 1.0224785).abs() < 2e-3); // ott-jax: 1.0224785
/// let mut dx = [0.0; 4];
/// op.vjp(&[1.0, 0.0, 0.0, 0.0], &mut dx).unwrap();
/// ```
#[derive(Debug)]
pub struct Sinkhorn<'w> {
    cfg: SinkhornConfig,
    work: &'w mut [f64],
    n: Option<usize>,
    zstats: Option<ZStats>,
    /// `z = u / unbias` for [`Standardize::ZScore`] (`sqrt(n / (n-1))`), 1 otherwise.
    unbias: f64,
    iterations: usize,
    marginal_error: f64,
}

// Workspace layout for n: [P: n*n][z][alpha][beta][ranks][u][colmax][colsum][cg: 5n]
const VECS: usize = 12;

impl<'w> Sinkhorn<'w> {
    /// Workspace length needed for `n` elements: `n² + 12 n`.
    pub const fn work_len(n: usize) -> usize {
        n * n + VECS * n
    }

    /// An operator over `work`; its capacity is the largest `n` with
    /// `work_len(n) <= work.len()`.
    pub fn new(cfg: SinkhornConfig, work: &'w mut [f64]) -> Result<Self, SoftRankError> {
        check_eps(cfg.eps)?;
        if cfg.max_iter == 0
            || cfg.check_every == 0
            || !(cfg.tol.is_finite() && cfg.tol > 0.0)
            || !(cfg.cg_tol.is_finite() && cfg.cg_tol > 0.0)
        {
            return Err(SoftRankError::InvalidConfig);
        }
        Ok(Self {
            cfg,
            work,
            n: None,
            zstats: None,
            unbias: 1.0,
            iterations: 0,
            marginal_error: 0.0,
        })
    }

    /// The configuration.
    pub const fn config(&self) -> &SinkhornConfig {
        &self.cfg
    }

    /// Iterations the last forward pass ran.
    pub const fn iterations(&self) -> usize {
        self.iterations
    }

    /// Column marginal L1 error when the last forward pass stopped.
    pub const fn marginal_error(&self) -> f64 {
        self.marginal_error
    }

    /// Whether the last forward pass reached the tolerance.
    pub fn converged(&self) -> bool {
        self.marginal_error < self.cfg.tol
    }

    fn anchor(n: usize, j: usize) -> f64 {
        if n <= 1 {
            0.0
        } else {
            j as f64 / (n - 1) as f64
        }
    }
}

/// Splits the workspace into the plan and `VECS` vectors of length n.
fn split(work: &mut [f64], n: usize) -> (&mut [f64], [&mut [f64]; VECS]) {
    let (p, rest) = work.split_at_mut(n * n);
    let mut vecs = rest[..VECS * n].chunks_exact_mut(n.max(1));
    let mut next = || vecs.next().unwrap_or_default();
    let v = [
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
        next(),
    ];
    (p, v)
}

impl SoftRanker for Sinkhorn<'_> {
    fn capacity(&self) -> usize {
        // largest n with n^2 + 12 n <= len
        let len = self.work.len() as f64;
        let mut n = ((libm::sqrt(36.0 + len) - 6.0).max(0.0)) as usize;
        while Self::work_len(n + 1) <= self.work.len() {
            n += 1;
        }
        while n > 0 && Self::work_len(n) > self.work.len() {
            n -= 1;
        }
        n
    }

    fn ranks(&mut self, x: &[f64], ranks: &mut [f64]) -> Result<(), SoftRankError> {
        let n = x.len();
        check_len(n, ranks.len())?;
        if Self::work_len(n) > self.work.len() {
            return Err(SoftRankError::TooLarge {
                n,
                capacity: self.capacity(),
            });
        }
        check_finite(x)?;
        self.n = None;
        if n == 0 {
            self.n = Some(0);
            return Ok(());
        }
        let eps = self.cfg.eps;
        let (plan, [z, alpha, beta, rk, u, colmax, colsum, ..]) = split(self.work, n);
        // (x - m) / (c s + δ) = zscore(x, δ / c) / c, c = sqrt(n / (n-1)),
        // keeps the scale-safe z-score for the unbiased std.
        let (stats, unbias) = match self.cfg.standardize {
            Standardize::SigmoidZScore => {
                let stats = zscore(x, 1e-10, u)?;
                for (zi, &ui) in z.iter_mut().zip(u.iter()) {
                    *zi = 1.0 / (1.0 + libm::exp(-ui));
                }
                (stats, 1.0)
            }
            Standardize::ZScore => {
                let c = if n > 1 {
                    libm::sqrt(n as f64 / (n - 1) as f64)
                } else {
                    1.0
                };
                let stats = zscore(x, 1e-8 / c, u)?;
                for (zi, &ui) in z.iter_mut().zip(u.iter()) {
                    *zi = ui / c;
                }
                (stats, c)
            }
        };
        // M_ij = C_ij / eps, row-major.
        for i in 0..n {
            for j in 0..n {
                let d = z[i] - Self::anchor(n, j);
                plan[i * n + j] = d * d / eps;
            }
        }
        let log_n = libm::log(n as f64);
        alpha.iter_mut().for_each(|a| *a = 0.0);
        beta.iter_mut().for_each(|b| *b = 0.0);
        let inv_n = 1.0 / n as f64;
        let mut iterations = 0;
        let mut err = f64::INFINITY;
        while iterations < self.cfg.max_iter {
            // Column update: beta_j = -ln n - lse_i(alpha_i - M_ij).
            colmax.iter_mut().for_each(|m| *m = f64::NEG_INFINITY);
            for i in 0..n {
                let row = &plan[i * n..(i + 1) * n];
                for (m, &mij) in colmax.iter_mut().zip(row) {
                    *m = m.max(alpha[i] - mij);
                }
            }
            colsum.iter_mut().for_each(|s| *s = 0.0);
            for i in 0..n {
                let row = &plan[i * n..(i + 1) * n];
                for ((s, &mij), &m) in colsum.iter_mut().zip(row).zip(colmax.iter()) {
                    *s += libm::exp(alpha[i] - mij - m);
                }
            }
            for ((b, &s), &m) in beta.iter_mut().zip(colsum.iter()).zip(colmax.iter()) {
                *b = -log_n - (m + libm::log(s));
            }
            // Row update: alpha_i = -ln n - lse_j(beta_j - M_ij).
            for i in 0..n {
                let row = &plan[i * n..(i + 1) * n];
                let m = row
                    .iter()
                    .zip(beta.iter())
                    .fold(f64::NEG_INFINITY, |m, (&mij, &bj)| m.max(bj - mij));
                let s: f64 = row
                    .iter()
                    .zip(beta.iter())
                    .map(|(&mij, &bj)| libm::exp(bj - mij - m))
                    .sum();
                alpha[i] = -log_n - (m + libm::log(s));
            }
            iterations += 1;
            if iterations % self.cfg.check_every == 0 || iterations == self.cfg.max_iter {
                colsum.iter_mut().for_each(|s| *s = 0.0);
                for i in 0..n {
                    let row = &plan[i * n..(i + 1) * n];
                    for ((s, &mij), &bj) in colsum.iter_mut().zip(row).zip(beta.iter()) {
                        *s += libm::exp(alpha[i] + bj - mij);
                    }
                }
                err = colsum.iter().map(|s| (s - inv_n).abs()).sum();
                if err < self.cfg.tol {
                    break;
                }
            }
        }
        // Plan and ranks.
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                let p = libm::exp(alpha[i] + beta[j] - plan[i * n + j]);
                plan[i * n + j] = p;
                acc += p * j as f64;
            }
            rk[i] = (n as f64 * acc).clamp(0.0, (n - 1) as f64);
        }
        ranks.copy_from_slice(rk);
        self.iterations = iterations;
        self.marginal_error = err;
        self.zstats = Some(stats);
        self.unbias = unbias;
        self.n = Some(n);
        Ok(())
    }

    fn vjp(&mut self, g: &[f64], out: &mut [f64]) -> Result<(), SoftRankError> {
        let n = self.n.ok_or(SoftRankError::NotComputed)?;
        let stats = self.zstats.ok_or(SoftRankError::NotComputed)?;
        if g.len() != n {
            return Err(SoftRankError::NotComputed);
        }
        check_len(n, out.len())?;
        check_finite(g)?;
        if n == 0 {
            return Ok(());
        }
        let eps = self.cfg.eps;
        let nf = n as f64;
        let (plan, [z, hr, rowsum, rk, u, colsum, uc, cr, cp, cs, ct, hc]) = split(self.work, n);
        // Marginals of the (possibly not fully converged) plan.
        colsum.iter_mut().for_each(|c| *c = 0.0);
        for i in 0..n {
            let row = &plan[i * n..(i + 1) * n];
            rowsum[i] = row.iter().sum();
            for (c, &p) in colsum.iter_mut().zip(row) {
                *c += p;
            }
        }
        // h_r = g ∘ R ; h_c,j = n j Σ_i g_i P_ij
        for i in 0..n {
            hr[i] = g[i] * rk[i];
        }
        hc.iter_mut().for_each(|h| *h = 0.0);
        for i in 0..n {
            let row = &plan[i * n..(i + 1) * n];
            for (h, &p) in hc.iter_mut().zip(row) {
                *h += g[i] * p;
            }
        }
        for (j, h) in hc.iter_mut().enumerate() {
            *h *= nf * j as f64;
        }
        // rhs = h_c - Pᵀ (h_r / r), kept in `cr` as the initial residual.
        cr.copy_from_slice(hc);
        for i in 0..n {
            let t = if rowsum[i] > 0.0 {
                hr[i] / rowsum[i]
            } else {
                0.0
            };
            let row = &plan[i * n..(i + 1) * n];
            for (c, &p) in cr.iter_mut().zip(row) {
                *c -= p * t;
            }
        }
        project_out_mean(cr);
        // Conjugate gradients on S = diag(c) - Pᵀ diag(1/r) P (PSD, null space 1).
        uc.iter_mut().for_each(|v| *v = 0.0);
        cp.copy_from_slice(cr);
        let rhs_norm = dot(cr, cr).sqrt_or_zero();
        let mut rr = dot(cr, cr);
        if rhs_norm > 0.0 {
            for _ in 0..self.cfg.cg_max_iter {
                // cs = S cp, using ct as the n-vector P cp / r.
                for i in 0..n {
                    let row = &plan[i * n..(i + 1) * n];
                    let s: f64 = row.iter().zip(cp.iter()).map(|(&p, &v)| p * v).sum();
                    ct[i] = if rowsum[i] > 0.0 { s / rowsum[i] } else { 0.0 };
                }
                for j in 0..n {
                    cs[j] = colsum[j] * cp[j];
                }
                for i in 0..n {
                    let row = &plan[i * n..(i + 1) * n];
                    for (c, &p) in cs.iter_mut().zip(row) {
                        *c -= p * ct[i];
                    }
                }
                project_out_mean(cs);
                let pap = dot(cp, cs);
                if pap.is_nan() || pap <= 0.0 {
                    break;
                }
                let step = rr / pap;
                for j in 0..n {
                    uc[j] += step * cp[j];
                    cr[j] -= step * cs[j];
                }
                project_out_mean(cr);
                let rr_new = dot(cr, cr);
                if rr_new.sqrt_or_zero() <= self.cfg.cg_tol * rhs_norm {
                    break;
                }
                let beta = rr_new / rr;
                rr = rr_new;
                for j in 0..n {
                    cp[j] = cr[j] + beta * cp[j];
                }
            }
        }
        // u_r = (h_r - P u_c) / r, then ∂L/∂z_i = Σ_j P_ij (u_r,i + u_c,j - n g_i j)/ε · 2(z_i - y_j)
        for i in 0..n {
            let row = &plan[i * n..(i + 1) * n];
            let puc: f64 = row.iter().zip(uc.iter()).map(|(&p, &v)| p * v).sum();
            let ur = if rowsum[i] > 0.0 {
                (hr[i] - puc) / rowsum[i]
            } else {
                0.0
            };
            let mut dz = 0.0;
            for j in 0..n {
                let h = nf * g[i] * j as f64;
                let d_c = row[j] * (ur + uc[j] - h) / eps;
                dz += d_c * 2.0 * (z[i] - Self::anchor(n, j));
            }
            // through the sigmoid or the unbiasing factor; `ct` holds ∂L/∂u
            ct[i] = match self.cfg.standardize {
                Standardize::SigmoidZScore => dz * z[i] * (1.0 - z[i]),
                Standardize::ZScore => dz / self.unbias,
            };
        }
        zscore_vjp(&stats, u, ct, out)?;
        Ok(())
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn project_out_mean(v: &mut [f64]) {
    if v.is_empty() {
        return;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    v.iter_mut().for_each(|x| *x -= m);
}

trait SqrtOrZero {
    fn sqrt_or_zero(self) -> f64;
}

impl SqrtOrZero for f64 {
    fn sqrt_or_zero(self) -> f64 {
        if self > 0.0 { libm::sqrt(self) } else { 0.0 }
    }
}
