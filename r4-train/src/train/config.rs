//! Training settings, validated in one place.

use serde::Serialize;

use r4_core::MlpShape;
use r4_infer::{Activation, OutputActivation, SoftRankKind};

use crate::data::Dataset;

/// Largest group (classes × trajectories per class) the PAV workspace holds.
pub const MAX_GROUP: usize = 256;

/// Most worker threads a run may ask for.
pub const MAX_THREADS: usize = 1024;

/// The default Sinkhorn strength: best of 0.003–0.3 on the built-in arm
/// (test TAC 0.888 at 0.01 against 0.83 at 0.1 and 0.81 at 0.3).
pub const SINKHORN_EPS: f64 = 0.01;

/// The default strength of the z-scored Sinkhorn: the R4 authors' own
/// (`ranking_mse_ot(.., eps=0.1)` in IRLL/R4 `lossFunctions/rMSE_ot.py`).
pub const SINKHORN_ZSCORE_EPS: f64 = 0.1;

/// The default ε of a soft rank: 1 for PAV (in return units),
/// [`SINKHORN_EPS`] and [`SINKHORN_ZSCORE_EPS`] for the Sinkhorn variants.
///
/// ```
/// use r4_infer::SoftRankKind;
/// assert_eq!(r4_train::train::default_eps(SoftRankKind::SinkhornZscore), 0.1);
/// ```
pub fn default_eps(kind: SoftRankKind) -> f64 {
    match kind {
        SoftRankKind::Sinkhorn => SINKHORN_EPS,
        SoftRankKind::SinkhornZscore => SINKHORN_ZSCORE_EPS,
        _ => 1.0,
    }
}

/// Training settings.
///
/// `Default` is the R4 paper's recipe (PAV L2 soft rank with ε = 1, 64 groups
/// of one trajectory per class, 100-100 ReLU MLP, Adam 3e-4, 1500 steps,
/// undiscounted returns) with one change measured on the MuJoCo Reacher and
/// Hopper data: an ensemble of 4 members that differ in seed (initialisation
/// and sampling) but all see every trajectory. Test tau-b over seeds 0–2, and
/// wall-clock on 2 cores:
///
/// | | Reacher | Hopper |
/// |---|---|---|
/// | paper recipe (1 member), r4 | 0.888–0.895, 8 s | 0.929–0.936, 3 s |
/// | 5 members, class-stratified bootstrap | — | 0.939–0.941 |
/// | 5 members, all data | 0.907–0.908, 33 s | 0.945–0.947, 13 s |
/// | **4 members, all data (default)** | **0.908–0.911, 23 s** | **0.943–0.946, 9 s** |
///
/// Four members keep two cores evenly busy (members train in parallel, one
/// thread each).
///
/// [`TrainConfig::paper`] is the single-member recipe. What `r4 train` and
/// Python's `r4.train` train by default is [`TrainConfig::recommended`] with
/// its L2 penalty chosen by [`Search::default`](crate::train::Search).
/// [`TrainConfig::validate`]
/// checks every field; [`train`](crate::train::train) and
/// [`OnlineLearner::new`](crate::online::OnlineLearner::new) call it.
///
/// ```
/// use r4_train::train::{ConfigError, TrainConfig};
/// assert!(TrainConfig::default().validate().is_ok());
/// let bad = TrainConfig { steps: 0, ..TrainConfig::default() };
/// assert_eq!(bad.validate().unwrap_err().field(), "steps");
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainConfig {
    /// The loss: R4's rMSE over soft ranks, or a baseline.
    pub loss: Loss,
    /// Optimiser steps per member.
    pub steps: usize,
    /// Groups per step.
    pub batch: usize,
    /// Adam learning rate.
    pub lr: f32,
    /// Decay the learning rate from `lr` to 0 over `steps` on a half cosine
    /// (off: constant).
    pub lr_decay: bool,
    /// Hidden widths (empty: linear reward).
    pub hidden: Vec<usize>,
    /// Activation after each hidden layer (ReLU; leaky ReLU is White et al.'s
    /// RbRL network).
    pub activation: Activation,
    /// Output activation (linear; tanh is White et al.'s RbRL network).
    pub output_activation: OutputActivation,
    /// L2 penalty λ on all parameters: an f64 from every front end to the
    /// optimiser, which narrows it to the f32 of the weights
    /// ([`Adam::new`](crate::train::adam::Adam::new)).
    pub l2: f64,
    /// Weight of the pairwise term of `rmse-bt` and `rmse-logistic` (0: rMSE).
    pub pair_weight: f64,
    /// Soft-rank operator.
    pub soft_rank: SoftRankKind,
    /// Soft-rank strength ε.
    pub eps: f64,
    /// Z-score each group's returns before ranking.
    pub zscore: bool,
    /// Trajectories per class in a group.
    pub per_class: usize,
    /// The target ranks of a class's trajectories within a group (with
    /// `per_class > 1`): the class's mid-rank for all of them, or its ranks
    /// in the order the network currently predicts.
    pub within_class: WithinClass,
    /// Discount of predicted returns.
    pub gamma: f64,
    /// Use only the state as input.
    pub state_only: bool,
    /// Normalise inputs with the training data's mean and std.
    pub normalize: bool,
    /// Ensemble members.
    pub ensemble: usize,
    /// Train each member on a class-stratified bootstrap resample (bagging;
    /// only with more than one member). Off by default: on 400 trajectories it
    /// measured worse than giving every member all the data.
    pub bootstrap: bool,
    /// Base seed.
    pub seed: u64,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Fraction of the data held out (stratified) for checkpoint selection.
    pub val_frac: f64,
    /// Evaluate every this many steps.
    pub eval_every: usize,
    /// Stop a member after this many evaluations without improvement (needs
    /// `val_frac > 0`).
    pub patience: Option<usize>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            loss: Loss::Rmse,
            steps: 1500,
            batch: 64,
            lr: 3e-4,
            lr_decay: false,
            hidden: vec![100, 100],
            activation: Activation::Relu,
            output_activation: OutputActivation::Linear,
            l2: 0.0,
            pair_weight: 1.0,
            soft_rank: SoftRankKind::PavL2,
            eps: 1.0,
            zscore: false,
            per_class: 1,
            within_class: WithinClass::MidRank,
            gamma: 1.0,
            state_only: false,
            normalize: true,
            ensemble: 4,
            bootstrap: false,
            seed: 0,
            threads: 0,
            val_frac: 0.0,
            eval_every: 100,
            patience: None,
        }
    }
}

