//! What a model file says about the model: sizes, normalisation layout,
//! activation, γ, rating classes, ensemble size, and how it was trained.

use r4_core::MlpShape;
use r4_core::mlp::{HiddenAct, MAX_HIDDEN_LAYERS, OutputAct};
use serde::{Deserialize, Serialize};

use crate::error::{InferError, ShapeDesc};
use crate::notes::TrainNotes;

/// Most ensemble members a file may hold.
pub const MAX_MEMBERS: u32 = 256;

/// Hidden-layer activation.
// Names in JSON are the CLI's (`relu`, `pav-l2`); the model file stores the
// variant index (postcard), so the names are not part of the format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Activation {
    /// `max(x, 0)`.
    Relu,
    /// `x` above 0, `0.01 x` below (PyTorch's `nn.LeakyReLU()`; White et
    /// al.'s RbRL network). Files with it are format version 2.
    LeakyRelu,
}

/// What the output passes through before the output scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum OutputActivation {
    /// The affine output itself (every format version 1 file).
    #[default]
    Linear,
    /// `tanh` (White et al.'s RbRL network): per-step rewards in
    /// `±output_scale`. Files with it are format version 2.
    Tanh,
    /// `softplus`, `ln(1 + e^v)`: per-step rewards of the sign of
    /// `output_scale` (positive for every model r4 trains), so returns grow
    /// with length where steps score alike. Files with it are format
    /// version 3.
    Softplus,
}

impl Activation {
    /// The kernel's activation.
    pub const fn kernel(self) -> HiddenAct {
        match self {
            Self::Relu => HiddenAct::Relu,
            Self::LeakyRelu => HiddenAct::LeakyRelu,
        }
    }
}

crate::impl_names!(Activation, "activation", [
    Relu => "relu": "max(x, 0)",
    LeakyRelu => "leaky-relu": "x above 0, 0.01 x below (White et al.'s RbRL network)",
]);

impl OutputActivation {
    /// The kernel's activation.
    pub const fn kernel(self) -> OutputAct {
        match self {
            Self::Linear => OutputAct::Linear,
            Self::Tanh => OutputAct::Tanh,
            Self::Softplus => OutputAct::Softplus,
        }
    }
}

crate::impl_names!(OutputActivation, "output activation", [
    Linear => "linear": "the affine output",
    Tanh => "tanh": "tanh of it (White et al.'s RbRL network)",
    Softplus => "softplus": "softplus of it: a positive per-step reward, so returns grow with episode length where steps score alike",
]);

/// The soft-rank operator a model was trained with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum SoftRankKind {
    /// Permutahedron projection, L2 regularisation (the R4 paper's default).
    PavL2,
    /// Permutahedron projection, KL regularisation.
    PavKl,
    /// Entropic optimal transport to sorted anchors, from the squashed
    /// z-scores (ott-jax).
    Sinkhorn,
    /// Entropic optimal transport to sorted anchors, from the plain z-scores
    /// with the unbiased std (the R4 authors' `rMSE_ot.py`).
    SinkhornZscore,
}

crate::impl_names!(SoftRankKind, "soft rank", [
    PavL2 => "pav-l2": "permutahedron projection, L2 (the paper's)",
    PavKl => "pav-kl": "permutahedron projection, KL",
    Sinkhorn => "sinkhorn": "entropic optimal transport (ott-jax: squashed z-scores)",
    SinkhornZscore => "sinkhorn-zscore": "entropic optimal transport from plain z-scores (the R4 authors' rMSE_ot.py)",
]);

/// Soft-rank settings used in training (informational at inference).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SoftRankSpec {
    /// Operator.
    pub kind: SoftRankKind,
    /// Regularisation strength ε (stored as `f32`: it is a record, and this
    /// keeps the file's overhead under 256 bytes).
    pub eps: f32,
    /// Whether each group's returns were z-scored before ranking.
    pub zscore: bool,
}

