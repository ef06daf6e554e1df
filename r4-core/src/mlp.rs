//! The reward network: a multilayer perceptron with ReLU hidden layers and a
//! scalar linear output, evaluated without heap or panics.
//!
//! Two front ends share one set of kernels, so they produce identical bits:
//!
//! * [`Mlp<I, H, L, P>`](Mlp): sizes fixed at compile time (input size `I`,
//!   hidden width `H`, `L` hidden layers, `P` parameters; `P` must equal
//!   [`param_count(I, H, L)`](param_count), checked at compile time).
//! * [`MlpView`]: a runtime [`MlpShape`] over borrowed slices, for models whose
//!   size is only known when a model file arrives (hidden widths may differ).
//!
//! # What is computed
//!
//! ```text
//! x̂_j   = (x_j - mean_j) * inv_std_j                      input normalisation
//! h_0    = x̂
//! h_l    = relu(W_l h_{l-1} + b_l)        l = 1..L          hidden layers
//! y      = output_scale * (w_out · h_L + b_out)              scalar output
//! ```
//!
//! With `L = 0` the model is the linear reward `y = output_scale * (w · x̂ + b)`.
//!
//! # Flat parameter order
//!
//! All parameters live in one `[f32]` slice, layer after layer, input layer
//! first. Each layer stores its weights **input-major** (the weight from input
//! `j` to output `k` at `offset + j * fan_out + k`), then its `fan_out` biases.
//! For `12 → 100 → 100 → 1`:
//!
//! | range | content |
//! |---|---|
//! | `0..1200` | `W_1[j][k]`, j < 12, k < 100 |
//! | `1200..1300` | `b_1` |
//! | `1300..11300` | `W_2[j][k]`, j, k < 100 |
//! | `11300..11400` | `b_2` |
//! | `11400..11500` | `w_out[j]` |
//! | `11500` | `b_out` |
//!
//! The input-major layout lets each hidden layer be computed as a sequence of
//! `out += x_j * W[j, ..]` updates that vectorise across outputs while every
//! output still sums its terms in the order `j = 0, 1, ..`: the result does not
//! depend on the vector width. The output dot product uses eight partial sums
//! (`acc[j % 8]`), combined as `((a0+a1)+(a2+a3))+((a4+a5)+(a6+a7))`, then the
//! bias is added; that order is part of the contract too.
//!
//! # Non-finite inputs
//!
//! The forward pass never panics; a NaN or infinite input yields a NaN or
//! infinite output (IEEE propagation). Callers that must not see NaN (the C ABI)
//! check inputs first. Constructors of [`MlpView`] reject non-finite parameters.

use crate::error::MlpError;

/// Most hidden layers a model may have.
pub const MAX_HIDDEN_LAYERS: usize = 4;

/// Widest layer (input or hidden) a runtime-shaped model may have; the forward
/// pass keeps two buffers of this many `f32` on the stack (8 KiB).
pub const MAX_WIDTH: usize = 1024;

/// Number of parameters of an MLP with `inputs` inputs and `layers` hidden
/// layers of `hidden` units each (uniform width).
///
/// ```
/// assert_eq!(r4_core::param_count(12, 100, 2), 11_501);
/// assert_eq!(r4_core::param_count(12, 100, 0), 13); // linear: w and b
/// ```
pub const fn param_count(inputs: usize, hidden: usize, layers: usize) -> usize {
    if layers == 0 {
        inputs + 1
    } else {
        inputs * hidden + hidden + (layers - 1) * (hidden * hidden + hidden) + hidden + 1
    }
}

const BLOCK: usize = 32;

