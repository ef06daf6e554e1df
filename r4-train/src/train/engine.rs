//! One batched loss-and-gradient evaluation: the heart of a training step.
//!
//! Given the trajectories of one step (group after group), the engine gathers
//! the steps of each *unique* trajectory once (no padding), runs the network
//! over them with faer matrix products split across threads by trajectory,
//! forms the returns `G(T) = Σ_t γ^t f(s_t, a_t)` (f64), applies the loss per
//! group, and back-propagates `∂L/∂G · γ^t`, summing the threads' gradients
//! in a fixed order (so the result depends on the thread count, never on
//! timing). The threads are the engine's own ([`super::workers`]), spawned
//! once, not per pass.

use r4_core::MlpShape;
use r4_core::loss::{rmse, rmse_scratch_len};
use r4_core::softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig, SoftRanker};
use r4_infer::SoftRankKind;
use std::sync::Arc;

use super::config::{Loss, MAX_GROUP, TrainConfig, WithinClass};
use super::error::TrainError;
use super::net::{self, Tape};
use super::workers::{StepData, Workers};
use crate::data::Dataset;

enum Ranker {
    Pav(Box<Pav<MAX_GROUP>>),
    Sinkhorn(Vec<f64>, SinkhornConfig),
}

impl Ranker {
    fn new(kind: SoftRankKind, eps: f64, n: usize) -> Result<Self, TrainError> {
        Ok(match kind {
            SoftRankKind::PavL2 => Self::Pav(Box::new(Pav::new(eps, Regularization::L2)?)),
            SoftRankKind::PavKl => Self::Pav(Box::new(Pav::new(eps, Regularization::Kl)?)),
            _ => {
                let cfg = match kind {
                    SoftRankKind::SinkhornZscore => SinkhornConfig::zscored(eps),
                    _ => SinkhornConfig::with_eps(eps),
                };
                let mut w = vec![0.0; Sinkhorn::work_len(n)];
                Sinkhorn::new(cfg, &mut w)?;
                Self::Sinkhorn(w, cfg)
            }
        })
    }

    fn rmse(
        &mut self,
        x: &[f64],
        t: &[f64],
        zscore: bool,
        scratch: &mut [f64],
        g: &mut [f64],
    ) -> f64 {
        let r = match self {
            Self::Pav(p) => rmse(&mut **p, x, t, zscore, scratch, g),
            Self::Sinkhorn(w, cfg) => match Sinkhorn::new(*cfg, w) {
                Ok(mut s) => rmse(&mut s as &mut dyn SoftRanker, x, t, zscore, scratch, g),
                Err(e) => Err(e),
            },
        };
        // Returns are finite (finite inputs and weights); a failure means the
        // network diverged: contribute no gradient rather than NaN.
        r.unwrap_or_else(|_| {
            g.iter_mut().for_each(|v| *v = 0.0);
            f64::NAN
        })
    }
}

/// One batched loss-and-gradient evaluation: the heart of a training step,
/// reusable (and finite-difference tested) on its own.
pub struct StepEngine<'a> {
    loss: Loss,
    shape: MlpShape,
    ds: &'a Dataset,
    x: &'a [f32],
    gamma: f64,
    zscore: bool,
    group: usize,
    targets: Vec<f64>,
    /// Trajectories per class in a group and, with predicted-order targets,
    /// each group's own targets and an index buffer for sorting.
    per_class: usize,
    within: WithinClass,
    /// Weight of the pairwise term (rmse-bt, rmse-logistic).
    pair_weight: f64,
    group_targets: Vec<f64>,
    order: Vec<usize>,
    ranker: Ranker,
    scratch: Vec<f64>,
    gbuf: Vec<f64>,
    glog: Vec<f64>,
    xr: Vec<f64>,
    slot: Vec<usize>,
    unique: Vec<usize>,
    seg: Vec<usize>,
    /// The gathered inputs (and, with workers, a copy of the parameters):
    /// lent to the workers behind an `Arc` during a step.
    step: StepData,
    y: Vec<f32>,
    dy: Vec<f32>,
    /// This thread's activations, for the first share of the rows.
    tape: Tape,
    /// Threads for the other shares; `None` with one thread.
    workers: Option<Workers>,
    /// Each worker's output buffer, lent to it during the forward pass.
    ybufs: Vec<Vec<f32>>,
    /// Gradient of each share: this thread's first, then each worker's.
    grads: Vec<Vec<f32>>,
}

