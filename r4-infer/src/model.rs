//! A loaded, runtime-shaped model over borrowed floats: rewards, ensemble
//! statistics and returns, with stack scratch only.

use r4_core::MlpShape;
use r4_core::mlp::MlpView;

use crate::error::InferError;
use crate::spec::ModelSpec;

/// A validated model over `floats` (mean, inverse std, member parameters).
///
/// Every method is allocation-free, lock-free and uses bounded stack scratch;
/// `Model` is `Copy + Send + Sync`, so one model can serve many threads.
#[derive(Debug, Clone, Copy)]
pub struct Model<'s> {
    spec: ModelSpec,
    shape: MlpShape,
    params_per_member: usize,
    floats: &'s [f32],
}

fn check_input(what: &'static str, expected: usize, x: &[f32]) -> Result<(), InferError> {
    if x.len() != expected {
        return Err(InferError::InputLength {
            what,
            expected,
            found: x.len(),
        });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(InferError::NonFiniteInput { what, index }),
        None => Ok(()),
    }
}

impl<'s> Model<'s> {
    /// `floats` must already be validated against `spec` (decode does this).
    pub(crate) fn from_validated(spec: ModelSpec, shape: MlpShape, floats: &'s [f32]) -> Self {
        Self {
            spec,
            shape,
            params_per_member: shape.param_count(),
            floats,
        }
    }

    /// The spec.
    pub const fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The network shape.
    pub const fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// Observation size.
    pub const fn obs_dim(&self) -> usize {
        self.spec.obs_dim as usize
    }

    /// Action size the calls expect (0 when actions are not inputs).
    pub const fn act_dim(&self) -> usize {
        if self.spec.uses_action {
            self.spec.act_dim as usize
        } else {
            0
        }
    }

    /// Ensemble members.
    pub const fn members(&self) -> usize {
        self.spec.members as usize
    }

    /// Per-input mean and inverse standard deviation.
    pub fn normalization(&self) -> (&'s [f32], &'s [f32]) {
        let d = self.shape.inputs();
        (&self.floats[..d], &self.floats[d..2 * d])
    }

