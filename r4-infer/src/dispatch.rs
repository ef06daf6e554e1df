//! Run-time choice of the vector unit (feature `std`): the reward paths are
//! compiled once per instruction set, and [`Isa::best`] (detected once per
//! process, then one relaxed atomic load) picks the widest this CPU has.
//!
//! Every build computes the same bits: the kernels sum each output in a
//! fixed order, and Rust never contracts `a * b + c` into a fused
//! multiply-add, so AVX2 and AVX-512 only change how many lanes and rows are
//! in flight (tests check every build against the portable one). Without
//! `std` the portable build runs, vectorised for whatever features the
//! target enables at compile time.
//!
//! This module holds the crate's only `unsafe`: the calls into the
//! `#[target_feature]` builds, each made after checking that the CPU has
//! the feature.
#![allow(unsafe_code)]

use core::sync::atomic::{AtomicU8, Ordering};

use crate::error::InferError;
use crate::model::Model;

/// A build of the reward kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64, NEON on aarch64).
    Baseline,
    /// AVX2 (x86-64).
    Avx2,
    /// AVX-512F (x86-64).
    Avx512,
}

/// Every build, narrowest first.
pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

static BEST: AtomicU8 = AtomicU8::new(0);

impl Isa {
    /// Whether this CPU can run the build.
    ///
    /// ```
    /// use r4_infer::dispatch::Isa;
    /// assert!(Isa::Baseline.available());
    /// assert!(Isa::best().available());
    /// ```
    pub fn available(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest build this CPU runs (detected on the first call).
    #[inline]
    pub fn best() -> Self {
        match BEST.load(Ordering::Relaxed) {
            1 => Self::Baseline,
            2 => Self::Avx2,
            3 => Self::Avx512,
            _ => {
                let best = [Self::Avx512, Self::Avx2]
                    .into_iter()
                    .find(|i| i.available())
                    .unwrap_or(Self::Baseline);
                BEST.store(best as u8 + 1, Ordering::Relaxed);
                best
            }
        }
    }
}

// Each build is a `#[target_feature]` function per scratch size `W` (the
// scratch lives in its frame, so the stack a call takes follows the model's
// width, as in the portable path), with its register blocking: `C` outputs
// per block, `R` rows per block (the result never depends on them; chosen
// with `examples/kernel_timing.rs`).

/// The scratch size `W` for `need` floats: the next power of two from 64, at
/// most `MAX_WIDTH`.
macro_rules! sized {
    ($need:expr, $f:ident, $($arg:expr),*) => {{
        match $need {
            0..=64 => $f::<64>($($arg),*),
            65..=128 => $f::<128>($($arg),*),
            129..=256 => $f::<256>($($arg),*),
            257..=512 => $f::<512>($($arg),*),
            _ => $f::<{ r4_core::mlp::MAX_WIDTH }>($($arg),*),
        }
    }};
}

/// One `#[target_feature]` batch build: multiply-add `$madd`, `$rows` rows ×
/// `$c` outputs per register block.
macro_rules! batch_build {
    ($batch:ident, $feature:literal, $madd:ty, $rows:literal, $c:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline(never)]
        fn $batch<const W: usize>(
            m: &Model<'_>,
            obs: &[f32],
            act: &[f32],
            out: &mut [f32],
        ) -> Result<(), InferError> {
            let (mut a, mut b) = ([0.0f32; W], [0.0f32; W]);
            m.reward_batch_in::<$madd, $rows, $c>(obs, act, out, &mut a, &mut b)
        }
    };
}

/// The single-reward and exact batch builds for one instruction set.
macro_rules! builds {
    ($reward:ident, $batch:ident, $feature:literal, $c1:literal, $rows:literal, $c:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        #[inline(never)]
        fn $reward<const W: usize>(
            m: &Model<'_>,
            obs: &[f32],
            act: &[f32],
        ) -> Result<f32, InferError> {
            let (mut a, mut b) = ([0.0f32; W], [0.0f32; W]);
            m.reward_in::<$c1>(obs, act, &mut a, &mut b)
        }

        batch_build!($batch, $feature, r4_core::mlp::Exact, $rows, $c);
    };
}

builds!(reward_avx2, batch_avx2, "avx2", 96, 4, 16);
builds!(reward_avx512, batch_avx512, "avx512f", 96, 4, 48);

#[inline(never)]
fn reward_baseline<const W: usize>(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
) -> Result<f32, InferError> {
    let (mut a, mut b) = ([0.0f32; W], [0.0f32; W]);
    m.reward_in::<32>(obs, act, &mut a, &mut b)
}

#[inline(never)]
fn batch_baseline<const W: usize>(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    let (mut a, mut b) = ([0.0f32; W], [0.0f32; W]);
    m.reward_batch_in::<r4_core::mlp::Exact, 2, 16>(obs, act, out, &mut a, &mut b)
}

/// Whether `isa` may run: it is the detected best (the common case, one
/// atomic load), or the CPU reports it.
#[inline]
fn runs(isa: Isa) -> bool {
    isa == Isa::best() || isa.available()
}

/// [`Model::reward`] with the given build (the baseline where this CPU
/// cannot run it).
#[inline]
pub fn reward(isa: Isa, m: &Model<'_>, obs: &[f32], act: &[f32]) -> Result<f32, InferError> {
    #[cfg(target_arch = "x86_64")]
    if isa != Isa::Baseline && runs(isa) {
        let w = m.shape().widest();
        return match isa {
            // SAFETY: the CPU supports AVX-512F (`runs`).
            Isa::Avx512 => unsafe { sized!(w, reward_avx512, m, obs, act) },
            // SAFETY: the CPU supports AVX2 (`runs`).
            _ => unsafe { sized!(w, reward_avx2, m, obs, act) },
        };
    }
    let _ = isa;
    sized!(m.shape().widest(), reward_baseline, m, obs, act)
}

