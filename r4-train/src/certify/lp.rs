//! The threshold LP and its clarabel solve.
//!
//! Variables `x = [w (d), b (K-1), t]`. For a trajectory `i` of (compressed)
//! class `k`, its *upper* row `w·Φ_i − b_k + t ≤ 0` (when `k < K-1`) and its
//! *lower* row `−w·Φ_i + b_{k−1} + t ≤ 0` (when `k > 0`); then the box
//! `±w_j ≤ 1`. Objective: minimise `−t`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::CertifyError;
use super::features::Features;

/// Centred, power-of-two-scaled features with compressed classes.
///
/// Centring shifts only the thresholds and scaling by `2^e` is exact, so
/// feasibility, `w` and (after multiplying back) the margin are unchanged.
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    pub d: usize,
    pub n: usize,
    /// `n × d` scaled, centred rows.
    pub x: Vec<f64>,
    /// Compressed class `0..k` of each row.
    pub cls: Vec<usize>,
    /// Number of present classes.
    pub k: usize,
    /// Original class index of each compressed class.
    pub present: Vec<u32>,
    pub mean: Vec<f64>,
    /// Original = scaled · `scale`.
    pub scale: f64,
    /// `max_i ‖x_i‖₁` (bounds `|w·x_i|` and every optimal threshold).
    pub max_l1: f64,
}

impl Prepared {
    pub fn new(f: &Features) -> Result<Self, CertifyError> {
        let (n, d) = (f.n, f.d);
        let max_class = f.classes.iter().copied().max().unwrap_or(0) as usize;
        let mut map = vec![usize::MAX; max_class + 1];
        for &c in &f.classes {
            map[c as usize] = 0;
        }
        let mut present = Vec::new();
        for (c, m) in map.iter_mut().enumerate() {
            if *m == 0 {
                *m = present.len();
                present.push(c as u32);
            }
        }
        if present.len() < 2 {
            return Err(CertifyError::OneClass {
                class: present[0],
                trajectories: n,
            });
        }
        let cls: Vec<usize> = f.classes.iter().map(|&c| map[c as usize]).collect();
        // Divide before adding so that finite inputs give a finite mean.
        let inv_n = 1.0 / n as f64;
        let mut mean = vec![0.0f64; d];
        for i in 0..n {
            for (m, &v) in mean.iter_mut().zip(f.row(i)) {
                *m += v * inv_n;
            }
        }
        let mut x = f.phi.clone();
        let mut amax = 0.0f64;
        for row in x.chunks_exact_mut(d) {
            for (v, &m) in row.iter_mut().zip(&mean) {
                *v -= m;
                if !v.is_finite() {
                    return Err(CertifyError::Overflow);
                }
                amax = amax.max(v.abs());
            }
        }
        // The power of two at or above the largest centred value.
        let scale = if amax > 0.0 {
            2f64.powi((amax.log2().ceil() as i32).min(1023))
        } else {
            1.0
        };
        let inv = 1.0 / scale;
        let mut max_l1 = 0.0f64;
        for row in x.chunks_exact_mut(d) {
            let mut l1 = 0.0;
            for v in row.iter_mut() {
                *v *= inv;
                l1 += v.abs();
            }
            max_l1 = max_l1.max(l1);
        }
        Ok(Self {
            d,
            n,
            x,
            cls,
            k: present.len(),
            present,
            mean,
            scale,
            max_l1,
        })
    }

    pub fn row(&self, i: usize) -> &[f64] {
        &self.x[i * self.d..(i + 1) * self.d]
    }

    /// Every row of the full LP: `(trajectory, upper)`.
    pub fn all_rows(&self) -> Vec<(usize, bool)> {
        let mut rows = Vec::with_capacity(2 * self.n);
        for i in 0..self.n {
            if self.cls[i] + 1 < self.k {
                rows.push((i, true));
            }
            if self.cls[i] > 0 {
                rows.push((i, false));
            }
        }
        rows
    }

    /// `w·x_i` for every row.
    pub fn scores(&self, w: &[f64]) -> Vec<f64> {
        self.x.chunks_exact(self.d).map(|r| dot(r, w)).collect()
    }