/// The training loss.
///
/// Every loss sees the same labels per step: `batch` groups of `per_class`
/// trajectories of every class (RbRL draws the same number uniformly instead,
/// as its paper does, so class shares vary from batch to batch).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loss {
    /// R4: ranking mean squared error over differentiable soft ranks.
    Rmse,
    /// Rating-based RL as White et al. (AAAI 2024) wrote it: class boundaries
    /// that follow the batch's predictions; see [`crate::losses::rbrl_adaptive`].
    Rbrl,
    /// A variant of RbRL with boundaries fixed at the batch's class shares;
    /// see [`crate::losses::rbrl`].
    RbrlFixed,
    /// Bradley–Terry on preferences derived from the ratings (every
    /// cross-class pair in a group): see [`crate::losses::bradley_terry`].
    BradleyTerry,
    /// R4 plus a logistic term on the misordered cross-class pairs of each
    /// group ([`crate::losses::misordered_logistic`]), weight 1: the rank
    /// loss keeps its gradient where PAV's vanishes.
    RmseLogistic,
    /// R4 plus Bradley–Terry over every cross-class pair of each group
    /// ([`crate::losses::bradley_terry`]), weight 1: rMSE's soft ranks with
    /// a pairwise margin that never saturates.
    RmseBt,
    /// R4 with every return of a step divided by the standard deviation of
    /// the step's returns, detached: ε is then relative to the batch's spread,
    /// so the network cannot make the PAV soft ranks hard (and their gradient
    /// zero) by growing its output scale.
    RmseScaled,
}

r4_infer::impl_names!(Loss, "loss", [
    Rmse => "rmse": "R4: ranking MSE over soft ranks (the paper's loss)",
    Rbrl => "rbrl": "rating-based RL as White et al. (2024) wrote it: k = 30, class boundaries that follow the batch's predictions",
    RbrlFixed => "rbrl-fixed": "the RbRL variant with boundaries fixed at the batch's class shares",
    BradleyTerry => "bt" | "bradley-terry": "Bradley–Terry on preferences derived from the ratings",
    RmseLogistic => "rmse-logistic": "R4 plus a logistic term on the misordered cross-class pairs of each group",
    RmseBt => "rmse-bt": "R4 plus a Bradley–Terry term (weight 1) over every cross-class pair of each group",
    RmseScaled => "rmse-scaled": "R4 with returns divided by the step's (detached) return std, so ε is relative",
]);

