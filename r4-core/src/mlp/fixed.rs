//! The fixed-size MLP (const-generic sizes) and the reference gradient of
//! one sample.

use super::kernels::{Uniform, normalize, walk};
use super::{HiddenAct, MAX_HIDDEN_LAYERS, MAX_WIDTH, MlpShape, MlpView, OutputAct, param_count};

/// Activations of one forward pass, kept for [`Mlp::backward`].
#[derive(Debug, Clone)]
pub struct Activations<const I: usize, const H: usize, const L: usize> {
    /// The normalised input.
    pub input: [f32; I],
    /// Post-ReLU output of each hidden layer.
    pub hidden: [[f32; H]; L],
    /// The output activation's value before the output scale (the output
    /// divided by the scale; only a non-linear output's gradient uses it).
    pub output: f32,
}

impl<const I: usize, const H: usize, const L: usize> Activations<I, H, L> {
    /// Zeroed activations.
    pub const fn new() -> Self {
        Self {
            input: [0.0; I],
            hidden: [[0.0; H]; L],
            output: 0.0,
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
    /// All weights and biases, in the order documented in [the module](super).
    pub params: [f32; P],
    /// Per-input mean subtracted before the first layer.
    pub input_mean: [f32; I],
    /// Per-input multiplier (1 / std) applied after subtracting the mean.
    pub input_inv_std: [f32; I],
    /// Multiplier of the network's output.
    pub output_scale: f32,
    /// What the output passes through before the output scale (the hidden
    /// layers are ReLU).
    pub output_act: OutputAct,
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
            output_act: OutputAct::Linear,
        }
    }

    /// Given parameters, identity normalisation, output scale 1, linear output.
    pub const fn from_params(params: [f32; P]) -> Self {
        let () = Self::SHAPE_OK;
        Self {
            params,
            input_mean: [0.0; I],
            input_inv_std: [1.0; I],
            output_scale: 1.0,
            output_act: OutputAct::Linear,
        }
    }

    /// The same model with output activation `act`.
    ///
    /// ```
    /// use r4_core::{Mlp, param_count, mlp::OutputAct};
    /// type Reward = Mlp<1, 4, 1, { param_count(1, 4, 1) }>;
    /// let mut m = Reward::zeroed().with_output_act(OutputAct::Softplus);
    /// m.params[Reward::PARAMS - 1] = 1.0; // output bias
    /// assert_eq!(m.forward(&[0.0]), libm::log1pf(libm::expf(1.0)));
    /// assert_eq!(m.runtime_shape().output_act(), OutputAct::Softplus);
    /// ```
    pub const fn with_output_act(mut self, act: OutputAct) -> Self {
        self.output_act = act;
        self
    }

    /// The runtime shape of this type, with a linear output (a model's own,
    /// with its output activation, is [`Self::runtime_shape`]).
    pub const fn shape() -> MlpShape {
        MlpShape::uniform(I, H, L)
    }

    /// The runtime shape of this model: [`Self::shape`] with its output
    /// activation.
    pub const fn runtime_shape(&self) -> MlpShape {
        Self::shape().with_activations(HiddenAct::Relu, self.output_act)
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
        let mut a = [0.0f32; H];
        let mut b = [0.0f32; H];
        walk(
            Uniform::<I, H, L>(self.output_act),
            &self.params,
            Some(&xn),
            &mut a,
            &mut b,
            self.output_scale,
            |_, _| {},
        )
    }

    /// Evaluates the model and records the activations that [`Self::backward`]
    /// needs. Returns the same bits as [`Self::forward`].
    pub fn forward_with_activations(&self, x: &[f32; I], acts: &mut Activations<I, H, L>) -> f32 {
        let () = Self::SHAPE_OK;
        normalize(x, &self.input_mean, &self.input_inv_std, &mut acts.input);
        let mut a = [0.0f32; H];
        let mut b = [0.0f32; H];
        let hidden = &mut acts.hidden;
        let y = walk(
            Uniform::<I, H, L>(self.output_act),
            &self.params,
            Some(&acts.input),
            &mut a,
            &mut b,
            self.output_scale,
            |l, h| hidden[l].copy_from_slice(h),
        );
        acts.output = if self.output_scale != 0.0 {
            y / self.output_scale
        } else {
            0.0
        };
        y
    }

    /// Accumulates `d_out * ∂y/∂θ` into `grad` (same layout as `params`), where
    /// `y` is the output of the forward pass that filled `acts`.
    ///
    /// Gradients add up (`+=`), so a caller can sum over samples; zero `grad`
    /// first for a single sample.
    pub fn backward(&self, acts: &Activations<I, H, L>, d_out: f32, grad: &mut [f32; P]) {
        let () = Self::SHAPE_OK;
        let d_raw = d_out * self.output_scale * self.output_act.derivative_from_output(acts.output);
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
            shape: self.runtime_shape(),
            params: &self.params,
            mean: &self.input_mean,
            inv_std: &self.input_inv_std,
            output_scale: self.output_scale,
        }
    }
}