    /// The flat parameters of member `k`.
    pub fn member_params(&self, k: usize) -> Result<&'s [f32], InferError> {
        if k >= self.members() {
            return Err(InferError::NoSuchMember {
                member: k,
                members: self.members(),
            });
        }
        let start = 2 * self.shape.inputs() + k * self.params_per_member;
        Ok(&self.floats[start..start + self.params_per_member])
    }

    /// Member `k` as an r4-core network (output scale included, shift not).
    #[inline(always)]
    pub fn member(&self, k: usize) -> Result<MlpView<'s>, InferError> {
        let (mean, inv_std) = self.normalization();
        Ok(MlpView::with_lengths_checked(
            self.shape,
            self.member_params(k)?,
            mean,
            inv_std,
            self.spec.output_scale,
        )?)
    }

    /// Checks (obs, act) and calls `f` with two scratch buffers as wide as
    /// the widest layer. The buffers live in a frame of their own, sized to
    /// the model (so the stack a call takes follows the model's width, at
    /// most two buffers of `MAX_WIDTH` floats).
    #[inline(always)]
    fn with_scratch<R>(
        &self,
        obs: &[f32],
        act: &[f32],
        f: impl FnOnce(&mut [f32], &mut [f32]) -> Result<R, InferError>,
    ) -> Result<R, InferError> {
        check_input("observation", self.obs_dim(), obs)?;
        check_input("action", self.act_dim(), act)?;
        r4_core::mlp::with_scratch(self.shape.widest(), f)
    }

    #[inline(always)]
    fn finish(&self, raw_mean: f32) -> Result<f32, InferError> {
        let r = raw_mean + self.spec.output_shift;
        if r.is_finite() {
            Ok(r)
        } else {
            Err(InferError::NonFiniteInput {
                what: "reward (overflow)",
                index: 0,
            })
        }
    }

    /// Reward of member `k` for one (s, a), shift included.
    pub fn member_reward(&self, k: usize, obs: &[f32], act: &[f32]) -> Result<f32, InferError> {
        let net = self.member(k)?;
        self.with_scratch(obs, act, |a, b| {
            self.finish(net.forward_parts(obs, act, a, b)?)
        })
    }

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
    /// `r4_infer::dispatch`), with the same bits as every other build.
    /// (Built without `std`: the portable build; with it, this method is
    /// the dispatching one of `r4_infer::dispatch`.)
    #[cfg(not(feature = "std"))]
    #[inline]
    pub fn reward(&self, obs: &[f32], act: &[f32]) -> Result<f32, InferError> {
        self.reward_portable::<32>(obs, act)
    }

    /// [`Self::reward`] in the build the caller is compiled for, with `C`
    /// outputs per register block (the bits do not depend on `C`).
    #[cfg(not(feature = "std"))]
    #[inline(always)]
    pub(crate) fn reward_portable<const C: usize>(
        &self,
        obs: &[f32],
        act: &[f32],
    ) -> Result<f32, InferError> {
        self.with_scratch(obs, act, |a, b| self.reward_in::<C>(obs, act, a, b))
    }

    /// [`Self::reward`] in caller scratch `a`, `b` (each at least
    /// [`MlpShape::widest`] floats).
    #[inline(always)]
    pub(crate) fn reward_in<const C: usize>(
        &self,
        obs: &[f32],
        act: &[f32],
        a: &mut [f32],
        b: &mut [f32],
    ) -> Result<f32, InferError> {
        check_input("observation", self.obs_dim(), obs)?;
        check_input("action", self.act_dim(), act)?;
        let mut sum = 0.0f32;
        let mut out = [0.0f32; 1];
        for k in 0..self.members() {
            self.member(k)?
                .forward_rows::<1, C>(obs, act, a, b, &mut out)?;
            sum += out[0];
        }
        self.finish(if self.members() == 1 {
            sum
        } else {
            sum / self.members() as f32
        })
    }

    /// Ensemble mean and population standard deviation of the members'
    /// rewards (the std is the epistemic uncertainty; 0 for one member).
    pub fn reward_ensemble(&self, obs: &[f32], act: &[f32]) -> Result<(f32, f32), InferError> {
        self.with_scratch(obs, act, |a, b| {
            let k = self.members();
            let mut vals = [0.0f32; crate::spec::MAX_MEMBERS as usize];
            let mut sum = 0.0f32;
            for (m, v) in vals[..k].iter_mut().enumerate() {
                *v = self.member(m)?.forward_parts(obs, act, a, b)?;
                sum += *v;
            }
            let mean = if k == 1 { sum } else { sum / k as f32 };
            let var = vals[..k]
                .iter()
                .map(|v| (v - mean) * (v - mean))
                .sum::<f32>()
                / k as f32;
            Ok((self.finish(mean)?, libm::sqrtf(var)))
        })
    }

    /// Writes each member's reward into `out` (length [`Self::members`]).
    pub fn member_rewards(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        if out.len() != self.members() {
            return Err(InferError::InputLength {
                what: "member output",
                expected: self.members(),
                found: out.len(),
            });
        }
        self.with_scratch(obs, act, |a, b| {
            for (k, o) in out.iter_mut().enumerate() {
                *o = self.finish(self.member(k)?.forward_parts(obs, act, a, b)?)?;
            }
            Ok(())
        })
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
    #[cfg(not(feature = "std"))]
    #[inline]
    pub fn reward_batch(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        self.reward_batch_portable::<2, 16>(obs, act, out)
    }

    /// [`Self::reward_batch`] in the caller's build: blocks of up to `R`
    /// rows (fewer for wide layers, so the scratch stays within two buffers
    /// of `MAX_WIDTH` floats), `C` outputs per register block.
    #[cfg(not(feature = "std"))]
    #[inline(always)]
    pub(crate) fn reward_batch_portable<const R: usize, const C: usize>(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        let need = R * self.shape.widest();
        r4_core::mlp::with_scratch(need.min(r4_core::mlp::MAX_WIDTH), |a, b| {
            self.reward_batch_in::<r4_core::mlp::Exact, R, C>(obs, act, out, a, b)
        })
    }

    /// [`Self::reward_batch`] in caller scratch `a`, `b` (each at least
    /// [`MlpShape::widest`] floats): blocks of up to `R` rows (4 or 2, as
    /// many as the scratch holds), `C` outputs per register block.
    #[inline(always)]
    pub(crate) fn reward_batch_in<M: r4_core::mlp::MulAdd, const R: usize, const C: usize>(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
        a: &mut [f32],
        b: &mut [f32],
    ) -> Result<(), InferError> {
        let rows = out.len();
        let (od, ad) = (self.obs_dim(), self.act_dim());
        let check = |what, per: usize, x: &[f32]| -> Result<(), InferError> {
            match per.checked_mul(rows) {
                Some(n) if n == x.len() => {}
                _ => {
                    return Err(InferError::InputLength {
                        what,
                        expected: per.saturating_mul(rows),
                        found: x.len(),
                    });
                }
            }
            match x.iter().position(|v| !v.is_finite()) {
                Some(index) => Err(InferError::NonFiniteInput { what, index }),
                None => Ok(()),
            }
        };
        check("batch observations", od, obs)?;
        check("batch actions", ad, act)?;
        let widest = self.shape.widest();
        let room = a.len().min(b.len());
        let block = if R >= 4 && 4 * widest <= room {
            4
        } else if R >= 2 && 2 * widest <= room {
            2
        } else {
            1
        };
        let mut r = 0;
        while r < rows {
            let n = if block == 4 && r + 4 <= rows {
                4
            } else if block >= 2 && r + 2 <= rows {
                2
            } else {
                1
            };
            let (so, sa) = (&obs[r * od..(r + n) * od], &act[r * ad..(r + n) * ad]);
            let o = &mut out[r..r + n];
            match n {
                4 => self.rows_into::<M, 4, C>(so, sa, a, b, o)?,
                2 => self.rows_into::<M, 2, C>(so, sa, a, b, o)?,
                _ => self.rows_into::<M, 1, C>(so, sa, a, b, o)?,
            }
            r += n;
        }
        Ok(())
    }

    /// `N` rows: every member in order, summed per row, then the mean.
    #[inline(always)]
    fn rows_into<M: r4_core::mlp::MulAdd, const N: usize, const C: usize>(
        &self,
        obs: &[f32],
        act: &[f32],
        a: &mut [f32],
        b: &mut [f32],
        out: &mut [f32],
    ) -> Result<(), InferError> {
        let k = self.members();
        let mut sum = [0.0f32; N];
        let mut one = [0.0f32; N];
        for m in 0..k {
            self.member(m)?
                .forward_rows_with::<M, N, C>(obs, act, a, b, &mut one)?;
            for (s, v) in sum.iter_mut().zip(&one) {
                *s += v;
            }
        }
        for (o, s) in out.iter_mut().zip(sum) {
            *o = self.finish(if k == 1 { s } else { s / k as f32 })?;
        }
        Ok(())
    }

    /// Predicted return `Σ_t γ^t r(s_t, a_t)` of a trajectory of `len` steps
    /// given row-major `obs` (`len × obs_dim`) and `act` (`len × act_dim`,
    /// empty for state-only models), accumulated in `f64` with the model's γ.
    pub fn trajectory_return(
        &self,
        obs: &[f32],
        act: &[f32],
        len: usize,
    ) -> Result<f64, InferError> {
        let (od, ad) = (self.obs_dim(), self.act_dim());
        let check = |what, per: usize, x: &[f32]| match per.checked_mul(len) {
            Some(n) if n == x.len() => Ok(()),
            _ => Err(InferError::InputLength {
                what,
                expected: per.saturating_mul(len),
                found: x.len(),
            }),
        };
        check("trajectory observations", od, obs)?;
        check("trajectory actions", ad, act)?;
        let gamma = self.spec.gamma;
        let mut g = 0.0f64;
        for t in (0..len).rev() {
            let r = self.reward(&obs[t * od..(t + 1) * od], &act[t * ad..(t + 1) * ad])?;
            g = r as f64 + gamma * g;
        }
        Ok(g)
    }
}