    /// Per boundary `k`: (max score over classes `≤ k`, min over `> k`).
    pub fn boundary_extremes(&self, scores: &[f64]) -> Vec<(f64, f64)> {
        boundary_extremes(scores, |i| self.cls[i], self.k)
    }
}

/// Per boundary `b` of classes `0..k` (`class(i)` of row `i`): (max score
/// over classes `≤ b`, min over `> b`). Empty classes contribute nothing, so
/// a boundary next to them repeats a neighbour's extremes or is unbounded.
pub(crate) fn boundary_extremes(
    scores: &[f64],
    class: impl Fn(usize) -> usize,
    k: usize,
) -> Vec<(f64, f64)> {
    let mut cmax = vec![f64::NEG_INFINITY; k];
    let mut cmin = vec![f64::INFINITY; k];
    for (i, &s) in scores.iter().enumerate() {
        let c = class(i);
        cmax[c] = cmax[c].max(s);
        cmin[c] = cmin[c].min(s);
    }
    let mut out = Vec::with_capacity(k.saturating_sub(1));
    let mut lo = f64::NEG_INFINITY;
    for b in 0..k.saturating_sub(1) {
        lo = lo.max(cmax[b]);
        let hi = cmin[b + 1..].iter().copied().fold(f64::INFINITY, f64::min);
        out.push((lo, hi));
    }
    out
}

/// Rows in score order (ties: higher class first, so that equal scores of
/// different classes are never adjacent in a non-decreasing run).
pub(crate) fn score_order(scores: &[f64], cls: &[usize]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| {
        scores[a]
            .total_cmp(&scores[b])
            .then(cls[b].cmp(&cls[a]))
            .then(a.cmp(&b))
    });
    order
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solver settings shared by every LP here.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SolveOpts {
    pub max_iter: u32,
    pub time_limit: f64,
}

/// A solved LP.
#[derive(Debug, Clone)]
pub(crate) struct LpSolution {
    pub x: Vec<f64>,
    /// Duals of the constraint rows, in row order.
    pub z: Vec<f64>,
    pub iterations: u32,
    pub status: SolverStatus,
}