r4_infer::impl_names!(WithinClass, "within-class target", [
    MidRank => "mid-rank": "every trajectory of a class gets the class's mid-rank (the paper's)",
    Predicted => "predicted": "the class's ranks, in the order of the current predictions",
]);

/// Named settings are written in reports by their one name.
macro_rules! serialize_by_name {
    ($($ty:ty),+) => {$(
        impl Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }
    )+};
}
serialize_by_name!(Loss, WithinClass);

impl Loss {
    /// Whether the loss is R4's rMSE over soft ranks (alone or with a term
    /// added), so that ε and the soft rank apply.
    ///
    /// ```
    /// use r4_train::train::Loss;
    /// assert!(Loss::RmseBt.is_rank_loss());
    /// assert!(!Loss::BradleyTerry.is_rank_loss());
    /// ```
    pub fn is_rank_loss(self) -> bool {
        matches!(
            self,
            Self::Rmse | Self::RmseLogistic | Self::RmseBt | Self::RmseScaled
        )
    }
}

/// The target ranks of a class's trajectories within a group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WithinClass {
    /// Every trajectory of class `k` gets the class's mid-rank
    /// `k m + (m - 1) / 2` (the R4 paper's targets).
    MidRank,
    /// The class's ranks `k m, .., k m + m - 1` in the order of the current
    /// predicted returns (detached): only misorders across classes cost, so
    /// larger groups add cross-class pairs without asking for ties inside a
    /// class.
    Predicted,
}

/// A setting that is out of range or contradicts another. Messages name the
/// [`TrainConfig`] field; front ends map [`ConfigError::field`] to their own
/// names (the `r4` command prints `--steps` for `steps`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A number outside its range.
    #[error("`{field}` is {}, but must be {expected}", short(*value))]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// More hidden layers than a model file holds.
    #[error("`hidden` has {layers} layers, at most {max} are supported")]
    TooManyLayers {
        /// Layers asked for.
        layers: usize,
        /// The limit.
        max: usize,
    },
    /// A hidden width of 0 or above the limit.
    #[error("`hidden` layer {layer} has width {width}, which must be in 1..={max}")]
    HiddenWidth {
        /// 1-based layer.
        layer: usize,
        /// Its width.
        width: usize,
        /// The limit.
        max: usize,
    },
    /// A setting that only takes effect with another one.
    #[error("`{field}` has no effect without {needs}")]
    Requires {
        /// The setting given.
        field: &'static str,
        /// What it needs, in words.
        needs: &'static str,
    },
    /// A fixed setting and a search for it, both given.
    #[error("give `{fixed}` ({fixed_is}) or `{search}` ({search_is}), not both")]
    Conflict {
        /// The fixed setting.
        fixed: &'static str,
        /// What it is, in words.
        fixed_is: &'static str,
        /// The search option.
        search: &'static str,
        /// What it is, in words.
        search_is: &'static str,
    },
    /// A search option that is not usable.
    #[error("`{field}` {why}")]
    Search {
        /// The option.
        field: &'static str,
        /// What is wrong, in words.
        why: &'static str,
    },
}

/// A number in a message: plain when short, scientific when not.
fn short(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e7 || v.abs() < 1e-4) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl ConfigError {
    /// The [`TrainConfig`] field (or online setting) at fault.
    pub fn field(&self) -> &'static str {
        match self {
            Self::OutOfRange { field, .. }
            | Self::Requires { field, .. }
            | Self::Search { field, .. } => field,
            Self::Conflict { search, .. } => search,
            Self::TooManyLayers { .. } | Self::HiddenWidth { .. } => "hidden",
        }
    }
}

/// `Err(OutOfRange)` unless `ok`.
pub(crate) fn check(
    ok: bool,
    field: &'static str,
    value: f64,
    expected: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value,
            expected,
        })
    }
}

