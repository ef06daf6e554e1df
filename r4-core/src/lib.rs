//! # r4-core
//!
//! The heap-free numerical core of r4: everything needed to *evaluate* and to
//! *differentiate* an R4 reward model, with no allocation, no panics on any
//! input and no dependency on `std` (transcendental functions come from
//! [`libm`], so a host and a microcontroller compute the same bits).
//!
//! ## Data flow
//!
//! ```text
//!  (s_t, a_t) ──> Mlp::forward ──> f(s_t, a_t)            per-step reward (f32)
//!                   │  Mlp::backward  ∂f/∂θ  (the reference r4-train's batched backward is tested against)
//!                   v
//!  f(s_0..s_{L-1}) ──> returns::discounted_return ──> G(T) (f64)
//!                                        │ ∂G/∂f_t = γ^t
//!                                        v
//!  G(T_0..T_{n-1}) ──> [zscore] ──> SoftRanker::ranks ──> R ∈ [0, n-1]^n
//!                                        │ SoftRanker::vjp
//!                                        v
//!  R, classes c ──> loss::rmse ──> (1/n) Σ (R_i - c_i)^2  and ∂/∂G
//! ```
//!
//! * [`mlp`]: a fixed-size multilayer perceptron (`Mlp<I, H, L, P>`, const
//!   generics) with input normalisation and output scale folded in, forward for
//!   one sample, backward into a flat gradient (the reference gradient that
//!   r4-train's batched faer backward pass is tested against); plus the same forward over a
//!   runtime shape ([`mlp::MlpShape`]) for models whose size is only known when
//!   a file arrives.
//! * [`softrank`]: differentiable soft ranks, 0-based: the permutahedron
//!   projection solved by pool-adjacent-violators ([`softrank::Pav`], L2 or KL
//!   regularisation, as google-research fast-soft-sort) and entropic optimal
//!   transport ([`softrank::Sinkhorn`], as ott-jax `soft_sort.ranks`), each with
//!   an exact vector-Jacobian product.
//! * [`standardize`]: z-scoring of a vector and its vector-Jacobian product.
//! * [`loss`]: the ranking mean squared error of one group and its gradient.
//! * [`returns`]: discounted returns and their gradient.
//!
//! ## Numerics
//!
//! Model weights and inference are `f32`. Soft ranks, losses and returns are
//! `f64`: they are host-side training quantities where long sums accumulate.
//!
//! ## Example: one rMSE evaluation
//!
//! ```
//! use r4_core::softrank::{Pav, Regularization};
//! use r4_core::loss::rmse;
//!
//! // Predicted returns of one group: one trajectory per class 0..4.
//! let returns = [0.3, -1.2, 2.5, 0.9];
//! let classes = [0.0, 1.0, 2.0, 3.0];
//! let mut ranker = Pav::<4>::new(1.0, Regularization::L2).unwrap();
//! let mut scratch = [0.0; 12];
//! let mut grad = [0.0; 4];
//! let loss = rmse(&mut ranker, &returns, &classes, false, &mut scratch, &mut grad).unwrap();
//! assert!(loss > 0.0);
//! // Gradient descent on `returns` along -grad lowers the loss.
//! ```
#![no_std]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod error;
mod limits;
pub mod loss;
pub mod mlp;
pub mod returns;
pub mod softrank;
pub mod standardize;

pub use error::{MlpError, SoftRankError};
pub use mlp::{Activations, Mlp, MlpShape, param_count};
pub use softrank::{Pav, Regularization, Sinkhorn, SinkhornConfig, SoftRanker};
