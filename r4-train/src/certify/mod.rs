//! The feasible-set certificate for linear rewards.
//!
//! For `r_w(s, a) = w·φ(s, a)` the return of a trajectory is `w·Φ(T)` with
//! `Φ(T) = Σ_t γ^t φ(s_t, a_t)`. Ratings are respected when every trajectory
//! of a lower class gets a lower return than every one of a higher class.
//! That set of `w` is non-empty iff the *threshold LP*
//!
//! ```text
//! maximise t   s.t.  w·Φ(T) + t ≤ b_k   for T in class k      (k < K-1)
//!                    w·Φ(T) − t ≥ b_k   for T in class k+1
//!                    ‖w‖_∞ ≤ 1
//! ```
//!
//! has a positive optimum; it has O(N) rows, not the O(N²) of all pairs.
//!
//! ```text
//! Dataset ─> Features (Φ, f64) ─> certify ─> Certificate { feasible, w, thresholds, margin | conflicts }
//!                                 ├> soft       (ratings that would have to change)
//!                                 └> membership (is a learned linear reward inside?)
//! ```
//!
//! * **Feasible** verdicts are witnessed: `w` is re-checked in `f64` on every
//!   trajectory, thresholds are the midpoints of the observed gaps, and
//!   `margin` is half the smallest gap that `w` actually achieves.
//! * **Infeasible** verdicts are proven by the dual: the trajectories in its
//!   support are the ratings that contradict each other (ranked by dual
//!   weight), and weak duality turns the duals into an upper bound on the
//!   margin, which must be below [`CertifyConfig::tolerance`] (relative to
//!   the largest `|Φ − mean Φ|`).
//! * Any other solver outcome is an error naming clarabel's status.
//!
//! Large inputs are solved by constraint generation: the LP on a working set
//! of rows, then every row is checked and the most violated are added, until
//! none is; few rows are active at the optimum.
//!
//! ```
//! use r4_train::certify::{certify, CertifyConfig, Features};
//!
//! // One feature; classes ordered by it: feasible.
//! let f = Features::from_rows(vec![0.0, 1.0, 2.0, 3.0], 1, vec![0, 0, 1, 1]).unwrap();
//! let c = certify(&f, &CertifyConfig::default()).unwrap();
//! assert!(c.feasible && c.margin > 0.0);
//! assert!((c.margin - 0.5).abs() < 1e-6); // gap 1 between classes, w = 1
//!
//! // Swap two ratings: infeasible, and both swapped rows are conflicts.
//! let f = Features::from_rows(vec![0.0, 1.0, 2.0, 3.0], 1, vec![0, 1, 0, 1]).unwrap();
//! let c = certify(&f, &CertifyConfig::default()).unwrap();
//! assert!(!c.feasible);
//! assert!(c.conflicts.iter().any(|k| k.trajectory == 1));
//! assert!(c.conflicts.iter().any(|k| k.trajectory == 2));
//! ```

mod features;
mod lp;
mod membership;
mod pairwise;
mod report;
mod soft;
mod synthetic;

use std::time::Instant;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use features::{FeatureConfig, Features};
pub use membership::{Membership, linear_model_weights, membership};
pub use pairwise::pairwise_margin;
pub use report::{Report, ReportOptions, report};
pub use soft::{Flagged, SoftConfig, SoftResult, soft};
pub use synthetic::realizable;

use lp::{Prepared, SolveOpts};

/// What can go wrong while certifying.
#[derive(Debug, Clone, PartialEq)]
pub enum CertifyError {
    /// No trajectories.
    Empty,
    /// Zero features per trajectory.
    NoFeatures,
    /// Every trajectory has the same rating: there is nothing to separate.
    OneClass {
        /// The one class.
        class: u32,
        /// How many trajectories carry it.
        trajectories: usize,
    },
    /// `γ` outside `(0, 1]`.
    Gamma(f64),
    /// A feature is NaN or infinite (or its discounted sum overflowed).
    NonFinite {
        /// Row.
        trajectory: usize,
        /// Column.
        feature: usize,
    },
    /// Centred features overflow `f64`.
    Overflow,
    /// Inconsistent sizes.
    Shape(String),
    /// clarabel did not solve an LP.
    Solver {
        /// Which LP.
        stage: &'static str,
        /// clarabel's status (or setup error).
        status: String,
    },
    /// The solver's answer neither separates the classes nor proves that
    /// nothing does, within tolerance.
    Undecided {
        /// Half the smallest gap the solver's `w` achieves (original units).
        witness_margin: f64,
        /// The dual's upper bound on the margin (original units).
        margin_bound: f64,
    },
    /// A model cannot be read as a linear reward over these features.
    Model(String),
    /// A setting is out of range.
    Config(String),
}