impl TrainConfig {
    /// The R4 paper's recipe exactly: one member.
    pub fn paper() -> Self {
        Self {
            ensemble: 1,
            ..Self::default()
        }
    }

    /// The settings `r4 train` and Python's `r4.train` start from: the
    /// defaults with R4's rMSE plus Bradley–Terry ([`Loss::RmseBt`]). Those
    /// two then choose λ with
    /// [`Search::default`](crate::train::Search) unless it is given: R4 with
    /// a Bradley–Terry term, not the paper's R4 (docs/experiments.md).
    ///
    /// ```
    /// use r4_train::train::{Loss, TrainConfig};
    /// let cfg = TrainConfig::recommended();
    /// assert_eq!((cfg.loss, cfg.ensemble, cfg.l2), (Loss::RmseBt, 4, 0.0));
    /// ```
    pub fn recommended() -> Self {
        Self {
            loss: Loss::RmseBt,
            ..Self::default()
        }
    }

    /// White et al.'s RbRL recipe (github Dev1nW/Rating-based-Reinforcement-Learning,
    /// `reward_model.py`: `gen_net(H=256, n_layers=3, activation='tanh')`,
    /// `ensemble_size=3`, `lr=3e-4`): their loss, three hidden layers of 256
    /// leaky-ReLU units, a tanh output and 3 members.
    ///
    /// ```
    /// use r4_train::train::TrainConfig;
    /// let cfg = TrainConfig::rbrl();
    /// assert_eq!(cfg.hidden, [256, 256, 256]);
    /// assert_eq!(cfg.shape(12).unwrap().output_act(), r4_core::mlp::OutputAct::Tanh);
    /// ```
    pub fn rbrl() -> Self {
        Self {
            loss: Loss::Rbrl,
            hidden: vec![256; 3],
            activation: Activation::LeakyRelu,
            output_activation: OutputActivation::Tanh,
            ensemble: 3,
            ..Self::default()
        }
    }

    /// The network for `inputs` inputs: the hidden widths and activations.
    pub fn shape(&self, inputs: usize) -> Result<MlpShape, r4_core::MlpError> {
        Ok(MlpShape::new(inputs, &self.hidden)?
            .with_activations(self.activation.kernel(), self.output_activation.kernel()))
    }

    /// Checks every field against its range and against what the model file
    /// can store (ε, learning rate and L2 are stored as `f32`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let f32_ok = |v: f64| (v as f32).is_finite();
        // The model file records steps and batch as 32-bit counts.
        check(
            (1..=u32::MAX as usize).contains(&self.steps),
            "steps",
            self.steps as f64,
            "in 1..=4294967295",
        )?;
        check(
            (1..=u32::MAX as usize).contains(&self.batch),
            "batch",
            self.batch as f64,
            "in 1..=4294967295",
        )?;
        check(
            self.lr.is_finite() && self.lr > 0.0,
            "lr",
            self.lr as f64,
            "a positive number",
        )?;
        check(
            self.l2.is_finite() && self.l2 >= 0.0,
            "l2",
            self.l2,
            "a non-negative number",
        )?;
        check(
            self.eps.is_finite() && f32_ok(self.eps) && self.eps as f32 > 0.0,
            "eps",
            self.eps,
            "a positive number that fits in f32 (about 1.2e-38 to 3.4e38)",
        )?;
        check(
            self.gamma.is_finite() && (0.0..=1.0).contains(&self.gamma),
            "gamma",
            self.gamma,
            "in [0, 1]",
        )?;
        if self.hidden.len() > r4_core::mlp::MAX_HIDDEN_LAYERS {
            return Err(ConfigError::TooManyLayers {
                layers: self.hidden.len(),
                max: r4_core::mlp::MAX_HIDDEN_LAYERS,
            });
        }
        if let Some(l) = self
            .hidden
            .iter()
            .position(|&h| h == 0 || h > r4_core::mlp::MAX_WIDTH)
        {
            return Err(ConfigError::HiddenWidth {
                layer: l + 1,
                width: self.hidden[l],
                max: r4_core::mlp::MAX_WIDTH,
            });
        }
        check(
            (1..=r4_infer::MAX_MEMBERS as usize).contains(&self.ensemble),
            "ensemble",
            self.ensemble as f64,
            "in 1..=256",
        )?;
        check(
            (1..=MAX_GROUP).contains(&self.per_class),
            "per_class",
            self.per_class as f64,
            "in 1..=256",
        )?;
        check(
            self.threads <= MAX_THREADS,
            "threads",
            self.threads as f64,
            "at most 1024 (0: all cores)",
        )?;
        check(
            (0.0..0.95).contains(&self.val_frac),
            "val_frac",
            self.val_frac,
            "in [0, 0.95)",
        )?;
        check(
            self.eval_every >= 1,
            "eval_every",
            self.eval_every as f64,
            "at least 1",
        )?;
        if let Some(p) = self.patience {
            check(p >= 1, "patience", p as f64, "at least 1")?;
            if self.val_frac <= 0.0 {
                return Err(ConfigError::Requires {
                    field: "patience",
                    needs: "a validation split (`val_frac` > 0)",
                });
            }
        }
        check(
            self.pair_weight.is_finite() && self.pair_weight >= 0.0 && f32_ok(self.pair_weight),
            "pair_weight",
            self.pair_weight,
            "finite and at least 0",
        )?;
        if self.pair_weight != 1.0 && !matches!(self.loss, Loss::RmseBt | Loss::RmseLogistic) {
            return Err(ConfigError::Requires {
                field: "pair_weight",
                needs: "a loss with a pairwise term (rmse-bt or rmse-logistic)",
            });
        }
        if self.within_class == WithinClass::Predicted {
            if self.per_class < 2 {
                return Err(ConfigError::Requires {
                    field: "within_class",
                    needs: "more than one trajectory per class in a group (`per_class` > 1)",
                });
            }
            if !self.loss.is_rank_loss() {
                return Err(ConfigError::Requires {
                    field: "within_class",
                    needs: "an R4 loss (rmse, rmse-logistic, rmse-bt or rmse-scaled)",
                });
            }
        }
        Ok(())
    }
}

