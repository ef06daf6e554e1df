//! One ensemble member's optimisation: sampling, steps, periodic evaluation,
//! best-checkpoint keeping and early stopping.

use r4_core::MlpShape;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::adam::Adam;
use super::config::{Loss, TrainConfig, member_seed};
use super::engine::StepEngine;
use super::error::TrainError;
use super::export::EvalPoint;
use super::inputs::predict_returns;
use super::net;
use crate::data::Dataset;
use crate::metrics::Metrics;
use crate::sampler::Sampler;

/// Progress reporting hook: called with (member, steps done, message).
pub type Progress<'a> = &'a (dyn Fn(usize, usize, &str) + Sync);

/// Everything the members share.
pub(crate) struct Shared<'a> {
    pub cfg: &'a TrainConfig,
    pub shape: MlpShape,
    pub train: &'a Dataset,
    pub x_train: &'a [f32],
    pub val: Option<(&'a Dataset, &'a [f32])>,
    pub test: Option<(&'a Dataset, &'a [f32])>,
    /// Set from outside to stop every member before its next step.
    pub stop: &'a std::sync::atomic::AtomicBool,
}

/// What one member's training produced.
pub(crate) struct MemberOut {
    pub params: Vec<f32>,
    pub best_step: usize,
    pub history: Vec<EvalPoint>,
    pub steps_taken: usize,
}

/// The state a member carries from step to step: parameters, optimiser and
/// sampling stream. The batch trainer and the online learner both start
/// members here, so member `k` of a seed starts identically in both.
#[derive(Debug, Clone)]
pub(crate) struct MemberState {
    pub params: Vec<f32>,
    pub adam: Adam,
    pub rng: ChaCha8Rng,
}

impl MemberState {
    pub fn new(cfg: &TrainConfig, shape: &MlpShape, member: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(member_seed(cfg.seed, member));
        let params = net::init_params(shape, &mut rng);
        Self {
            adam: Adam::new(params.len(), cfg.lr, cfg.l2),
            params,
            rng,
        }
    }

    /// One optimiser step on the trajectories `indices` (positions in the
    /// engine's dataset) drawn by `sampler`; returns the step's loss.
    pub fn step(
        &mut self,
        cfg: &TrainConfig,
        sampler: &Sampler,
        indices: Option<&[usize]>,
        n: usize,
        engine: &mut StepEngine<'_>,
        picks: &mut Vec<usize>,
    ) -> f64 {
        sample_picks(cfg, sampler, n, &mut self.rng, picks);
        if let Some(idx) = indices {
            for p in picks.iter_mut() {
                *p = idx[*p];
            }
        }
        let (loss, grad) = engine.loss_grad(&self.params, picks);
        self.adam.step(&mut self.params, grad);
        loss
    }
}

/// One member's training, stepped in stages: [`MemberRun::advance`] to a
/// step, then on from there; advancing to `cfg.steps` in one call or in
/// several gives the same member bit for bit (the learning-rate schedule
/// follows `cfg.steps`, and everything a step carries is kept here).
pub(crate) struct MemberRun {
    member: usize,
    state: MemberState,
    best: (f64, usize, Vec<f32>),
    since_best: usize,
    loss_acc: (f64, usize),
    history: Vec<EvalPoint>,
    steps_taken: usize,
    stopped_early: bool,
}

impl MemberRun {
    /// Member `member` of the training `sh.cfg`, before its first step.
    pub fn new(sh: &Shared<'_>, member: usize) -> Self {
        let state = MemberState::new(sh.cfg, &sh.shape, member);
        Self {
            member,
            best: (f64::NEG_INFINITY, 0, state.params.clone()),
            state,
            since_best: 0,
            loss_acc: (0.0, 0),
            history: Vec::new(),
            steps_taken: 0,
            stopped_early: false,
        }
    }