/// `out[k] = relu?(b[k] + Σ_j x[j] * w[j * n_out + k])`, summing `j` in order.
#[inline(always)]
fn dense(x: &[f32], w: &[f32], b: &[f32], out: &mut [f32], relu: bool) {
    let n_out = b.len();
    let mut c0 = 0;
    while c0 + BLOCK <= n_out {
        dense_block::<BLOCK>(x, w, b, out, n_out, c0, relu);
        c0 += BLOCK;
    }
    while c0 + 8 <= n_out {
        dense_block::<8>(x, w, b, out, n_out, c0, relu);
        c0 += 8;
    }
    while c0 < n_out {
        dense_block::<1>(x, w, b, out, n_out, c0, relu);
        c0 += 1;
    }
}

#[inline(always)]
fn dense_block<const C: usize>(
    x: &[f32],
    w: &[f32],
    b: &[f32],
    out: &mut [f32],
    n_out: usize,
    c0: usize,
    relu: bool,
) {
    let mut acc = [0.0f32; C];
    acc.copy_from_slice(&b[c0..c0 + C]);
    for (j, &xj) in x.iter().enumerate() {
        let row = &w[j * n_out + c0..j * n_out + c0 + C];
        for k in 0..C {
            acc[k] += xj * row[k];
        }
    }
    if relu {
        // `a < 0` is false for NaN, so NaN propagates instead of being
        // silently mapped to zero.
        for a in acc.iter_mut() {
            if *a < 0.0 {
                *a = 0.0;
            }
        }
    }
    out[c0..c0 + C].copy_from_slice(&acc);
}

/// `b + w · x` with the documented eight-way partial sums.
#[inline(always)]
fn dot_out(x: &[f32], w: &[f32], b: f32) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut xc = x.chunks_exact(8);
    let mut wc = w.chunks_exact(8);
    for (xs, ws) in (&mut xc).zip(&mut wc) {
        for k in 0..8 {
            acc[k] += xs[k] * ws[k];
        }
    }
    for (k, (xv, wv)) in xc.remainder().iter().zip(wc.remainder()).enumerate() {
        acc[k] += xv * wv;
    }
    (((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))) + b
}

#[inline(always)]
fn normalize(x: &[f32], mean: &[f32], inv_std: &[f32], out: &mut [f32]) {
    for (((o, &xv), &m), &s) in out.iter_mut().zip(x).zip(mean).zip(inv_std) {
        *o = (xv - m) * s;
    }
}

/// The shape of an MLP known at run time: input size and the width of each
/// hidden layer (0 to [`MAX_HIDDEN_LAYERS`] layers, each 1 to [`MAX_WIDTH`]).
///
/// ```
/// use r4_core::MlpShape;
/// let shape = MlpShape::new(12, &[100, 100]).unwrap();
/// assert_eq!(shape.param_count(), 11_501);
/// assert!(MlpShape::new(12, &[0]).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpShape {
    inputs: usize,
    hidden: [usize; MAX_HIDDEN_LAYERS],
    layers: usize,
}

/// Where one layer's parameters live in the flat parameter slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerSpan {
    /// Inputs of the layer.
    pub fan_in: usize,
    /// Outputs of the layer (1 for the output layer).
    pub fan_out: usize,
    /// Offset of the first weight; biases follow the `fan_in * fan_out` weights.
    pub offset: usize,
}

impl LayerSpan {
    /// Offset of the first bias.
    pub const fn bias_offset(&self) -> usize {
        self.offset + self.fan_in * self.fan_out
    }
    /// One past the last parameter of the layer.
    pub const fn end(&self) -> usize {
        self.bias_offset() + self.fan_out
    }
}

impl MlpShape {
    /// A shape with `inputs` inputs and the given hidden widths.
    pub fn new(inputs: usize, hidden: &[usize]) -> Result<Self, MlpError> {
        if hidden.len() > MAX_HIDDEN_LAYERS {
            return Err(MlpError::TooManyLayers {
                layers: hidden.len(),
            });
        }
        if inputs == 0 || inputs > MAX_WIDTH {
            return Err(MlpError::BadWidth {
                layer: 0,
                width: inputs,
            });
        }
        let mut h = [0usize; MAX_HIDDEN_LAYERS];
        for (i, &w) in hidden.iter().enumerate() {
            if w == 0 || w > MAX_WIDTH {
                return Err(MlpError::BadWidth {
                    layer: i + 1,
                    width: w,
                });
            }
            h[i] = w;
        }
        Ok(Self {
            inputs,
            hidden: h,
            layers: hidden.len(),
        })
    }