impl TrainConfig {
    /// About how many bytes training on `data` takes at its peak: the
    /// normalised inputs, every member's parameters, Adam moments, best
    /// checkpoint and gradients, the activations of the steps trained in
    /// parallel, and the encoded model. Used to refuse a run that cannot fit
    /// before it starts. `u64::MAX` for a network shape [`Self::validate`]
    /// refuses.
    pub fn memory_estimate(&self, data: &Dataset) -> u64 {
        let d = (data.obs_dim + if self.state_only { 0 } else { data.act_dim }) as u64;
        // An invalid shape is refused by `validate`; it needs no estimate.
        let Ok(shape) = r4_core::MlpShape::new(d as usize, &self.hidden) else {
            return u64::MAX;
        };
        let params = shape.param_count() as u64;
        let width_sum = shape.hidden().iter().sum::<usize>() as u64 + 1;
        let steps = data.total_steps() as u64;
        let group = (data.num_classes * self.per_class) as u64;
        let rows = steps.min(
            (self.batch as u64)
                .saturating_mul(group)
                .saturating_mul(data.horizon as u64),
        );
        let threads = crate::par::threads_or_all(self.threads) as u64;
        let members = self.ensemble as u64;
        let (concurrent, step_threads) = if members == 1 {
            (1, threads)
        } else {
            (threads.min(members), 1)
        };
        let f = 4u64;
        let inputs = steps.saturating_mul(d).saturating_mul(f).saturating_mul(3);
        let kept = members
            .saturating_mul(params)
            .saturating_mul(f)
            .saturating_mul(3);
        let per_step_thread = params
            .saturating_add(rows.saturating_mul(width_sum.saturating_mul(2).saturating_add(d)))
            .saturating_mul(f);
        let per_member = params
            .saturating_mul(5 * f)
            .saturating_add(step_threads.saturating_mul(per_step_thread));
        inputs
            .saturating_add(kept)
            .saturating_add(concurrent.saturating_mul(per_member))
    }
}

/// The seed of ensemble member `member`: one derivation for every trainer
/// (batch and online), so member `k` starts the same everywhere.
///
/// ```
/// use r4_train::train::member_seed;
/// assert_eq!(member_seed(7, 0), 7);
/// assert_ne!(member_seed(7, 1), member_seed(7, 2));
/// ```
pub fn member_seed(seed: u64, member: usize) -> u64 {
    seed.wrapping_add((member as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}
