//! A runtime-shaped MLP over borrowed slices.

use super::MlpShape;
use super::kernels::{Exact, MulAdd, normalize, walk, walk_rows, with_scratch};
use crate::error::MlpError;

/// A runtime-shaped MLP over borrowed slices (no copy, no allocation).
///
/// ```
/// use r4_core::mlp::{MlpShape, MlpView};
/// let shape = MlpShape::new(2, &[]).unwrap();            // linear reward
/// let params = [0.5, -1.0, 0.25];                          // w = (0.5, -1), b = 0.25
/// let view = MlpView::new(shape, &params, &[0.0, 0.0], &[1.0, 1.0], 1.0).unwrap();
/// assert_eq!(view.forward(&[2.0, 1.0]).unwrap(), 0.25);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct MlpView<'a> {
    pub(super) shape: MlpShape,
    pub(super) params: &'a [f32],
    pub(super) mean: &'a [f32],
    pub(super) inv_std: &'a [f32],
    pub(super) output_scale: f32,
}

fn check_finite(what: &'static str, v: &[f32]) -> Result<(), MlpError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(MlpError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), MlpError> {
    if expected == found {
        Ok(())
    } else {
        Err(MlpError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

impl<'a> MlpView<'a> {
    /// Checks every length against `shape` and that every value is finite:
    /// O(parameters). Use [`Self::with_lengths_checked`] on a hot path over
    /// parameters already validated.
    pub fn new(
        shape: MlpShape,
        params: &'a [f32],
        mean: &'a [f32],
        inv_std: &'a [f32],
        output_scale: f32,
    ) -> Result<Self, MlpError> {
        let v = Self::with_lengths_checked(shape, params, mean, inv_std, output_scale)?;
        v.check_finite()?;
        Ok(v)
    }

    /// Checks lengths only (O(1)); non-finite values then propagate to the
    /// output instead of being reported. [`Self::check_finite`] does the rest.
    pub fn with_lengths_checked(
        shape: MlpShape,
        params: &'a [f32],
        mean: &'a [f32],
        inv_std: &'a [f32],
        output_scale: f32,
    ) -> Result<Self, MlpError> {
        check_len("parameters", shape.param_count(), params.len())?;
        check_len("input mean", shape.inputs(), mean.len())?;
        check_len("input inverse std", shape.inputs(), inv_std.len())?;
        Ok(Self {
            shape,
            params,
            mean,
            inv_std,
            output_scale,
        })
    }

    /// Errors on the first NaN or infinite parameter, normalisation value or
    /// output scale.
    pub fn check_finite(&self) -> Result<(), MlpError> {
        check_finite("parameters", self.params)?;
        check_finite("input mean", self.mean)?;
        check_finite("input inverse std", self.inv_std)?;
        check_finite("output scale", &[self.output_scale])
    }

    /// The shape.
    pub const fn shape(&self) -> &MlpShape {
        &self.shape
    }

    /// The flat parameters.
    pub const fn params(&self) -> &'a [f32] {
        self.params
    }

    /// The output scale.
    pub const fn output_scale(&self) -> f32 {
        self.output_scale
    }

    /// Evaluates the model on one input; `Err` only when `x` has the wrong length.
    ///
    /// Scratch lives on the stack, sized to the widest layer (two buffers of
    /// at most [`MAX_WIDTH`](super::MAX_WIDTH) `f32`, in a frame of their own: see
    /// [`with_scratch`](super::with_scratch)).
    #[inline(always)]
    pub fn forward(&self, x: &[f32]) -> Result<f32, MlpError> {
        check_len("input", self.shape.inputs(), x.len())?;
        with_scratch(self.shape.widest(), |a, b| self.forward_parts(x, &[], a, b))
    }

    /// `R` rows at once, each split like [`Self::forward_parts`]: `head` holds
    /// `R` rows of its width and `tail` `R` rows of the rest of the input;
    /// `a` and `b` at least `R ×` [`MlpShape::widest`] floats each. `out[r]`
    /// receives row `r`'s output with the bits of `forward_parts` on that
    /// row: every weight loaded serves all `R` rows, and each output sums in
    /// the same order. `C` is the number of outputs kept in registers per
    /// row (a tuning choice that never changes the result).
    ///
    /// ```
    /// use r4_core::mlp::{MlpShape, MlpView};
    /// let shape = MlpShape::new(3, &[5])?;
    /// let params: Vec<f32> = (0..shape.param_count()).map(|i| (i as f32 * 0.37).sin()).collect();
    /// let (mean, inv_std) = ([0.0; 3], [1.0; 3]);
    /// let net = MlpView::new(shape, &params, &mean, &inv_std, 1.0)?;
    /// let rows = [0.1f32, 0.2, 0.3, -1.0, 0.5, 2.0];
    /// let (mut a, mut b) = ([0.0f32; 10], [0.0f32; 10]);
    /// let mut out = [0.0f32; 2];
    /// net.forward_rows::<2, 8>(&rows, &[], &mut a, &mut b, &mut out)?;
    /// assert_eq!(out[1].to_bits(), net.forward(&rows[3..])?.to_bits());
    /// # Ok::<(), r4_core::MlpError>(())
    /// ```
    #[inline(always)]
    pub fn forward_rows<const R: usize, const C: usize>(
        &self,
        head: &[f32],
        tail: &[f32],
        a: &mut [f32],
        b: &mut [f32],
        out: &mut [f32; R],
    ) -> Result<(), MlpError> {
        self.forward_rows_with::<Exact, R, C>(head, tail, a, b, out)
    }

    /// [`Self::forward_rows`] with the multiply-add `M` of every layer and
    /// the output: [`Exact`] is `forward_rows`; a fused multiply-add gives a
    /// faster host-side path whose results differ in the last bits.
    #[inline(always)]
    pub fn forward_rows_with<M: MulAdd, const R: usize, const C: usize>(
        &self,
        head: &[f32],
        tail: &[f32],
        a: &mut [f32],
        b: &mut [f32],
        out: &mut [f32; R],
    ) -> Result<(), MlpError> {
        let n_in = self.shape.inputs();
        check_len("input", R * n_in, head.len() + tail.len())?;
        if head.len() % R.max(1) != 0 {
            return Err(MlpError::LengthMismatch {
                what: "input rows",
                expected: R * (head.len() / R.max(1)),
                found: head.len(),
            });
        }
        let (nh, nt) = (head.len() / R.max(1), tail.len() / R.max(1));
        let need = R * self.shape.widest();
        check_len("scratch", need, a.len().min(b.len()).min(need))?;
        let stride = self.shape.widest();
        for r in 0..R {
            let row = &mut b[r * stride..r * stride + n_in];
            normalize(
                &head[r * nh..(r + 1) * nh],
                &self.mean[..nh],
                &self.inv_std[..nh],
                &mut row[..nh],
            );
            normalize(
                &tail[r * nt..(r + 1) * nt],
                &self.mean[nh..],
                &self.inv_std[nh..],
                &mut row[nh..],
            );
        }
        walk_rows::<M, R, C>(
            &self.shape,
            self.params,
            a,
            b,
            stride,
            self.output_scale,
            out,
        );
        Ok(())
    }

    /// Evaluates the model on the input `[head, tail]` (say observation and
    /// action) without building it, with caller scratch `a` and `b` (each at
    /// least [`MlpShape::widest`] long; their contents do not matter and
    /// need no clearing). The same bits as [`Self::forward`] on the
    /// concatenation. For loops over many inputs: the scratch is set up once.
    ///
    /// ```
    /// use r4_core::mlp::{MlpShape, MlpView};
    /// let shape = MlpShape::new(3, &[4]).unwrap();
    /// let params: Vec<f32> = (0..shape.param_count()).map(|i| i as f32 * 0.01).collect();
    /// let view = MlpView::new(shape, &params, &[0.0; 3], &[1.0; 3], 1.0).unwrap();
    /// let (mut a, mut b) = ([0.0f32; 4], [0.0f32; 4]);
    /// let y = view.forward_parts(&[1.0, 2.0], &[3.0], &mut a, &mut b).unwrap();
    /// assert_eq!(y.to_bits(), view.forward(&[1.0, 2.0, 3.0]).unwrap().to_bits());
    /// ```
    #[inline(always)]
    pub fn forward_parts(
        &self,
        head: &[f32],
        tail: &[f32],
        a: &mut [f32],
        b: &mut [f32],
    ) -> Result<f32, MlpError> {
        let n_in = self.shape.inputs();
        check_len("input", n_in, head.len() + tail.len())?;
        let widest = self.shape.widest();
        check_len("scratch", widest, a.len().min(b.len()).min(widest))?;
        let n0 = head.len();
        normalize(head, &self.mean[..n0], &self.inv_std[..n0], &mut b[..n0]);
        normalize(
            tail,
            &self.mean[n0..],
            &self.inv_std[n0..],
            &mut b[n0..n_in],
        );
        Ok(walk(
            &self.shape,
            self.params,
            None,
            a,
            b,
            self.output_scale,
            |_, _| {},
        ))
    }
}
