//! Which windows to ask the teacher about.

use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::{OnlineLearner, QueryStrategy};

/// One episode of a policy: `len × obs_dim` observations, `len × act_dim`
/// actions.
#[derive(Debug, Clone, Copy)]
pub struct Episode<'a> {
    /// Observations, row-major.
    pub obs: &'a [f32],
    /// Actions, row-major (empty when the learner is state-only and the
    /// policy has no actions).
    pub act: &'a [f32],
}

/// A window to rate: steps `start..start + len` of episode `episode` (an
/// index into the slice given to [`OnlineLearner::select_queries`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Query {
    /// Episode index.
    pub episode: usize,
    /// First step.
    pub start: usize,
    /// Steps.
    pub len: usize,
}

impl OnlineLearner {
    /// Picks `n` windows to rate among the last `recent` of `episodes` (a
    /// query's `episode` indexes `episodes`). Before any training the choice
    /// is uniform.
    pub fn select_queries(&mut self, episodes: &[Episode<'_>], n: usize) -> Vec<Query> {
        let first = episodes.len().saturating_sub(self.cfg.recent);
        let ad = self.act_dim_in();
        let cand: Vec<usize> = (first..episodes.len())
            .filter(|&e| {
                let ep = &episodes[e];
                let len = ep.obs.len() / self.obs_dim;
                len > 0
                    && ep.obs.len() == len * self.obs_dim
                    && (ad == 0 || ep.act.len() >= len * ad)
                    && ep.obs.iter().chain(ep.act).all(|v| v.is_finite())
            })
            .collect();
        if cand.is_empty() || n == 0 {
            return Vec::new();
        }
        let l = self.cfg.segment_len;
        // Per-step rewards of each member on each candidate.
        let rewards: Vec<Vec<Vec<f32>>> = cand
            .iter()
            .map(|&e| {
                let ep = &episodes[e];
                let rows = ep.obs.len() / self.obs_dim;
                self.member_rewards(ep.obs, ep.act, rows)
            })
            .collect();
        let gamma = self.cfg.train.gamma;
        let window_returns = |k: usize, start: usize, len: usize| -> Vec<f64> {
            rewards[k]
                .iter()
                .map(|y| r4_core::returns::discounted_return(&y[start..start + len], gamma))
                .collect()
        };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let best_start = |k: usize, len: usize, rows: usize| -> usize {
            let score: Vec<f64> = (0..=rows - len)
                .map(|a| mean(&window_returns(k, a, len)))
                .collect();
            (0..score.len())
                .max_by(|&a, &b| score[a].total_cmp(&score[b]).then(b.cmp(&a)))
                .unwrap_or(0)
        };
        let trained = self.steps_done > 0;
        let rows_of = |k: usize| episodes[cand[k]].obs.len() / self.obs_dim;
        match self.cfg.strategy {
            QueryStrategy::Stratified => {
                let mut order: Vec<usize> = (0..cand.len()).collect();
                if trained {
                    let ret: Vec<f64> = (0..cand.len())
                        .map(|k| mean(&window_returns(k, 0, rows_of(k))))
                        .collect();
                    order.sort_by(|&a, &b| ret[a].total_cmp(&ret[b]).then(a.cmp(&b)));
                }
                let n_low_eps = ((cand.len() as f64 * self.cfg.low_fraction).round() as usize)
                    .clamp(usize::from(cand.len() > 1), cand.len());
                let (low, high) = order.split_at(n_low_eps);
                let n_low = if high.is_empty() {
                    n
                } else if low.is_empty() {
                    0
                } else {
                    ((n as f64 * self.cfg.low_share).round() as usize).min(n)
                };
                let mut picks = draw(&mut self.rng, low, n_low);
                picks.extend(draw(
                    &mut self.rng,
                    if high.is_empty() { low } else { high },
                    n - n_low,
                ));
                picks
                    .into_iter()
                    .map(|k| {
                        let rows = rows_of(k);
                        let len = l.min(rows);
                        let start =
                            if trained && self.rng.random_range(0.0..1.0) < self.cfg.best_window {
                                best_start(k, len, rows)
                            } else {
                                self.rng.random_range(0..=rows - len)
                            };
                        Query {
                            episode: cand[k],
                            start,
                            len,
                        }
                    })
                    .collect()
            }
            QueryStrategy::Disagreement => {
                // Candidates: each episode's best window and one uniform one.
                let mut windows: Vec<(f64, usize, usize, usize)> = Vec::new();
                for k in 0..cand.len() {
                    let rows = rows_of(k);
                    let len = l.min(rows);
                    let mut starts = vec![self.rng.random_range(0..=rows - len)];
                    if trained {
                        starts.push(best_start(k, len, rows));
                    }
                    starts.sort_unstable();
                    starts.dedup();
                    for s in starts {
                        let r = window_returns(k, s, len);
                        let m = mean(&r);
                        let sd = (r.iter().map(|v| (v - m) * (v - m)).sum::<f64>()
                            / r.len() as f64)
                            .sqrt();
                        windows.push((sd, k, s, len));
                    }
                }
                windows.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
                // Distinct episodes first, then the rest.
                let mut seen = vec![false; cand.len()];
                let mut out = Vec::with_capacity(n);
                for pass in 0..2 {
                    for &(_, k, s, len) in &windows {
                        if out.len() == n {
                            break;
                        }
                        let q = Query {
                            episode: cand[k],
                            start: s,
                            len,
                        };
                        if (pass == 0 && !seen[k]) || (pass == 1 && !out.contains(&q)) {
                            seen[k] = true;
                            out.push(q);
                        }
                    }
                }
                while out.len() < n {
                    let k = self.rng.random_range(0..cand.len());
                    let rows = rows_of(k);
                    let len = l.min(rows);
                    out.push(Query {
                        episode: cand[k],
                        start: self.rng.random_range(0..=rows - len),
                        len,
                    });
                }
                out
            }
        }
    }
}

/// `m` draws from `pool`: without replacement while it lasts, then again.
fn draw(rng: &mut ChaCha8Rng, pool: &[usize], m: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(m);
    if pool.is_empty() {
        return out;
    }
    while out.len() < m {
        let mut p = pool.to_vec();
        p.shuffle(rng);
        out.extend(p.into_iter().take(m - out.len()));
    }
    out
}