/// [`Model::reward_batch`] with the given build (the baseline where this
/// CPU cannot run it).
#[inline]
pub fn reward_batch(
    isa: Isa,
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    if isa != Isa::Baseline && runs(isa) {
        // Room for 4 rows of the widest layer where that fits.
        let w = 4 * m.shape().widest();
        return match isa {
            // SAFETY: the CPU supports AVX-512F (`runs`).
            Isa::Avx512 => unsafe { sized!(w, batch_avx512, m, obs, act, out) },
            // SAFETY: the CPU supports AVX2 (`runs`).
            _ => unsafe { sized!(w, batch_avx2, m, obs, act, out) },
        };
    }
    let _ = isa;
    sized!(2 * m.shape().widest(), batch_baseline, m, obs, act, out)
}

/// `acc + x * w` in one rounding (`f32::mul_add`: one instruction in the
/// FMA builds below).
struct Fused;

impl r4_core::mlp::MulAdd for Fused {
    #[inline(always)]
    fn mul_add(acc: f32, x: f32, w: f32) -> f32 {
        x.mul_add(w, acc)
    }
}

// AVX2 with FMA: 2 rows x 24 outputs (6 chains of fused multiply-adds);
// on Zen 3, 4 x 8 ran 1M rows of 12-100-100-1 in 0.57 s, 4 x 12 in 0.49 s
// and 2 x 24 in 0.45-0.47 s, while 2 x 32, 2 x 48 and 4 x 16 fall off a
// code-generation cliff (5-7 s: the accumulators leave the registers).
batch_build!(fast_avx512, "avx512f,fma", Fused, 2, 96);
batch_build!(fast_avx2, "avx2,fma", Fused, 2, 24);

/// Whether the fused path has a build for this CPU.
pub fn fast_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
            && (Isa::Avx512.available() || Isa::Avx2.available())
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`Model::reward_batch_fast`]: the fused multiply-add build for this CPU,
/// or the exact path where there is none.
pub fn reward_batch_fast(
    m: &Model<'_>,
    obs: &[f32],
    act: &[f32],
    out: &mut [f32],
) -> Result<(), InferError> {
    #[cfg(target_arch = "x86_64")]
    if fast_available() {
        let w = 4 * m.shape().widest();
        return if Isa::Avx512.available() {
            // SAFETY: the CPU supports AVX-512F and FMA (checked above).
            unsafe { sized!(w, fast_avx512, m, obs, act, out) }
        } else {
            // SAFETY: the CPU supports AVX2 and FMA (checked above).
            unsafe { sized!(w, fast_avx2, m, obs, act, out) }
        };
    }
    reward_batch(Isa::best(), m, obs, act, out)
}

/// The model's dispatching entry points (with `std`): each runs the build
/// for the widest vector unit the CPU has, with the bits of every other
/// build.
impl Model<'_> {
    /// The reward for one (s, a): the ensemble mean (summed over members in
    /// order, in `f32`, divided by the count) plus the output shift. With one
    /// member it is that member's output, bit for bit.
    ///
    /// Errors on wrong lengths and NaN/∞ inputs (and on an overflowing result);
    /// `act` must be empty for a state-only model.
    ///
    /// ```
    /// let bytes = include_bytes!("../tests/data/golden.r4");
    /// let mut storage = [0.0f32; 64];
    /// let model = r4_infer::decode(bytes).unwrap().load_into(&mut storage).unwrap();
    /// let r = model.reward(&[0.1, 0.2], &[0.3]).unwrap();
    /// assert!(r.is_finite());
    /// assert!(model.reward(&[0.1], &[0.3]).is_err());          // wrong length
    /// assert!(model.reward(&[f32::NAN, 0.2], &[0.3]).is_err()); // NaN input
    /// ```
    ///
    /// With the `std` feature the call runs the build for the widest vector
    /// unit the CPU has (AVX-512 or AVX2, detected once; see
    /// [`crate::dispatch`]), with the same bits as every other build.
    #[inline]
    pub fn reward(&self, obs: &[f32], act: &[f32]) -> Result<f32, InferError> {
        reward(Isa::best(), self, obs, act)
    }

    /// Rewards of `out.len()` rows of row-major `obs` (`rows × obs_dim`) and
    /// `act` (`rows × act_dim`): the same bits as [`Self::reward`] row by row.
    /// All inputs are checked before anything is written; only an overflowing
    /// reward can stop it part-way.
    ///
    /// Rows go through the network in blocks (four rows at a time for
    /// layers up to 256 wide), so each weight loaded serves every row of the
    /// block. With the `std` feature the widest vector unit is used, as for
    /// [`Self::reward`].
    #[inline]
    pub fn reward_batch(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        reward_batch(Isa::best(), self, obs, act, out)
    }

    /// Like [`Self::reward_batch`], on the host's fastest arithmetic: fused
    /// multiply-adds where the CPU has them (AVX-512 or AVX2 with FMA), so
    /// results differ from the exact path in the last bits (the largest
    /// deviation measured on realistic inputs is documented in the README
    /// and checked by a test: within 1e-5 of max(1, |reward|)). For
    /// host-side relabelling where bit-identity with the device does not
    /// matter; without FMA it is the exact path.
    pub fn reward_batch_fast(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        reward_batch_fast(self, obs, act, out)
    }
}