    /// Number of inputs.
    pub const fn inputs(&self) -> usize {
        self.inputs
    }

    /// Widths of the hidden layers.
    pub fn hidden(&self) -> &[usize] {
        &self.hidden[..self.layers]
    }

    /// Number of hidden layers.
    pub const fn depth(&self) -> usize {
        self.layers
    }

    /// Number of layers with parameters: hidden layers plus the output layer.
    pub const fn num_layers(&self) -> usize {
        self.layers + 1
    }

    /// The span of layer `l` (`0..num_layers()`; the last is the output layer),
    /// or `None` past the end.
    pub fn layer(&self, l: usize) -> Option<LayerSpan> {
        if l > self.layers {
            return None;
        }
        let mut offset = 0;
        let mut fan_in = self.inputs;
        for i in 0..=l {
            let fan_out = if i == self.layers { 1 } else { self.hidden[i] };
            if i == l {
                return Some(LayerSpan {
                    fan_in,
                    fan_out,
                    offset,
                });
            }
            offset += fan_in * fan_out + fan_out;
            fan_in = fan_out;
        }
        None
    }

    /// Total number of parameters.
    pub fn param_count(&self) -> usize {
        self.layer(self.layers).map_or(0, |s| s.end())
    }

    /// Multiply-adds of one forward pass (FLOPs are twice this).
    pub fn macs(&self) -> usize {
        (0..self.num_layers())
            .filter_map(|l| self.layer(l))
            .map(|s| s.fan_in * s.fan_out)
            .sum()
    }
}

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
    shape: MlpShape,
    params: &'a [f32],
    mean: &'a [f32],
    inv_std: &'a [f32],
    output_scale: f32,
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
    /// Scratch lives on the stack, sized to the widest layer (at most two
    /// buffers of [`MAX_WIDTH`] `f32`).
    #[inline(always)]
    pub fn forward(&self, x: &[f32]) -> Result<f32, MlpError> {
        check_len("input", self.shape.inputs(), x.len())?;
        let widest = self
            .shape
            .hidden()
            .iter()
            .fold(self.shape.inputs(), |m, &w| m.max(w));
        Ok(match widest {
            0..=64 => self.forward_in::<64>(x),
            65..=128 => self.forward_in::<128>(x),
            129..=256 => self.forward_in::<256>(x),
            257..=512 => self.forward_in::<512>(x),
            _ => self.forward_in::<MAX_WIDTH>(x),
        })
    }

    #[inline(always)]
    fn forward_in<const W: usize>(&self, x: &[f32]) -> f32 {
        let mut a = [0.0f32; W];
        let mut b = [0.0f32; W];
        let n_in = self.shape.inputs();
        normalize(x, self.mean, self.inv_std, &mut a[..n_in]);
        let mut width = n_in;
        let mut cur_is_a = true;
        for l in 0..self.shape.depth() {
            let Some(span) = self.shape.layer(l) else {
                break;
            };
            let w = &self.params[span.offset..span.bias_offset()];
            let bias = &self.params[span.bias_offset()..span.end()];
            if cur_is_a {
                dense(&a[..width], w, bias, &mut b[..span.fan_out], true);
            } else {
                dense(&b[..width], w, bias, &mut a[..span.fan_out], true);
            }
            width = span.fan_out;
            cur_is_a = !cur_is_a;
        }
        let h = if cur_is_a { &a[..width] } else { &b[..width] };
        match self.shape.layer(self.shape.depth()) {
            Some(span) => {
                let w = &self.params[span.offset..span.bias_offset()];
                self.output_scale * dot_out(h, w, self.params[span.bias_offset()])
            }
            None => f32::NAN,
        }
    }
}