impl std::fmt::Display for CertifyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Empty => write!(f, "no trajectories"),
            Self::NoFeatures => write!(f, "no features (state-only data with an empty state?)"),
            Self::OneClass {
                class,
                trajectories,
            } => write!(
                f,
                "all {trajectories} trajectories are rated {class}: a certificate needs at least two classes"
            ),
            Self::Gamma(g) => write!(f, "gamma {g} is not in (0, 1]"),
            Self::NonFinite {
                trajectory,
                feature,
            } => write!(
                f,
                "feature {feature} of trajectory {trajectory} is not finite (NaN, infinite, or its discounted sum overflows)"
            ),
            Self::Overflow => write!(f, "features are too large: centring them overflows f64"),
            Self::Shape(m) => write!(f, "{m}"),
            Self::Solver { stage, status } => {
                write!(f, "clarabel did not solve the {stage}: status {status}")
            }
            Self::Undecided {
                witness_margin,
                margin_bound,
            } => write!(
                f,
                "undecided: the solver's w achieves margin {witness_margin:e} and its dual bounds the margin by {margin_bound:e}; neither settles feasibility within tolerance"
            ),
            Self::Model(m) => write!(f, "{m}"),
            Self::Config(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for CertifyError {}

/// Certificate settings.
#[derive(Debug, Clone, PartialEq)]
pub struct CertifyConfig {
    /// Margins up to `tolerance × max |Φ − mean Φ|` count as zero. Default
    /// `1e-6`.
    pub tolerance: f64,
    /// Solve directly when the LP has at most this many rows (2 per
    /// trajectory of a middle class, 1 at the ends). Default 6000.
    pub direct_rows: usize,
    /// Trajectories in the first working set. Default 2000.
    pub initial: usize,
    /// Most violated rows added per round. Default 2000.
    pub max_add: usize,
    /// Rounds of constraint generation before giving up. Default 100.
    pub max_rounds: usize,
    /// Interior-point iterations per LP. Default 200.
    pub max_iter: u32,
    /// Seconds per LP (∞: none). Default ∞.
    pub time_limit: f64,
    /// Seed of the first working set.
    pub seed: u64,
}

impl Default for CertifyConfig {
    fn default() -> Self {
        Self {
            tolerance: 1e-6,
            direct_rows: 6000,
            initial: 2000,
            max_add: 2000,
            max_rounds: 100,
            max_iter: 200,
            time_limit: f64::INFINITY,
            seed: 0,
        }
    }
}

impl CertifyConfig {
    fn check(&self) -> Result<(), CertifyError> {
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(CertifyError::Config(format!(
                "tolerance {} is not in (0, 1)",
                self.tolerance
            )));
        }
        if self.initial == 0 || self.max_add == 0 || self.max_rounds == 0 || self.max_iter == 0 {
            return Err(CertifyError::Config(
                "initial, max_add, max_rounds and max_iter must be positive".into(),
            ));
        }
        if self.time_limit.is_nan() || self.time_limit <= 0.0 {
            return Err(CertifyError::Config(format!(
                "time limit {} is not positive",
                self.time_limit
            )));
        }
        Ok(())
    }

    fn opts(&self) -> SolveOpts {
        SolveOpts {
            max_iter: self.max_iter,
            time_limit: self.time_limit,
        }
    }
}

/// A trajectory in the dual's support: its rating contradicts others.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Conflict {
    /// Row index in the input.
    pub trajectory: usize,
    /// Its rating class.
    pub class: u32,
    /// Its share of the dual weight (all conflicts sum to about 1).
    pub weight: f64,
}