impl<'a> StepEngine<'a> {
    /// An engine over `ds` (with `x` its normalised inputs) for groups of
    /// `targets.len()` trajectories, using `threads` threads.
    pub fn new(
        shape: MlpShape,
        ds: &'a Dataset,
        x: &'a [f32],
        cfg: &TrainConfig,
        targets: Vec<f64>,
        threads: usize,
    ) -> Result<Self, TrainError> {
        let n = targets.len();
        if n > MAX_GROUP {
            return Err(TrainError::GroupTooLarge {
                classes: ds.num_classes,
                per_class: cfg.per_class,
                max: MAX_GROUP,
            });
        }
        let threads = threads.max(1);
        Ok(Self {
            loss: cfg.loss,
            shape,
            ds,
            x,
            gamma: cfg.gamma,
            zscore: cfg.zscore,
            group: n,
            group_targets: targets.clone(),
            targets,
            per_class: cfg.per_class.max(1),
            within: cfg.within_class,
            pair_weight: cfg.pair_weight,
            order: Vec::with_capacity(cfg.per_class),
            ranker: Ranker::new(cfg.soft_rank, cfg.eps, n)?,
            scratch: vec![0.0; rmse_scratch_len(n)],
            gbuf: vec![0.0; n],
            glog: vec![0.0; n],
            xr: vec![0.0; n],
            slot: vec![usize::MAX; ds.len()],
            unique: Vec::new(),
            seg: Vec::new(),
            step: StepData::default(),
            y: Vec::new(),
            dy: Vec::new(),
            tape: Tape::default(),
            workers: (threads > 1).then(|| Workers::new(shape, threads - 1)),
            ybufs: vec![Vec::new(); threads - 1],
            grads: (0..threads)
                .map(|_| vec![0.0; shape.param_count()])
                .collect(),
        })
    }