/// Activations of one forward pass, kept for [`Mlp::backward`].
#[derive(Debug, Clone)]
pub struct Activations<const I: usize, const H: usize, const L: usize> {
    /// The normalised input.
    pub input: [f32; I],
    /// Post-ReLU output of each hidden layer.
    pub hidden: [[f32; H]; L],
}

impl<const I: usize, const H: usize, const L: usize> Activations<I, H, L> {
    /// Zeroed activations.
    pub const fn new() -> Self {
        Self {
            input: [0.0; I],
            hidden: [[0.0; H]; L],
        }
    }
}

impl<const I: usize, const H: usize, const L: usize> Default for Activations<I, H, L> {
    fn default() -> Self {
        Self::new()
    }
}

/// A fixed-size MLP: `I` inputs, `L` hidden layers of width `H`, `P`
/// parameters. `P` must be [`param_count(I, H, L)`](param_count); a mismatch
/// (or `L > 4`, or a zero size) is a compile-time error.
///
/// ```
/// use r4_core::{Mlp, param_count};
/// type Reward = Mlp<3, 8, 2, { param_count(3, 8, 2) }>;
/// let mut m = Reward::zeroed();
/// m.params[Reward::PARAMS - 1] = 0.5; // output bias
/// assert_eq!(m.forward(&[1.0, 2.0, 3.0]), 0.5);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp<const I: usize, const H: usize, const L: usize, const P: usize> {
    /// All weights and biases, in the order documented in [the module](self).
    pub params: [f32; P],
    /// Per-input mean subtracted before the first layer.
    pub input_mean: [f32; I],
    /// Per-input multiplier (1 / std) applied after subtracting the mean.
    pub input_inv_std: [f32; I],
    /// Multiplier of the network's output.
    pub output_scale: f32,
}

impl<const I: usize, const H: usize, const L: usize, const P: usize> Mlp<I, H, L, P> {
    const SHAPE_OK: () = assert!(
        I > 0
            && I <= MAX_WIDTH
            && (L == 0 || (H > 0 && H <= MAX_WIDTH))
            && L <= MAX_HIDDEN_LAYERS
            && P == param_count(I, H, L),
        "Mlp<I, H, L, P>: P must equal param_count(I, H, L), with 0 < I, H <= 1024 and L <= 4"
    );

    /// Number of parameters.
    pub const PARAMS: usize = P;

    /// All-zero parameters, identity normalisation, output scale 1.
    pub const fn zeroed() -> Self {
        let () = Self::SHAPE_OK;
        Self {
            params: [0.0; P],
            input_mean: [0.0; I],
            input_inv_std: [1.0; I],
            output_scale: 1.0,
        }
    }

    /// Given parameters, identity normalisation, output scale 1.
    pub const fn from_params(params: [f32; P]) -> Self {
        let () = Self::SHAPE_OK;
        Self {
            params,
            input_mean: [0.0; I],
            input_inv_std: [1.0; I],
            output_scale: 1.0,
        }
    }

    /// The runtime shape of this type.
    pub fn shape() -> MlpShape {
        let hidden = [H; MAX_HIDDEN_LAYERS];
        // SHAPE_OK guarantees the sizes are valid.
        MlpShape::new(I, &hidden[..L]).unwrap_or(MlpShape {
            inputs: I,
            hidden,
            layers: L,
        })
    }

    fn span(l: usize) -> (usize, usize, usize) {
        // (offset, fan_in, fan_out)
        if L == 0 {
            return (0, I, 1);
        }
        if l == 0 {
            (0, I, H)
        } else {
            let off = I * H + H + (l - 1) * (H * H + H);
            (off, H, if l == L { 1 } else { H })
        }
    }