/// How the LP was solved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveStats {
    /// LP solves (constraint-generation rounds).
    pub rounds: usize,
    /// Rows in the last working set.
    pub working_rows: usize,
    /// Rows of the full LP.
    pub total_rows: usize,
    /// Interior-point iterations over all rounds.
    pub iterations: u64,
    /// clarabel's status on the last solve.
    pub status: String,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// The verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Certificate {
    /// Some linear reward respects every rating with a margin above
    /// tolerance.
    pub feasible: bool,
    /// Half the smallest gap `w` achieves between adjacent class groups
    /// (re-checked in f64; original units, `‖w‖_∞ ≤ 1`); 0 when infeasible.
    pub margin: f64,
    /// Smallest observed gap `min_{c>k} w·Φ − max_{c≤k} w·Φ` over boundaries
    /// (negative when `w` misorders some pair).
    pub smallest_gap: f64,
    /// When infeasible: the dual's proof that no `w` has a larger margin.
    pub margin_bound: f64,
    /// The separating direction (the solver's, clipped to the box).
    pub w: Vec<f64>,
    /// One threshold per boundary between present classes (midpoints of the
    /// observed gaps).
    pub thresholds: Vec<f64>,
    /// The classes that occur, in order; threshold `k` separates
    /// `classes[..=k]` from `classes[k+1..]`.
    pub classes: Vec<u32>,
    /// When infeasible: trajectories whose ratings contradict each other,
    /// largest dual weight first.
    pub conflicts: Vec<Conflict>,
    /// Solve statistics.
    pub stats: SolveStats,
}

/// Solves the threshold LP for `f` and returns the verdict.
///
/// See [the module docs](self) for what the verdict guarantees.
pub fn certify(f: &Features, cfg: &CertifyConfig) -> Result<Certificate, CertifyError> {
    cfg.check()?;
    let start = Instant::now();
    let p = Prepared::new(f)?;
    let all = p.all_rows();
    let total_rows = all.len();
    let mut in_ws = vec![false; total_rows];
    if total_rows <= cfg.direct_rows {
        in_ws.fill(true);
    } else {
        initial_working_set(&p, &all, cfg, &mut in_ws);
    }
    let eps = 1e-8 * p.max_l1.max(1.0);
    let mut rounds = 0;
    let mut iterations = 0u64;
    let (ws, sol) = loop {
        let ws: Vec<(usize, bool)> = all
            .iter()
            .zip(&in_ws)
            .filter(|(_, on)| **on)
            .map(|(r, _)| *r)
            .collect();
        let sol = lp::solve_threshold(&p, &ws, cfg.opts())?;
        rounds += 1;
        iterations += u64::from(sol.iterations);
        let (w, b, t) = split(&p, &sol.x);
        let scores = p.scores(&w);
        let mut viol: Vec<(f64, usize)> = all
            .iter()
            .enumerate()
            .filter(|(r, _)| !in_ws[*r])
            .filter_map(|(r, &(i, up))| {
                let v = lp::row_violation(&p, scores[i], b, t.max(0.0), i, up);
                (v > eps).then_some((v, r))
            })
            .collect();
        if viol.is_empty() {
            break (ws, sol);
        }
        if rounds >= cfg.max_rounds {
            return Err(CertifyError::Solver {
                stage: "certificate LP",
                status: format!(
                    "constraint generation did not converge in {rounds} rounds ({} rows still violated)",
                    viol.len()
                ),
            });
        }
        viol.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for &(_, r) in viol.iter().take(cfg.max_add) {
            in_ws[r] = true;
        }
    };

    let (w, _, _) = split(&p, &sol.x);
    let scores = p.scores(&w);
    let ext = p.boundary_extremes(&scores);
    let smallest = ext
        .iter()
        .map(|(lo, hi)| hi - lo)
        .fold(f64::INFINITY, f64::min);
    let witness = smallest / 2.0;
    let stats = SolveStats {
        rounds,
        working_rows: ws.len(),
        total_rows,
        iterations,
        status: format!("{:?}", sol.status),
        seconds: start.elapsed().as_secs_f64(),
    };
    let shift = lp::dot(&w, &p.mean);
    let thresholds: Vec<f64> = ext
        .iter()
        .map(|(lo, hi)| (lo + hi) / 2.0 * p.scale + shift)
        .collect();
    let mut cert = Certificate {
        feasible: false,
        margin: 0.0,
        smallest_gap: smallest * p.scale,
        margin_bound: 0.0,
        w,
        thresholds,
        classes: p.present.clone(),
        conflicts: Vec::new(),
        stats,
    };
    if witness > cfg.tolerance {
        cert.feasible = true;
        cert.margin = witness * p.scale;
        return Ok(cert);
    }
    let bound = lp::dual_bound(&p, &ws, &sol.z);
    if bound <= cfg.tolerance {
        cert.margin_bound = bound.max(0.0) * p.scale;
        cert.conflicts = conflicts(&p, &ws, &sol.z, &f.classes);
        return Ok(cert);
    }
    if witness > 0.0 {
        // A witness with a margin below tolerance that the dual cannot rule
        // out: still a separating w.
        cert.feasible = true;
        cert.margin = witness * p.scale;
        return Ok(cert);
    }
    Err(CertifyError::Undecided {
        witness_margin: witness * p.scale,
        margin_bound: bound * p.scale,
    })
}