    /// The mean loss over the groups in `picks` (trajectory indices, group
    /// after group, in class order) and its gradient w.r.t. `params` (the L2
    /// penalty is not included; the optimiser adds it). For [`Loss::Rbrl`]
    /// `picks` is one batch of any length.
    pub fn loss_grad(&mut self, params: &[f32], picks: &[usize]) -> (f64, &mut [f32]) {
        let d = self.shape.inputs();
        self.gather(picks);
        let rows = *self.seg.last().unwrap_or(&0);
        self.y.resize(rows, 0.0);
        let cuts = chunk_cuts(&self.seg, self.grads.len());
        let shape = self.shape;
        // Forward: the workers over the later shares of the rows (with their
        // own copy of the parameters), this thread over the first.
        let lent = self.workers.as_ref().map(|w| {
            let mut step = std::mem::take(&mut self.step);
            step.params.clear();
            step.params.extend_from_slice(params);
            let step = Arc::new(step);
            for (i, (&c, y)) in cuts[1..].iter().zip(&mut self.ybufs).enumerate() {
                w.forward(i, &step, c, std::mem::take(y));
            }
            step
        });
        let (r0, r1) = cuts[0];
        let xb: &[f32] = lent.as_ref().map_or(&self.step.xb, |s| &s.xb);
        net::forward(
            &shape,
            params,
            &xb[r0 * d..r1 * d],
            r1 - r0,
            &mut self.y[r0..r1],
            &mut self.tape,
        );
        if let Some(w) = self.workers.as_mut() {
            for (i, (&(a, b), buf)) in cuts[1..].iter().zip(&mut self.ybufs).enumerate() {
                let y = w.finish(i);
                self.y[a..b].copy_from_slice(&y[..b - a]);
                *buf = y;
            }
        }
        let returns: Vec<f64> = (0..self.unique.len())
            .map(|k| {
                r4_core::returns::discounted_return(
                    &self.y[self.seg[k]..self.seg[k + 1]],
                    self.gamma,
                )
            })
            .collect();
        let (loss, d_ret) = self.return_gradient(picks, &returns);
        self.dy.resize(rows, 0.0);
        // Contributions 1e-10 below the largest are far below f32 precision of
        // the parameter gradients they are summed into; dropping them keeps
        // the backward pass out of subnormal arithmetic (which saturated
        // losses such as Bradley–Terry's otherwise reach).
        let floor = 1e-10 * d_ret.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, &dr) in d_ret.iter().enumerate() {
            let mut w = if dr.abs() < floor { 0.0 } else { dr };
            for v in &mut self.dy[self.seg[k]..self.seg[k + 1]] {
                *v = w as f32;
                w *= self.gamma;
            }
        }
        // Backward: each share into its own gradient buffer.
        let dy = Arc::new(std::mem::take(&mut self.dy));
        if let Some(w) = self.workers.as_ref() {
            for (i, grad) in self.grads[1..].iter_mut().enumerate() {
                w.backward(i, &dy, std::mem::take(grad));
            }
        }
        let xb: &[f32] = lent.as_ref().map_or(&self.step.xb, |s| &s.xb);
        let first = &mut self.grads[0];
        first.iter_mut().for_each(|v| *v = 0.0);
        net::backward(
            &shape,
            params,
            &xb[r0 * d..r1 * d],
            &dy[r0..r1],
            &mut self.tape,
            first,
        );
        if let Some(w) = self.workers.as_mut() {
            for (i, grad) in self.grads[1..].iter_mut().enumerate() {
                *grad = w.finish(i);
            }
        }
        // The workers hold no `Arc` of the step once they have answered.
        self.dy = Arc::try_unwrap(dy).unwrap_or_default();
        if let Some(step) = lent {
            self.step = Arc::try_unwrap(step).unwrap_or_default();
        }
        let (first, rest) = self.grads.split_at_mut(1);
        for g in rest.iter() {
            for (a, b) in first[0].iter_mut().zip(g) {
                *a += b;
            }
        }
        for &u in &self.unique {
            self.slot[u] = usize::MAX;
        }
        (loss, &mut first[0])
    }

    /// Collects the inputs of each distinct trajectory of `picks` once.
    fn gather(&mut self, picks: &[usize]) {
        let d = self.shape.inputs();
        self.unique.clear();
        self.unique.extend_from_slice(picks);
        self.unique.sort_unstable();
        self.unique.dedup();
        self.seg.clear();
        self.seg.push(0);
        self.step.xb.clear();
        for (k, &u) in self.unique.iter().enumerate() {
            self.slot[u] = k;
            let (a, b) = (self.ds.offsets[u], self.ds.offsets[u + 1]);
            self.step.xb.extend_from_slice(&self.x[a * d..b * d]);
            self.seg.push(self.seg[k] + b - a);
        }
    }

    /// The loss of `picks` given the unique trajectories' `returns`, and its
    /// gradient with respect to each unique return.
    fn return_gradient(&mut self, picks: &[usize], returns: &[f64]) -> (f64, Vec<f64>) {
        let n = self.group;
        let groups = picks.len() / n.max(1);
        let mut d_ret = vec![0.0f64; self.unique.len()];
        let mut loss = 0.0;
        if matches!(self.loss, Loss::Rbrl | Loss::RbrlFixed) {
            let r: Vec<f64> = picks.iter().map(|&t| returns[self.slot[t]]).collect();
            let c: Vec<u32> = picks.iter().map(|&t| self.ds.ratings[t]).collect();
            let mut g = vec![0.0; picks.len()];
            let f = if self.loss == Loss::Rbrl {
                crate::losses::rbrl_adaptive
            } else {
                crate::losses::rbrl
            };
            loss = f(&r, &c, self.ds.num_classes, crate::losses::RBRL_K, &mut g);
            for (&t, &gv) in picks.iter().zip(&g) {
                d_ret[self.slot[t]] += gv;
            }
            return (loss, d_ret);
        }
        let mut cls = vec![0u32; n];
        // Loss::RmseScaled: the step's (detached) return spread.
        let inv_scale = if self.loss == Loss::RmseScaled {
            batch_inv_std(returns)
        } else {
            1.0
        };
        for g in picks.chunks_exact(n) {
            for (x, &t) in self.xr.iter_mut().zip(g) {
                *x = returns[self.slot[t]] * inv_scale;
            }
            if matches!(
                self.loss,
                Loss::BradleyTerry | Loss::RmseLogistic | Loss::RmseBt
            ) {
                for (c, &t) in cls.iter_mut().zip(g) {
                    *c = self.ds.ratings[t];
                }
            }
            loss += if self.loss == Loss::BradleyTerry {
                crate::losses::bradley_terry(&self.xr, &cls, &mut self.gbuf)
            } else {
                let targets = if self.within == WithinClass::Predicted && self.per_class > 1 {
                    predicted_targets(
                        &self.xr,
                        self.per_class,
                        &mut self.order,
                        &mut self.group_targets,
                    );
                    &self.group_targets
                } else {
                    &self.targets
                };
                let mut l = self.ranker.rmse(
                    &self.xr,
                    targets,
                    self.zscore,
                    &mut self.scratch,
                    &mut self.gbuf,
                );
                let pairwise = match self.loss {
                    Loss::RmseLogistic => Some(crate::losses::misordered_logistic as PairLoss),
                    Loss::RmseBt => Some(crate::losses::bradley_terry as PairLoss),
                    _ => None,
                };
                if let Some(f) = pairwise {
                    let w = self.pair_weight;
                    l += w * f(&self.xr, &cls, &mut self.glog);
                    for (a, b) in self.gbuf.iter_mut().zip(&self.glog) {
                        *a += w * b;
                    }
                }
                l
            };
            for (&t, &gv) in g.iter().zip(&self.gbuf) {
                d_ret[self.slot[t]] += gv * inv_scale / groups as f64;
            }
        }
        (loss / groups.max(1) as f64, d_ret)
    }
}