    /// Evaluates the model on one input.
    #[inline]
    pub fn forward(&self, x: &[f32; I]) -> f32 {
        let () = Self::SHAPE_OK;
        let mut xn = [0.0f32; I];
        normalize(x, &self.input_mean, &self.input_inv_std, &mut xn);
        if L == 0 {
            return self.output_scale * dot_out(&xn, &self.params[..I], self.params[I]);
        }
        let mut a = [0.0f32; H];
        let mut b = [0.0f32; H];
        let (o, fi, fo) = Self::span(0);
        dense(
            &xn,
            &self.params[o..o + fi * fo],
            &self.params[o + fi * fo..o + fi * fo + fo],
            &mut a,
            true,
        );
        for l in 1..L {
            let (o, fi, fo) = Self::span(l);
            let w = &self.params[o..o + fi * fo];
            let bias = &self.params[o + fi * fo..o + fi * fo + fo];
            if l % 2 == 1 {
                dense(&a, w, bias, &mut b, true);
            } else {
                dense(&b, w, bias, &mut a, true);
            }
        }
        let (o, fi, _) = Self::span(L);
        let h = if L % 2 == 1 { &a } else { &b };
        self.output_scale * dot_out(h, &self.params[o..o + fi], self.params[o + fi])
    }

    /// Evaluates the model and records the activations that [`Self::backward`]
    /// needs. Returns the same bits as [`Self::forward`].
    pub fn forward_with_activations(&self, x: &[f32; I], acts: &mut Activations<I, H, L>) -> f32 {
        let () = Self::SHAPE_OK;
        normalize(x, &self.input_mean, &self.input_inv_std, &mut acts.input);
        if L == 0 {
            return self.output_scale * dot_out(&acts.input, &self.params[..I], self.params[I]);
        }
        for l in 0..L {
            let (o, fi, fo) = Self::span(l);
            let w = &self.params[o..o + fi * fo];
            let bias = &self.params[o + fi * fo..o + fi * fo + fo];
            if l == 0 {
                dense(&acts.input, w, bias, &mut acts.hidden[0], true);
            } else {
                let (prev, next) = acts.hidden.split_at_mut(l);
                dense(&prev[l - 1], w, bias, &mut next[0], true);
            }
        }
        let (o, fi, _) = Self::span(L);
        self.output_scale
            * dot_out(
                &acts.hidden[L - 1],
                &self.params[o..o + fi],
                self.params[o + fi],
            )
    }

    /// Accumulates `d_out * ∂y/∂θ` into `grad` (same layout as `params`), where
    /// `y` is the output of the forward pass that filled `acts`.
    ///
    /// Gradients add up (`+=`), so a caller can sum over samples; zero `grad`
    /// first for a single sample.
    pub fn backward(&self, acts: &Activations<I, H, L>, d_out: f32, grad: &mut [f32; P]) {
        let () = Self::SHAPE_OK;
        let d_raw = d_out * self.output_scale;
        let (o, fi, _) = Self::span(L);
        let h_last: &[f32] = if L == 0 {
            &acts.input
        } else {
            &acts.hidden[L - 1]
        };
        for (g, &h) in grad[o..o + fi].iter_mut().zip(h_last) {
            *g += d_raw * h;
        }
        grad[o + fi] += d_raw;
        if L == 0 {
            return;
        }
        // delta = ∂y/∂(pre-activation) of the current hidden layer.
        let mut delta = [0.0f32; H];
        for ((d, &w), &h) in delta.iter_mut().zip(&self.params[o..o + fi]).zip(h_last) {
            *d = if h > 0.0 { d_raw * w } else { 0.0 };
        }
        for l in (0..L).rev() {
            let (o, fi, fo) = Self::span(l);
            let input: &[f32] = if l == 0 {
                &acts.input
            } else {
                &acts.hidden[l - 1]
            };
            // Weight and bias gradients: outer product input ⊗ delta.
            for (j, &xj) in input.iter().enumerate() {
                let row = &mut grad[o + j * fo..o + (j + 1) * fo];
                for (g, &d) in row.iter_mut().zip(&delta) {
                    *g += xj * d;
                }
            }
            for (g, &d) in grad[o + fi * fo..o + fi * fo + fo].iter_mut().zip(&delta) {
                *g += d;
            }
            if l == 0 {
                break;
            }
            // Propagate to the previous hidden layer through its ReLU.
            let mut prev = [0.0f32; H];
            for (j, p) in prev.iter_mut().enumerate() {
                if input[j] > 0.0 {
                    let row = &self.params[o + j * fo..o + (j + 1) * fo];
                    let mut s = 0.0f32;
                    for (&w, &d) in row.iter().zip(&delta) {
                        s += w * d;
                    }
                    *p = s;
                }
            }
            delta = prev;
        }
    }

