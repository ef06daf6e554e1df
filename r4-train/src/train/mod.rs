//! The R4 trainer: class-stratified groups, predicted returns, rMSE through a
//! soft rank, Adam; ensembles; validation-based checkpointing.
//!
//! ```text
//! TrainConfig ─validate─> train (ensemble.rs)
//!   ├─ split.rs     held-out split, bootstrap resamples
//!   ├─ inputs.rs    [s, a] rows, normalisation (frozen into the model)
//!   ├─ member.rs    per member: Sampler ─> StepEngine ─> Adam, evaluation, best checkpoint
//!   │    └─ engine.rs  one step: unique trajectories ─> net.rs (faer) ─> returns ─> loss ─> gradient
//!   │         └─ workers.rs  the engine's threads, spawned once, one share of the rows each
//!   └─ export.rs    Trained: spec (output scale), parameters, history ─> r4_infer::save
//!
//! Search ─run─> Choice (search.rs: λ and the output on validation splits)
//!   ├─ halving.rs     two rungs: all candidates to half their steps, the best few on (Staged)
//!   └─ validation.rs  the one scorer: candidates trained on 80%, pairwise accuracy on 20%
//! ```
//!
//! One step of one member:
//!
//! 1. draw `batch` groups (one trajectory per class per group by default);
//! 2. gather the steps of each *unique* trajectory once (no padding) and run
//!    the network over all of them with faer matrix products, split across
//!    threads by trajectory;
//! 3. returns `G(T) = Σ_t γ^t f(s_t, a_t)` (f64), per group the rMSE of the
//!    soft ranks of its returns against the class targets (r4-core);
//! 4. back-propagate `∂L/∂G · γ^t` through the network, sum the threads'
//!    gradients in a fixed order, take an Adam step.
//!
//! The same seed, data, settings and thread count give the same model, bit
//! for bit.

pub mod adam;
mod choice;
mod compare;
mod config;
mod engine;
mod ensemble;
mod error;
mod export;
mod halving;
mod inputs;
mod member;
pub mod net;
mod report;
mod search;
mod split;
mod validation;
mod workers;

pub use choice::{Choice, Scored, score_line};
pub(crate) use choice::{output_candidates, with_output};
pub use compare::paired_margin;
pub(crate) use compare::{OutputScores, best_pair};
pub(crate) use config::check;
pub use config::{
    ConfigError, Loss, MAX_GROUP, MAX_THREADS, SINKHORN_EPS, SINKHORN_ZSCORE_EPS, TrainConfig,
    WithinClass, default_eps, member_seed,
};
pub use engine::StepEngine;
pub use ensemble::{check_training, train, train_with_stop};
pub use error::{SearchError, TrainError};
pub use export::{EvalPoint, Trained};
pub(crate) use export::{SpecInputs, model_spec, unit_std_scale};
pub use inputs::{inputs, normalization, predict_returns, step_inputs};
pub(crate) use member::MemberState;
pub use member::Progress;
pub use report::{Finished, finish, report_json};
pub use search::{
    DEFAULT_BUDGET, DEFAULT_KEEP, DEFAULT_L2_GRID, DEFAULT_L2_MEMBERS, DEFAULT_L2_SPLITS,
    DEFAULT_MARGIN, OUTPUT_CHOICES, Search, valid_outputs,
};
pub use split::{bootstrap, stratified_split};
pub(crate) use validation::ensemble_returns;
#[cfg(feature = "studio")]
pub(crate) use validation::holds_two_classes;
pub use validation::{
    Knob, VALIDATION_FRAC, best_of, choice_json, search_cfg, valid_l2_grid, valid_search_members,
    validation_scores,
};
