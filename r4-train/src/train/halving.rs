//! Successive halving over a search's candidates: every candidate trains
//! on every validation split to a first rung (half its validation steps),
//! the best few by their mean over the splits go on from where they stand
//! to the full validation steps, and only those are scored at the end.
//! A kept candidate's final score is exactly the one a search without
//! halving gives it (the schedule follows the full steps, and resuming is
//! bit for bit), so halving changes a choice only when the candidate that
//! would have won is dropped at the first rung.

use std::sync::atomic::AtomicBool;

use super::ensemble::Staged;
use super::error::SearchError;
use super::validation::{ensemble_returns, split_sets};
use super::{Progress, TrainConfig};
use crate::data::Dataset;
use crate::metrics::pairwise_accuracy;

/// A (split, candidate) training: prepared while it trains, whether it is
/// still kept, and its score at the rung being trained.
struct Job<'a> {
    staged: Option<Staged<'a>>,
    alive: bool,
    score: Option<Result<f64, SearchError>>,
}

/// The bytes a prepared training `cfg` on `fit` holds between rungs: its
/// inputs, and each member's parameters, Adam moments and best copy.
fn held_bytes(cfg: &TrainConfig, fit: &Dataset) -> u64 {
    let d = fit.obs_dim + if cfg.state_only { 0 } else { fit.act_dim };
    let params = cfg.shape(d).map_or(0, |s| s.param_count()) as u64;
    let inputs = (fit.total_steps() * d) as u64 * 4;
    inputs + cfg.ensemble as u64 * params * 4 * 4
}

/// Every candidate's validation accuracy on every split at each rung.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Rungs {
    /// The validation steps of each rung (one rung without halving).
    pub steps: Vec<usize>,
    /// `[rung][candidate][split]`; NaN where a candidate did not reach the
    /// rung.
    pub by_split: Vec<Vec<Vec<f64>>>,
}

impl Rungs {
    /// Each candidate's accuracy on every split at the last rung (NaN for
    /// a candidate dropped before it).
    pub fn last(&self) -> &[Vec<f64>] {
        self.by_split.last().map_or(&[], Vec::as_slice)
    }
}

/// The first rung's steps of validation trainings of `steps` steps: half,
/// at least one.
pub(crate) fn first_rung(steps: usize) -> usize {
    (steps / 2).max(1)
}

/// The mean of `xs`, summed in order (NaN for none).
pub(crate) fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// The indices of the `keep` best of `scores` (highest first; the earlier of
/// equals first), in candidate order.
pub(crate) fn kept(scores: &[f64], keep: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    // A stable sort keeps the earlier of equals first.
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let mut k: Vec<usize> = order.into_iter().take(keep).collect();
    k.sort_unstable();
    k
}

