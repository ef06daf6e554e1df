//! Online feedback: learn from ratings gathered while a policy trains.
//!
//! ```text
//! policy ─> episodes ─> OnlineLearner::select_queries ─> teacher rates ─> OnlineLearner::add
//!    ^                                                                          │
//!    └──── relabel(replay buffer) <── OnlineLearner::train(steps) <─────────────┘
//!                     (FeedbackSchedule says when and how many to ask)
//! ```
//!
//! * **Incremental.** Rated (sub-)trajectories are added at any time. Only
//!   the classes rated so far take part, re-indexed in order: with ratings
//!   `{0, 2}` only, class 2 is the second of two. Network weights and the
//!   Adam state carry over between `train` calls. Input normalisation is
//!   computed from the labels at the first `train` call and then frozen, so
//!   the function a member computes never changes under it.
//! * **Query selection** ([`QueryStrategy::Stratified`], the R4 paper's). It
//!   looks at the most recent episodes (default 50) and sorts them by
//!   predicted return. About a third of the queries come from the
//!   lowest-predicted 30% and the rest from the top 70%. Within an episode it
//!   takes the highest-predicted window with probability 0.5 and a uniform
//!   window otherwise (length a parameter, default 50).
//!   [`QueryStrategy::Disagreement`] ranks candidate windows by the std of
//!   the ensemble members' returns instead.
//! * **Schedule** ([`FeedbackSchedule`]). It asks for labels at step 0, then
//!   after each gap of a list (the last gap repeats), until a total budget is
//!   spent.
//!
//! ```
//! use r4_train::online::{Episode, FeedbackSchedule, OnlineConfig, OnlineLearner};
//! use r4_train::train::TrainConfig;
//!
//! let cfg = OnlineConfig {
//!     train: TrainConfig { hidden: vec![8], ensemble: 2, batch: 4, ..TrainConfig::default() },
//!     segment_len: 5,
//!     ..OnlineConfig::default()
//! };
//! let mut learner = OnlineLearner::new(1, 1, cfg).unwrap();
//! let mut schedule = FeedbackSchedule::new(vec![10, 20], 4, 12).unwrap();
//! // Episodes of 10 steps whose reward is the observation.
//! let episodes: Vec<(Vec<f32>, Vec<f32>)> = (0..6)
//!     .map(|e| ((0..10).map(|t| (e * t) as f32 / 50.0).collect(), vec![0.0; 10]))
//!     .collect();
//! for step in 0..40 {
//!     let n = schedule.due(step);
//!     if n == 0 { continue; }
//!     let eps: Vec<Episode> = episodes.iter().map(|(o, a)| Episode { obs: o, act: a }).collect();
//!     for q in learner.select_queries(&eps, n) {
//!         let (o, a) = &episodes[q.episode];
//!         let seg = &o[q.start..q.start + q.len];
//!         let rating = if seg.iter().sum::<f32>() > 0.5 { 1 } else { 0 };
//!         learner.add(seg, &a[q.start..q.start + q.len], rating).unwrap();
//!     }
//!     learner.train(20).unwrap();
//! }
//! assert_eq!(learner.labels(), 12);
//! let mut rewards = vec![0.0; 10];
//! learner.relabel(&episodes[0].0, &episodes[0].1, &mut rewards).unwrap();
//! ```

mod config;
mod error;
mod learner;
mod queries;
mod schedule;

pub use config::{OnlineConfig, QueryStrategy};
pub use error::{OnlineError, SegmentError};
pub use learner::OnlineLearner;
pub use queries::{Episode, Query};
pub use schedule::FeedbackSchedule;