/// `(w clipped to the box, b, t)` from an LP solution.
fn split<'a>(p: &Prepared, x: &'a [f64]) -> (Vec<f64>, &'a [f64], f64) {
    let w = x[..p.d].iter().map(|v| v.clamp(-1.0, 1.0)).collect();
    (w, &x[p.d..p.d + p.k - 1], x[p.d + p.k - 1])
}

/// Per-trajectory dual weight, normalised, support only, largest first.
fn conflicts(p: &Prepared, rows: &[(usize, bool)], z: &[f64], classes: &[u32]) -> Vec<Conflict> {
    let mut weight = vec![0.0f64; p.n];
    for (&(i, _), &y) in rows.iter().zip(z) {
        weight[i] += y.max(0.0);
    }
    let sum: f64 = weight.iter().sum();
    let max = weight.iter().copied().fold(0.0, f64::max);
    if sum <= 0.0 {
        return Vec::new();
    }
    let mut out: Vec<Conflict> = weight
        .iter()
        .enumerate()
        .filter(|(_, w)| **w > 1e-4 * max)
        .map(|(i, w)| Conflict {
            trajectory: i,
            class: classes[i],
            weight: w / sum,
        })
        .collect();
    out.sort_by(|a, b| {
        b.weight
            .total_cmp(&a.weight)
            .then(a.trajectory.cmp(&b.trajectory))
    });
    out
}

/// A class-stratified random sample plus, per class, the extremes along the
/// direction from the lowest to the highest class mean.
fn initial_working_set(
    p: &Prepared,
    all: &[(usize, bool)],
    cfg: &CertifyConfig,
    in_ws: &mut [bool],
) {
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); p.k];
    for i in 0..p.n {
        members[p.cls[i]].push(i);
    }
    let mut dir = vec![0.0f64; p.d];
    for (sign, c) in [(-1.0, 0), (1.0, p.k - 1)] {
        for &i in &members[c] {
            for (dj, &v) in dir.iter_mut().zip(p.row(i)) {
                *dj += sign * v / members[c].len() as f64;
            }
        }
    }
    let scores = p.scores(&dir);
    let per_class = cfg.initial.div_ceil(p.k).max(1);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut take = vec![false; p.n];
    for m in &mut members {
        let extremes = (per_class / 4).min(m.len());
        m.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(a.cmp(&b)));
        for &i in m.iter().take(extremes).chain(m.iter().rev().take(extremes)) {
            take[i] = true;
        }
        m.shuffle(&mut rng);
        for &i in m.iter().take(per_class.saturating_sub(2 * extremes)) {
            take[i] = true;
        }
    }
    for (on, &(i, _)) in in_ws.iter_mut().zip(all) {
        *on = take[i];
    }
}