/// Scores the candidate trainings `cfgs` (each a validation training's
/// settings: the same seed, steps and members, one thread) on `splits`
/// validation splits of `data`, split `i` made and trained by seed
/// `cfgs[0].seed + i` as [`validation_scores`](super::validation_scores)
/// makes them. `rung_steps` is the schedule ([`Search::rung_steps`](super::Search::rung_steps)):
/// with two rungs all candidates train to the first, the `keep` best by
/// mean accuracy over the splits go on to the second; with one, every
/// candidate trains to it.
///
/// Up to `workers` trainings run at once. `each(rung, split, candidate,
/// accuracy)` is called as each rung is scored, for the candidates in
/// consecutive groups of `group` (a search's outputs, each over its λ
/// grid): group by group, split by split within a group, candidate by
/// candidate within a split. A set `stop` cancels.
#[allow(clippy::too_many_arguments)]
pub(crate) fn halving_scores(
    cfgs: &[TrainConfig],
    data: &Dataset,
    splits: usize,
    rung_steps: &[usize],
    keep: usize,
    workers: usize,
    group: usize,
    progress: Progress<'_>,
    each: &mut dyn FnMut(usize, usize, usize, f64),
    stop: &AtomicBool,
) -> Result<Rungs, SearchError> {
    let Some(first) = cfgs.first() else {
        return Err(SearchError::EmptyGrid);
    };
    let n = cfgs.len();
    let halves = rung_steps.len() > 1;
    let parts = (0..splits)
        .map(|split| {
            let seed = first.seed.wrapping_add(split as u64);
            split_sets(data, seed).map(|(fit, val)| (seed, fit, val))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let cfg_of = |job: usize| TrainConfig {
        seed: parts[job / n].0,
        threads: 1,
        val_frac: 0.0,
        ..cfgs[job % n].clone()
    };
    let job_cfgs: Vec<TrainConfig> = (0..splits * n).map(cfg_of).collect();
    if halves {
        // Every training is held between the rungs: its inputs and state.
        let held: u64 = job_cfgs
            .iter()
            .enumerate()
            .map(|(job, c)| held_bytes(c, &parts[job / n].1))
            .sum();
        crate::mem::check(
            &format!(
                "halving a search: {} validation trainings held between its rungs (--l2-keep 0 holds none)",
                job_cfgs.len()
            ),
            held,
        )
        .map_err(super::TrainError::from)?;
    }
    // Every (split, candidate) training, prepared when it first trains and
    // released once it is scored at its last rung.
    let mut jobs: Vec<Job<'_>> = (0..splits * n)
        .map(|_| Job {
            staged: None,
            alive: true,
            score: None,
        })
        .collect();
    let mut by_split = Vec::new();
    for (rung, &to) in rung_steps.iter().enumerate() {
        let last = rung + 1 == rung_steps.len();
        crate::par::for_each_mut(&mut jobs, workers, |job, j| {
            if !j.alive {
                return;
            }
            let (fit, val) = (&parts[job / n].1, &parts[job / n].2);
            let scored = (|| {
                if j.staged.is_none() {
                    j.staged = Some(Staged::new(&job_cfgs[job], fit, None, stop)?);
                }
                match j.staged.as_mut() {
                    Some(t) => score(t, to, &job_cfgs[job], val, progress),
                    None => Ok(0.0),
                }
            })();
            j.score = Some(scored);
            if last {
                j.staged = None;
            }
        });
        let mut table = vec![vec![f64::NAN; splits]; n];
        for (job, j) in jobs.iter_mut().enumerate() {
            if let Some(acc) = j.score.take() {
                table[job % n][job / n] = acc?;
            }
        }
        let group = group.clamp(1, n);
        let order = (0..n).step_by(group).flat_map(|first| {
            (0..splits)
                .flat_map(move |split| (first..(first + group).min(n)).map(move |c| (split, c)))
        });
        for (split, cand) in order {
            let acc = table[cand][split];
            if acc.is_finite() {
                each(rung, split, cand, acc);
            }
        }
        if !last {
            let means: Vec<f64> = table
                .iter()
                .map(|s| {
                    if s.iter().all(|a| a.is_finite()) {
                        mean(s)
                    } else {
                        f64::NEG_INFINITY
                    }
                })
                .collect();
            let kept = kept(&means, keep);
            for (job, j) in jobs.iter_mut().enumerate() {
                if !kept.contains(&(job % n)) {
                    j.alive = false;
                    j.staged = None;
                }
            }
        }
        by_split.push(table);
    }
    Ok(Rungs {
        steps: rung_steps.to_vec(),
        by_split,
    })
}

/// Advances `t` to step `to` and scores it on `val`: the pairwise accuracy
/// of its ensemble's returns (0 when undefined).
fn score(
    t: &mut Staged<'_>,
    to: usize,
    cfg: &TrainConfig,
    val: &Dataset,
    progress: Progress<'_>,
) -> Result<f64, SearchError> {
    t.advance(to, progress)?;
    let trained = t.trained()?;
    let pred = ensemble_returns(&trained, cfg, val);
    Ok(pairwise_accuracy(&pred, &val.ratings).unwrap_or(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_are_kept_the_earlier_of_equals_first() {
        assert_eq!(kept(&[0.8, 0.9, 0.7, 0.9], 2), vec![1, 3]);
        assert_eq!(kept(&[0.9, 0.9, 0.9, 0.9], 2), vec![0, 1]);
        assert_eq!(kept(&[0.5, f64::NEG_INFINITY, 0.6], 2), vec![0, 2]);
        assert_eq!(kept(&[0.5], 3), vec![0]);
        assert_eq!((first_rung(750), first_rung(1)), (375, 1));
    }
}