    /// A runtime-shaped view of this model; its forward pass gives the same bits.
    pub fn view(&self) -> MlpView<'_> {
        MlpView {
            shape: Self::shape(),
            params: &self.params,
            mean: &self.input_mean,
            inv_std: &self.input_inv_std,
            output_scale: self.output_scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    fn random<const I: usize, const H: usize, const L: usize, const P: usize>(
        seed: u64,
    ) -> Mlp<I, H, L, P> {
        let mut r = Rng(seed);
        let mut m = Mlp::<I, H, L, P>::zeroed();
        for p in m.params.iter_mut() {
            *p = r.next() * 0.7;
        }
        for i in 0..I {
            m.input_mean[i] = r.next() * 0.1;
            m.input_inv_std[i] = 1.0 + r.next() * 0.5;
        }
        m.output_scale = 1.3;
        m
    }

    fn check_grad<const I: usize, const H: usize, const L: usize, const P: usize>(seed: u64) {
        let mut m = random::<I, H, L, P>(seed);
        let mut r = Rng(seed + 99);
        let mut x = [0.0f32; I];
        for v in x.iter_mut() {
            *v = r.next() * 2.0;
        }
        let mut acts = Activations::<I, H, L>::new();
        let y = m.forward_with_activations(&x, &mut acts);
        assert_eq!(y.to_bits(), m.forward(&x).to_bits());
        assert_eq!(y.to_bits(), m.view().forward(&x).unwrap().to_bits());
        let mut grad = [0.0f32; P];
        m.backward(&acts, 1.0, &mut grad);
        let h = 1e-2f32;
        let mut worst = 0.0f32;
        for (p, &gp) in grad.iter().enumerate() {
            let orig = m.params[p];
            m.params[p] = orig + h;
            let up = m.forward(&x) as f64;
            m.params[p] = orig - h;
            let down = m.forward(&x) as f64;
            m.params[p] = orig;
            let fd = ((up - down) / (2.0 * h as f64)) as f32;
            worst = worst.max((fd - gp).abs() / (1.0 + gp.abs()));
        }
        // Central differences of a piecewise-linear function: exact except
        // where a ReLU switches inside the step, which the seeds here avoid
        // for almost all parameters.
        assert!(worst < 2e-2, "worst relative gradient error {worst}");
    }

    #[test]
    fn backward_matches_finite_differences() {
        check_grad::<3, 5, 0, { param_count(3, 5, 0) }>(1);
        check_grad::<3, 5, 1, { param_count(3, 5, 1) }>(2);
        check_grad::<4, 6, 2, { param_count(4, 6, 2) }>(3);
        check_grad::<5, 7, 3, { param_count(5, 7, 3) }>(4);
        check_grad::<2, 9, 4, { param_count(2, 9, 4) }>(5);
        check_grad::<12, 40, 2, { param_count(12, 40, 2) }>(6);
    }

    #[test]
    fn shape_and_spans_agree_with_param_count() {
        for &(i, h, l) in &[(1, 1, 0), (12, 100, 2), (23, 256, 3), (3, 7, 4)] {
            let hidden = [h; 4];
            let s = MlpShape::new(i, &hidden[..l]).unwrap();
            assert_eq!(s.param_count(), param_count(i, h, l));
            let last = s.layer(l).unwrap();
            assert_eq!(last.fan_out, 1);
            assert_eq!(s.layer(l + 1), None);
        }
        let s = MlpShape::new(12, &[100, 50]).unwrap();
        assert_eq!(s.param_count(), 12 * 100 + 100 + 100 * 50 + 50 + 50 + 1);
        assert_eq!(s.macs(), 12 * 100 + 100 * 50 + 50);
        assert_eq!(
            MlpShape::new(1, &[1, 1, 1, 1, 1]),
            Err(MlpError::TooManyLayers { layers: 5 })
        );
        assert!(MlpShape::new(0, &[]).is_err());
        assert!(MlpShape::new(MAX_WIDTH + 1, &[]).is_err());
    }

    #[test]
    fn view_rejects_bad_slices_and_matches_fixed_model() {
        let m = random::<12, 100, 2, { param_count(12, 100, 2) }>(7);
        let shape = MlpShape::new(12, &[100, 100]).unwrap();
        let v = MlpView::new(
            shape,
            &m.params,
            &m.input_mean,
            &m.input_inv_std,
            m.output_scale,
        )
        .unwrap();
        let mut r = Rng(3);
        for _ in 0..50 {
            let mut x = [0.0f32; 12];
            for e in x.iter_mut() {
                *e = r.next() * 3.0;
            }
            assert_eq!(v.forward(&x).unwrap().to_bits(), m.forward(&x).to_bits());
        }
        assert!(v.forward(&[0.0; 11]).is_err());
        assert!(MlpView::new(shape, &m.params[1..], &m.input_mean, &m.input_inv_std, 1.0).is_err());
        let mut bad = m.params;
        bad[17] = f32::NAN;
        assert_eq!(
            MlpView::new(shape, &bad, &m.input_mean, &m.input_inv_std, 1.0).unwrap_err(),
            MlpError::NonFinite {
                what: "parameters",
                index: 17
            }
        );
        assert!(
            MlpView::new(
                shape,
                &m.params,
                &m.input_mean,
                &m.input_inv_std,
                f32::INFINITY
            )
            .is_err()
        );
    }

    #[test]
    fn non_uniform_view_matches_reference() {
        // 2 -> 3 -> 1 -> out, computed by hand.
        let shape = MlpShape::new(2, &[3, 1]).unwrap();
        #[rustfmt::skip]
        let params = [
            // W1 input-major: from x0 to h0..h2, from x1 to h0..h2
            1.0, -1.0, 0.5,
            2.0, 1.0, -0.5,
            0.1, 0.2, 0.3, // b1
            1.0, 1.0, 1.0, // W2 (3 -> 1)
            -0.5,          // b2
            2.0,           // w_out
            0.25,          // b_out
        ];
        let v = MlpView::new(shape, &params, &[0.0, 0.0], &[1.0, 1.0], 1.0).unwrap();
        // h1 = relu([1+2*... ]) for x = (1, 1): [3.1, 0.2, 0.3]; h2 = relu(3.6 - 0.5) = 3.1
        let y = v.forward(&[1.0, 1.0]).unwrap();
        assert!((y - (2.0 * 3.1 + 0.25)).abs() < 1e-6, "{y}");
    }

    #[test]
    fn non_finite_input_propagates_without_panic() {
        let m = random::<4, 6, 2, { param_count(4, 6, 2) }>(9);
        let y = m.forward(&[f32::NAN, 0.0, 0.0, 0.0]);
        assert!(y.is_nan(), "NaN must propagate through ReLU, got {y}");
        let v = m.view().forward(&[0.0, f32::NAN, 0.0, 0.0]).unwrap();
        assert!(v.is_nan());
        let _ = m.forward(&[f32::INFINITY, -f32::INFINITY, 1e38, -1e38]);
    }
}