impl Default for SoftRankSpec {
    fn default() -> Self {
        Self {
            kind: SoftRankKind::PavL2,
            eps: 1.0,
            zscore: false,
        }
    }
}

/// Training settings recorded for `r4 inspect` (informational).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainInfo {
    /// Optimiser steps taken (of the kept checkpoint).
    pub steps: u32,
    /// Groups per step.
    pub batch: u32,
    /// Adam learning rate.
    pub lr: f32,
    /// L2 penalty λ.
    pub l2: f32,
    /// Base seed.
    pub seed: u64,
    /// Trajectories trained on.
    pub trajectories: u32,
}

/// The model's description, stored at the start of the payload.
///
/// The network input is `[s, a]` (or `s` alone when `uses_action` is false),
/// normalised as `(x - mean) * inv_std` per input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// Observation size.
    pub obs_dim: u32,
    /// Action size (stored even when actions are not inputs).
    pub act_dim: u32,
    /// Whether the action is part of the input.
    pub uses_action: bool,
    /// Number of hidden layers (0 = linear reward).
    pub depth: u8,
    /// Hidden widths; entries past `depth` are 0.
    pub hidden: [u32; MAX_HIDDEN_LAYERS],
    /// Hidden activation.
    pub activation: Activation,
    /// Output activation (format versions 2 and 3; version 1 files are
    /// linear).
    pub output_activation: OutputActivation,
    /// Output multiplier applied to every member (chosen by the trainer so
    /// per-step rewards on the training data have unit std).
    pub output_scale: f32,
    /// Constant added to the reward after scaling; 0 unless asked for (a shift
    /// changes the order of returns of trajectories of different lengths).
    pub output_shift: f32,
    /// Discount of the predicted return.
    pub gamma: f64,
    /// Number of rating classes the model was trained on.
    pub num_classes: u32,
    /// Ensemble members (each a full parameter set).
    pub members: u32,
    /// Soft-rank settings of training.
    pub soft_rank: SoftRankSpec,
    /// Other training settings.
    pub train: TrainInfo,
    /// What training recorded beyond its settings: the loss, the reward's
    /// statistics (stored after the floats, format version 4).
    #[serde(skip)]
    pub notes: TrainNotes,
}