/// A pairwise term added to rMSE: loss of a group's returns and classes,
/// its gradient written to the last argument.
type PairLoss = fn(&[f64], &[u32], &mut [f64]) -> f64;

/// Targets of one group whose positions hold `m` trajectories per class in
/// class order: class `k`'s ranks `k m .. k m + m - 1`, given in the order of
/// the returns `x` (ties by position).
fn predicted_targets(x: &[f64], m: usize, order: &mut Vec<usize>, out: &mut [f64]) {
    for (k, block) in x.chunks(m).enumerate() {
        order.clear();
        order.extend(0..block.len());
        order.sort_by(|&a, &b| block[a].total_cmp(&block[b]).then(a.cmp(&b)));
        for (rank, &i) in order.iter().enumerate() {
            out[k * m + i] = (k * m + rank) as f64;
        }
    }
}

/// `1 / std` of the returns (population std over the step's distinct
/// trajectories), or 1 when they are (nearly) all equal.
fn batch_inv_std(returns: &[f64]) -> f64 {
    let n = returns.len() as f64;
    if returns.len() < 2 {
        return 1.0;
    }
    let mean = returns.iter().sum::<f64>() / n;
    let var = returns.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n;
    let sd = var.sqrt();
    if sd > 1e-12 * (1.0 + mean.abs()) {
        1.0 / sd
    } else {
        1.0
    }
}

/// Row ranges of `threads` chunks that cut only between trajectories
/// (`seg` holds the trajectories' first rows and the total).
fn chunk_cuts(seg: &[usize], threads: usize) -> Vec<(usize, usize)> {
    let rows = *seg.last().unwrap_or(&0);
    let mut cuts = Vec::with_capacity(threads);
    let mut start = 0;
    let mut k = 0;
    for t in 1..=threads {
        let target = rows * t / threads;
        while k + 1 < seg.len() && seg[k] < target {
            k += 1;
        }
        let end = if t == threads {
            rows
        } else {
            seg[k].max(start)
        };
        cuts.push((start, end));
        start = end;
    }
    cuts
}

#[cfg(test)]
mod tests {
    use super::predicted_targets;

    #[test]
    fn predicted_targets_rank_each_class_block_by_its_returns() {
        // Two classes of three: class 0's returns 5, 1, 3 get ranks 2, 0, 1;
        // class 1's 9, 9, 4 get 4, 5, 3 (ties by position).
        let x = [5.0, 1.0, 3.0, 9.0, 9.0, 4.0];
        let mut out = [0.0; 6];
        predicted_targets(&x, 3, &mut Vec::new(), &mut out);
        assert_eq!(out, [2.0, 0.0, 1.0, 4.0, 5.0, 3.0]);
        // The mean target of each class is its mid-rank, as the sampler's.
        assert_eq!(out[..3].iter().sum::<f64>() / 3.0, 1.0);
        assert_eq!(out[3..].iter().sum::<f64>() / 3.0, 4.0);
    }

    #[test]
    fn a_group_ordered_across_classes_costs_nothing_with_predicted_targets() {
        use r4_core::softrank::{Pav, Regularization};
        // Classes in order, far apart, shuffled inside each class: mid-ranks
        // still ask for ties inside a class, the predicted order does not.
        let x = [3.0, 1.0, 2.0, 13.0, 11.0, 12.0];
        let mid = [1.0, 1.0, 1.0, 4.0, 4.0, 4.0];
        let mut pred = [0.0; 6];
        predicted_targets(&x, 3, &mut Vec::new(), &mut pred);
        let mut pav = Pav::<8>::new(1e-3, Regularization::L2).unwrap();
        let mut scratch = vec![0.0; super::rmse_scratch_len(6)];
        let mut g = [0.0; 6];
        let l_pred = super::rmse(&mut pav, &x, &pred, false, &mut scratch, &mut g).unwrap();
        let l_mid = super::rmse(&mut pav, &x, &mid, false, &mut scratch, &mut g).unwrap();
        assert!(l_pred < 1e-12 && l_mid > 0.5, "{l_pred} vs {l_mid}");
    }
}