    /// Steps on the trajectories `indices` of the shared training set with
    /// `threads` threads until step `to` (at most `cfg.steps`), early
    /// stopping or an error.
    pub fn advance(
        &mut self,
        sh: &Shared<'_>,
        indices: &[usize],
        threads: usize,
        to: usize,
        progress: Progress<'_>,
    ) -> Result<(), TrainError> {
        let cfg = sh.cfg;
        let to = to.min(cfg.steps);
        if self.stopped_early || self.steps_taken >= to {
            return Ok(());
        }
        let member = self.member;
        let ratings: Vec<u32> = indices.iter().map(|&i| sh.train.ratings[i]).collect();
        let sampler = Sampler::new(&ratings, sh.train.num_classes, cfg.per_class);
        let mut engine = StepEngine::new(
            sh.shape,
            sh.train,
            sh.x_train,
            cfg,
            sampler.targets(),
            threads,
        )?;
        let gamma = cfg.gamma;
        let mut picks = Vec::new();
        let state = &mut self.state;
        for step in self.steps_taken + 1..=to {
            if sh.stop.load(std::sync::atomic::Ordering::Relaxed) {
                return Err(TrainError::Cancelled { member, step });
            }
            if cfg.lr_decay {
                state.adam.lr = decayed_lr(cfg.lr, step, cfg.steps);
            }
            let loss = state.step(
                cfg,
                &sampler,
                Some(indices),
                indices.len(),
                &mut engine,
                &mut picks,
            );
            if !loss.is_finite() || state.params.iter().any(|p| !p.is_finite()) {
                return Err(TrainError::Diverged {
                    member,
                    step,
                    what: if loss.is_finite() { "weights" } else { "loss" },
                });
            }
            self.loss_acc.0 += loss;
            self.loss_acc.1 += 1;
            self.steps_taken = step;

            if step % cfg.eval_every.max(1) == 0 || step == cfg.steps {
                let params = &state.params;
                let eval = |set: Option<(&Dataset, &[f32])>| {
                    set.map(|(ds, x)| {
                        Metrics::of(&predict_returns(&sh.shape, params, ds, x, gamma), ds)
                    })
                };
                let val = eval(sh.val);
                let test = eval(sh.test);
                let mean_loss = if self.loss_acc.1 > 0 {
                    self.loss_acc.0 / self.loss_acc.1 as f64
                } else {
                    f64::NAN
                };
                self.loss_acc = (0.0, 0);
                progress(member, step, &progress_message(mean_loss, val, test));
                self.history.push(EvalPoint {
                    member,
                    step,
                    loss: mean_loss,
                    val,
                    test,
                });
                if let Some(score) = val.and_then(|m| m.pairwise_accuracy) {
                    if score > self.best.0 {
                        self.best = (score, step, state.params.clone());
                        self.since_best = 0;
                    } else {
                        self.since_best += 1;
                        if cfg.patience.is_some_and(|p| self.since_best >= p) {
                            self.stopped_early = true;
                            break;
                        }
                    }
                }
            } else {
                progress(member, step, "");
            }
        }
        Ok(())
    }

    /// What the member has produced so far: its best checkpoint on the
    /// held-out split when `sh` has one (and it was evaluated), else its
    /// current parameters.
    pub fn out(&self, sh: &Shared<'_>) -> MemberOut {
        let (params, best_step) = if sh.val.is_some() && self.best.0.is_finite() {
            (self.best.2.clone(), self.best.1)
        } else {
            (self.state.params.clone(), self.steps_taken)
        };
        MemberOut {
            params,
            best_step,
            history: self.history.clone(),
            steps_taken: self.steps_taken,
        }
    }
}

fn progress_message(loss: f64, val: Option<Metrics>, test: Option<Metrics>) -> String {
    let mut msg = format!("loss {loss:.4}");
    if let Some(v) = val.and_then(|m| m.pairwise_accuracy) {
        msg += &format!(" val-acc {v:.4}");
    }
    if let Some(t) = test {
        if let Some(a) = t.pairwise_accuracy {
            msg += &format!(" test-acc {a:.4}");
        }
        if let Some(tau) = t.tau_b {
            msg += &format!(" test-tau {tau:.4}");
        }
    }
    msg
}

/// The learning rate of step `step` (1-based) of `steps` on a half cosine
/// from `lr` (step 1) towards 0 (after the last step).
///
/// The schedule is computed in f64 and rounded once, so every platform takes
/// the same steps.
fn decayed_lr(lr: f32, step: usize, steps: usize) -> f32 {
    let t = (step - 1) as f64 / steps.max(1) as f64;
    (lr as f64 * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())) as f32
}

/// One step's trajectory picks (positions in the sampler's ratings): class-
/// stratified groups, or for RbRL the same number drawn uniformly.
fn sample_picks(
    cfg: &TrainConfig,
    sampler: &Sampler,
    n: usize,
    rng: &mut impl Rng,
    picks: &mut Vec<usize>,
) {
    if matches!(cfg.loss, Loss::Rbrl | Loss::RbrlFixed) {
        picks.clear();
        for _ in 0..cfg.batch * sampler.group_size() {
            picks.push(rng.random_range(0..n));
        }
    } else {
        sampler.sample(rng, cfg.batch, picks);
    }
}

#[cfg(test)]
mod tests {
    use super::decayed_lr;

    #[test]
    fn the_cosine_schedule_starts_at_lr_and_falls_to_near_zero() {
        assert_eq!(decayed_lr(3e-4, 1, 100), 3e-4);
        assert!((decayed_lr(3e-4, 51, 100) - 1.5e-4).abs() < 1e-9);
        let last = decayed_lr(3e-4, 100, 100);
        assert!(last > 0.0 && last < 1e-6, "{last}");
        let lrs: Vec<f32> = (1..=100).map(|s| decayed_lr(1.0, s, 100)).collect();
        assert!(lrs.windows(2).all(|w| w[1] < w[0]));
    }
}
