//! The result of training: the model file's spec and parameters, with the
//! record of how they were obtained.

use r4_core::MlpShape;
use r4_infer::{ModelParts, ModelSpec, SoftRankSpec, TrainInfo};
use serde::Serialize;

use super::config::TrainConfig;
use super::error::TrainError;
use super::net;
use crate::data::Dataset;
use crate::metrics::Metrics;

/// One evaluation during training.
#[derive(Debug, Clone, Serialize)]
pub struct EvalPoint {
    /// Member.
    pub member: usize,
    /// Steps taken.
    pub step: usize,
    /// Mean training loss since the previous evaluation.
    pub loss: f64,
    /// On the held-out split.
    pub val: Option<Metrics>,
    /// On the test data.
    pub test: Option<Metrics>,
}

/// A trained model and the record of its training.
#[derive(Debug, Clone, Serialize)]
pub struct Trained {
    /// The model's spec (ready to encode).
    #[serde(skip)]
    pub spec: ModelSpec,
    /// Input mean.
    pub input_mean: Vec<f32>,
    /// Input inverse std.
    pub input_inv_std: Vec<f32>,
    /// All members' parameters, member after member.
    #[serde(skip)]
    pub params: Vec<f32>,
    /// Settings used.
    pub config: TrainConfig,
    /// Evaluations during training.
    pub history: Vec<EvalPoint>,
    /// Kept checkpoint of each member.
    pub best_step: Vec<usize>,
    /// Trajectories trained on / held out.
    pub train_trajectories: usize,
    /// Held-out trajectories.
    pub val_trajectories: usize,
    /// Wall-clock seconds of the optimisation.
    pub seconds: f64,
    /// Seconds per optimiser step (all members' steps / wall time).
    pub seconds_per_step: f64,
    /// Threads used.
    pub threads: usize,
    /// Network shape.
    #[serde(skip)]
    pub(crate) shape: MlpShape,
}

impl Trained {
    /// The parts to encode into a model file.
    pub fn parts(&self) -> ModelParts<'_> {
        ModelParts {
            spec: self.spec,
            input_mean: &self.input_mean,
            input_inv_std: &self.input_inv_std,
            params: &self.params,
        }
    }

    /// Network shape.
    pub fn shape(&self) -> MlpShape {
        self.shape
    }

    /// Parameters of member `k`.
    pub fn member_params(&self, k: usize) -> &[f32] {
        let p = self.shape.param_count();
        &self.params[k * p..(k + 1) * p]
    }
}

/// What [`model_spec`] needs to know besides the parameters.
pub(crate) struct SpecInputs<'a> {
    pub cfg: &'a TrainConfig,
    pub data: &'a Dataset,
    pub shape: &'a MlpShape,
    /// Normalised inputs of the training steps.
    pub x: &'a [f32],
    pub rows: usize,
    /// Steps recorded in the file.
    pub steps: usize,
    pub trajectories: usize,
}

/// The factor that makes the ensemble-mean per-step reward of `params` (its
/// members back to back) on the `rows` normalised inputs `x` unit-std (1
/// where the reward is constant or not finite).
pub(crate) fn unit_std_scale(shape: &MlpShape, params: &[f32], x: &[f32], rows: usize) -> f32 {
    let p = shape.param_count();
    let members = params.len() / p.max(1);
    let mut mean_reward = vec![0.0f64; rows];
    let mut y = vec![0.0f32; rows];
    for m in 0..members {
        net::predict(shape, &params[m * p..(m + 1) * p], x, rows, &mut y);
        for (a, &b) in mean_reward.iter_mut().zip(&y) {
            *a += b as f64 / members as f64;
        }
    }
    let nf = mean_reward.len().max(1) as f64;
    let mu = mean_reward.iter().sum::<f64>() / nf;
    let sd = (mean_reward.iter().map(|v| (v - mu) * (v - mu)).sum::<f64>() / nf).sqrt();
    let scale = (1.0 / sd) as f32;
    if sd > 1e-12 && scale.is_finite() && scale != 0.0 {
        scale
    } else {
        1.0
    }
}

/// The model file's spec for trained `params`: the output scale makes the
/// ensemble-mean per-step reward on the training inputs unit-std.
pub(crate) fn model_spec(s: &SpecInputs<'_>, params: &[f32]) -> Result<ModelSpec, TrainError> {
    let (cfg, shape) = (s.cfg, s.shape);
    let members = params.len() / shape.param_count().max(1);
    let output_scale = unit_std_scale(shape, params, s.x, s.rows);
    let hidden: Vec<u32> = cfg.hidden.iter().map(|&h| h as u32).collect();
    let mut spec = ModelSpec::new(
        s.data.obs_dim as u32,
        s.data.act_dim as u32,
        !cfg.state_only,
        &hidden,
    )?;
    spec.output_scale = output_scale;
    spec.activation = cfg.activation;
    spec.output_activation = cfg.output_activation;
    spec.gamma = cfg.gamma;
    spec.num_classes = s.data.num_classes as u32;
    spec.members = members as u32;
    spec.soft_rank = SoftRankSpec {
        kind: cfg.soft_rank,
        eps: cfg.eps as f32,
        zscore: cfg.zscore,
    };
    spec.train = TrainInfo {
        steps: s.steps as u32,
        batch: cfg.batch as u32,
        lr: cfg.lr,
        // The file records λ as the optimiser used it.
        l2: cfg.l2 as f32,
        seed: cfg.seed,
        trajectories: s.trajectories as u32,
    };
    spec.notes = r4_infer::TrainNotes::with_loss(cfg.loss.name())?;
    Ok(spec)
}