/// Builds `A` in CSC from per-column (row, value) lists.
fn csc(m: usize, cols: Vec<Vec<(usize, f64)>>) -> CscMatrix<f64> {
    let n = cols.len();
    let nnz: usize = cols.iter().map(Vec::len).sum();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(nnz);
    let mut nzval = Vec::with_capacity(nnz);
    colptr.push(0);
    for col in cols {
        for (r, v) in col {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Solves `min qᵀx` s.t. `A x = rhs` on the first `equalities` rows and `A x
/// ≤ rhs` on the rest.
pub(crate) fn solve(
    stage: &'static str,
    q: &[f64],
    cols: Vec<Vec<(usize, f64)>>,
    rhs: &[f64],
    equalities: usize,
    opts: SolveOpts,
) -> Result<LpSolution, CertifyError> {
    let m = rhs.len();
    let n = q.len();
    let a = csc(m, cols);
    let p = CscMatrix::<f64>::zeros((n, n));
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(opts.max_iter)
        .time_limit(opts.time_limit)
        .presolve_enable(false)
        .build()
        .map_err(|e| CertifyError::Solver {
            stage,
            status: format!("settings: {e}"),
        })?;
    let mut cones = Vec::with_capacity(2);
    if equalities > 0 {
        cones.push(SupportedConeT::ZeroConeT(equalities));
    }
    cones.push(SupportedConeT::NonnegativeConeT(m - equalities));
    let mut solver =
        DefaultSolver::new(&p, q, &a, rhs, &cones, settings).map_err(|e| CertifyError::Solver {
            stage,
            status: format!("setup: {e}"),
        })?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(LpSolution {
            x: sol.x.clone(),
            z: sol.z.clone(),
            iterations: sol.iterations,
            status: sol.status,
        }),
        s => Err(CertifyError::Solver {
            stage,
            status: format!("{s:?}"),
        }),
    }
}

/// The `w` (columns `0..d`) and `b` (columns `d..d+k-1`) entries of the
/// threshold rows `rows`, as rows `row0..row0 + rows.len()` of `A`: `±x_i`
/// and `∓1` on the row's threshold.
pub(crate) fn push_threshold_rows(
    p: &Prepared,
    rows: &[(usize, bool)],
    row0: usize,
    cols: &mut [Vec<(usize, f64)>],
) {
    let d = p.d;
    for (r, &(i, upper)) in rows.iter().enumerate() {
        let r = row0 + r;
        let sign = if upper { 1.0 } else { -1.0 };
        for (j, &v) in p.row(i).iter().enumerate() {
            if v != 0.0 {
                cols[j].push((r, sign * v));
            }
        }
        let c = p.cls[i];
        if upper {
            cols[d + c].push((r, -1.0));
        } else {
            cols[d + c - 1].push((r, 1.0));
        }
    }
}

/// The box `w_j ≤ B`, `−w_j ≤ B` as rows `row0..row0 + 2d` (columns `0..d`);
/// the bound `B` goes in the right-hand side.
pub(crate) fn push_box(cols: &mut [Vec<(usize, f64)>], d: usize, row0: usize) {
    for (j, col) in cols.iter_mut().take(d).enumerate() {
        col.push((row0 + j, 1.0));
        col.push((row0 + d + j, -1.0));
    }
}

/// The threshold LP over `rows` of `p`: returns the solution with `x =
/// [w, b, t]` and one dual per row (box duals dropped).
pub(crate) fn solve_threshold(
    p: &Prepared,
    rows: &[(usize, bool)],
    opts: SolveOpts,
) -> Result<LpSolution, CertifyError> {
    let (d, k) = (p.d, p.k);
    let m_c = rows.len();
    let nv = d + k;
    let mut cols: Vec<Vec<(usize, f64)>> = (0..nv).map(|_| Vec::new()).collect();
    push_threshold_rows(p, rows, 0, &mut cols);
    cols[d + k - 1].extend((0..m_c).map(|r| (r, 1.0)));
    push_box(&mut cols, d, m_c);
    let mut rhs = vec![0.0; m_c + 2 * d];
    rhs[m_c..].fill(1.0);
    let mut q = vec![0.0; nv];
    q[nv - 1] = -1.0;
    let mut sol = solve("certificate LP", &q, cols, &rhs, 0, opts)?;
    sol.z.truncate(m_c);
    Ok(sol)
}

/// How far row `(i, upper)` is violated by `(w·x_i = score, b, t)`.
pub(crate) fn row_violation(
    p: &Prepared,
    score: f64,
    b: &[f64],
    t: f64,
    i: usize,
    upper: bool,
) -> f64 {
    let c = p.cls[i];
    if upper {
        score - b[c] + t
    } else {
        -score + b[c - 1] + t
    }
}

/// A dual-certified upper bound on the margin of the *full* LP from duals `y
/// ≥ 0` on `rows` (weak duality; scaled units): `t ≤ (‖r‖₁ + M Σ|bal_k|) /
/// Σy` with `r = Σ y_r s_r x_r` and `bal_k` the threshold imbalance.
pub(crate) fn dual_bound(p: &Prepared, rows: &[(usize, bool)], y: &[f64]) -> f64 {
    let mut r = vec![0.0f64; p.d];
    let mut bal = vec![0.0f64; p.k - 1];
    let mut sum = 0.0;
    for (&(i, upper), &yi) in rows.iter().zip(y) {
        let yi = yi.max(0.0);
        sum += yi;
        let sign = if upper { yi } else { -yi };
        for (rj, &v) in r.iter_mut().zip(p.row(i)) {
            *rj += sign * v;
        }
        let c = p.cls[i];
        if upper {
            bal[c] += yi;
        } else {
            bal[c - 1] -= yi;
        }
    }
    if sum <= 0.0 {
        return f64::INFINITY;
    }
    let r1: f64 = r.iter().map(|v| v.abs()).sum();
    let b1: f64 = bal.iter().map(|v| v.abs()).sum();
    (r1 + p.max_l1 * b1) / sum
}
