//! The shape of a network and where each layer's parameters live.

use super::{HiddenAct, MAX_HIDDEN_LAYERS, MAX_WIDTH, OutputAct};
use crate::error::MlpError;

/// The shape of an MLP known at run time: input size, the width of each
/// hidden layer (0 to [`MAX_HIDDEN_LAYERS`] layers, each 1 to [`MAX_WIDTH`]),
/// and the activations (ReLU hidden layers and a linear output unless
/// [`MlpShape::with_activations`] says otherwise).
///
/// ```
/// use r4_core::MlpShape;
/// use r4_core::mlp::{HiddenAct, OutputAct};
/// let shape = MlpShape::new(12, &[100, 100]).unwrap();
/// assert_eq!(shape.param_count(), 11_501);
/// assert!(MlpShape::new(12, &[0]).is_err());
/// let rbrl = MlpShape::new(12, &[256; 3]).unwrap().with_activations(HiddenAct::LeakyRelu, OutputAct::Tanh);
/// assert_eq!(rbrl.output_act(), OutputAct::Tanh);
/// assert_ne!(rbrl, MlpShape::new(12, &[256; 3]).unwrap());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpShape {
    inputs: usize,
    hidden: [usize; MAX_HIDDEN_LAYERS],
    layers: usize,
    hidden_act: HiddenAct,
    output_act: OutputAct,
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
            hidden_act: HiddenAct::Relu,
            output_act: OutputAct::Linear,
        })
    }

    /// The same sizes with the given hidden and output activations.
    pub const fn with_activations(self, hidden: HiddenAct, output: OutputAct) -> Self {
        Self {
            hidden_act: hidden,
            output_act: output,
            ..self
        }
    }

    /// The activation after each hidden layer.
    pub const fn hidden_act(&self) -> HiddenAct {
        self.hidden_act
    }

    /// The activation of the output (before the output scale).
    pub const fn output_act(&self) -> OutputAct {
        self.output_act
    }

    /// The shape of `L` hidden layers of width `H` after `I` inputs, for
    /// sizes already checked (the fixed-size [`Mlp`](super::Mlp) checks them
    /// at compile time).
    pub(crate) const fn uniform(inputs: usize, width: usize, layers: usize) -> Self {
        let mut hidden = [0usize; MAX_HIDDEN_LAYERS];
        let mut i = 0;
        while i < layers && i < MAX_HIDDEN_LAYERS {
            hidden[i] = width;
            i += 1;
        }
        Self {
            inputs,
            hidden,
            layers,
            hidden_act: HiddenAct::Relu,
            output_act: OutputAct::Linear,
        }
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

    /// The widest layer, input included: the scratch a forward pass needs
    /// in each of its two buffers.
    pub fn widest(&self) -> usize {
        self.hidden().iter().fold(self.inputs, |m, &w| m.max(w))
    }

    /// Multiply-adds of one forward pass (FLOPs are twice this).
    pub fn macs(&self) -> usize {
        (0..self.num_layers())
            .filter_map(|l| self.layer(l))
            .map(|s| s.fan_in * s.fan_out)
            .sum()
    }
}