impl ModelSpec {
    /// A single-member ReLU MLP spec with `hidden` widths; other fields take
    /// neutral values (scale 1, shift 0, γ 1, 2 classes, PAV L2 ε 1).
    pub fn new(
        obs_dim: u32,
        act_dim: u32,
        uses_action: bool,
        hidden: &[u32],
    ) -> Result<Self, InferError> {
        if hidden.len() > MAX_HIDDEN_LAYERS {
            return Err(InferError::InvalidSpec("more than 4 hidden layers"));
        }
        let mut h = [0u32; MAX_HIDDEN_LAYERS];
        h[..hidden.len()].copy_from_slice(hidden);
        let spec = Self {
            obs_dim,
            act_dim,
            uses_action,
            depth: hidden.len() as u8,
            hidden: h,
            activation: Activation::Relu,
            output_activation: OutputActivation::Linear,
            output_scale: 1.0,
            output_shift: 0.0,
            gamma: 1.0,
            num_classes: 2,
            members: 1,
            soft_rank: SoftRankSpec::default(),
            train: TrainInfo::default(),
            notes: TrainNotes::default(),
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Size of the network input: `obs_dim + act_dim` or `obs_dim`.
    pub fn input_dim(&self) -> usize {
        self.obs_dim as usize
            + if self.uses_action {
                self.act_dim as usize
            } else {
                0
            }
    }

    /// Hidden widths.
    pub fn hidden_widths(&self) -> &[u32] {
        &self.hidden[..(self.depth as usize).min(MAX_HIDDEN_LAYERS)]
    }

    /// The network shape, activations included.
    pub fn shape(&self) -> Result<MlpShape, InferError> {
        let mut h = [0usize; MAX_HIDDEN_LAYERS];
        let d = self.hidden_widths().len();
        for (o, &w) in h.iter_mut().zip(self.hidden_widths()) {
            *o = w as usize;
        }
        Ok(MlpShape::new(self.input_dim(), &h[..d])
            .map_err(InferError::Shape)?
            .with_activations(self.activation.kernel(), self.output_activation.kernel()))
    }

    /// The oldest format version that holds this spec: 4 when it carries
    /// training notes ([`TrainNotes`]), else 1 for ReLU with a linear output
    /// (so readers of version 1 keep reading such files), 3 for a softplus
    /// output (so readers of version 2 refuse it by its version rather than
    /// as a malformed payload), 2 otherwise.
    pub fn format_version(&self) -> u16 {
        if !self.notes.is_empty() {
            return 4;
        }
        match (self.activation, self.output_activation) {
            (_, OutputActivation::Softplus) => 3,
            (Activation::Relu, OutputActivation::Linear) => 1,
            _ => 2,
        }
    }

    /// Parameters of one member.
    pub fn params_per_member(&self) -> Result<usize, InferError> {
        Ok(self.shape()?.param_count())
    }

    /// Number of `f32` in the file's float block: mean and inverse std of each
    /// input, then every member's parameters.
    pub fn float_count(&self) -> Result<usize, InferError> {
        Ok(2 * self.input_dim() + self.members as usize * self.params_per_member()?)
    }

    /// Checks every field for consistency.
    pub fn validate(&self) -> Result<(), InferError> {
        if self.depth as usize > MAX_HIDDEN_LAYERS {
            return Err(InferError::InvalidSpec("more than 4 hidden layers"));
        }
        if self.hidden[self.depth as usize..].iter().any(|&w| w != 0) {
            return Err(InferError::InvalidSpec(
                "hidden widths past depth must be 0",
            ));
        }
        if self.obs_dim == 0 {
            return Err(InferError::InvalidSpec("observation size is 0"));
        }
        self.shape()?;
        if self.members == 0 || self.members > MAX_MEMBERS {
            return Err(InferError::InvalidSpec("ensemble size must be 1..=256"));
        }
        if !(self.output_scale.is_finite() && self.output_scale != 0.0) {
            return Err(InferError::InvalidSpec(
                "output scale must be finite and non-zero",
            ));
        }
        if !self.output_shift.is_finite() {
            return Err(InferError::InvalidSpec("output shift must be finite"));
        }
        if !(self.gamma.is_finite() && (0.0..=1.0).contains(&self.gamma)) {
            return Err(InferError::InvalidSpec("gamma must be in [0, 1]"));
        }
        if self.num_classes < 2 {
            return Err(InferError::InvalidSpec("at least 2 rating classes"));
        }
        if !(self.soft_rank.eps.is_finite() && self.soft_rank.eps > 0.0) {
            return Err(InferError::InvalidSpec(
                "soft-rank strength must be positive",
            ));
        }
        self.notes.validate()
    }
}

/// A shape as messages write it: `12-100-100-1`, with the activations named
/// (by the name table) when they are not ReLU and linear.
impl core::fmt::Display for ShapeDesc {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}", self.inputs)?;
        for h in &self.hidden[..(self.depth as usize).min(4)] {
            write!(f, "-{h}")?;
        }
        f.write_str("-1")?;
        use r4_core::mlp::{HiddenAct, OutputAct};
        match (self.hidden_act, self.output_act) {
            (HiddenAct::Relu, OutputAct::Linear) => Ok(()),
            (h, o) => {
                let h = match h {
                    HiddenAct::Relu => Activation::Relu,
                    HiddenAct::LeakyRelu => Activation::LeakyRelu,
                };
                let o = match o {
                    OutputAct::Linear => OutputActivation::Linear,
                    OutputAct::Tanh => OutputActivation::Tanh,
                    OutputAct::Softplus => OutputActivation::Softplus,
                };
                write!(f, " ({}, {} output)", h.name(), o.name())
            }
        }
    }
}
