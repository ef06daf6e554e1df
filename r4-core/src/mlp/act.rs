//! The nonlinearities a network may use: after each hidden layer, and on the
//! output.

/// Slope of [`HiddenAct::LeakyRelu`] below zero (PyTorch's `nn.LeakyReLU()`
/// default, which White et al.'s RbRL network uses).
pub const LEAKY_SLOPE: f32 = 0.01;

/// What follows each hidden layer's affine map.
///
/// ```
/// use r4_core::mlp::HiddenAct;
/// assert_eq!(HiddenAct::Relu.apply(-2.0), 0.0);
/// assert_eq!(HiddenAct::LeakyRelu.apply(-2.0), -0.02);
/// assert!(HiddenAct::LeakyRelu.apply(f32::NAN).is_nan());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HiddenAct {
    /// `max(x, 0)` (the default).
    #[default]
    Relu,
    /// `x` for `x ≥ 0`, [`LEAKY_SLOPE`]` · x` below.
    LeakyRelu,
}

impl HiddenAct {
    /// The activation of `v`. NaN propagates (`v < 0` is false for NaN).
    #[inline(always)]
    pub fn apply(self, v: f32) -> f32 {
        match self {
            Self::Relu => {
                if v < 0.0 {
                    0.0
                } else {
                    v
                }
            }
            Self::LeakyRelu => {
                if v < 0.0 {
                    v * LEAKY_SLOPE
                } else {
                    v
                }
            }
        }
    }

    /// Applies the activation to every value of `out` (one branch per call,
    /// not per value, and every value stored unconditionally as a select, so
    /// the loop vectorises to a compare and a blend; a conditional store
    /// is left scalar by the compiler in some builds). `v < 0` is false for
    /// NaN, so NaN propagates instead of being silently mapped to zero.
    #[inline(always)]
    pub(crate) fn apply_all(self, out: &mut [f32]) {
        match self {
            Self::Relu => {
                for v in out.iter_mut() {
                    *v = if *v < 0.0 { 0.0 } else { *v };
                }
            }
            Self::LeakyRelu => {
                for v in out.iter_mut() {
                    *v = if *v < 0.0 { *v * LEAKY_SLOPE } else { *v };
                }
            }
        }
    }

    /// The derivative at the pre-activation whose activation is `h` (the sign
    /// of `h` is the sign of the pre-activation; 0 counts as negative).
    ///
    /// ```
    /// use r4_core::mlp::HiddenAct;
    /// assert_eq!(HiddenAct::LeakyRelu.derivative_from_output(-0.5), 0.01);
    /// assert_eq!(HiddenAct::Relu.derivative_from_output(3.0), 1.0);
    /// ```
    #[inline(always)]
    pub fn derivative_from_output(self, h: f32) -> f32 {
        match (self, h > 0.0) {
            (_, true) => 1.0,
            (Self::Relu, false) => 0.0,
            (Self::LeakyRelu, false) => LEAKY_SLOPE,
        }
    }
}

/// What the output's affine map passes through before the output scale.
///
/// ```
/// use r4_core::mlp::OutputAct;
/// assert_eq!(OutputAct::Linear.apply(3.0), 3.0);
/// assert_eq!(OutputAct::Tanh.apply(0.0), 0.0);
/// assert!(OutputAct::Tanh.apply(30.0) <= 1.0);
/// assert!(OutputAct::Softplus.apply(-30.0) > 0.0);
/// assert_eq!(OutputAct::Softplus.apply(40.0), 40.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputAct {
    /// The affine output itself (the default).
    #[default]
    Linear,
    /// `tanh` of it (libm's `tanhf`, so every target computes the same bits).
    Tanh,
    /// `softplus(v) = ln(1 + e^v)`: a positive per-step reward, so that a
    /// trajectory's return grows with its length where the steps score
    /// alike (libm's `expf` and `log1pf`; `v` itself above
    /// [`SOFTPLUS_LINEAR_ABOVE`], where the two agree in `f32`).
    Softplus,
}

/// Where [`OutputAct::Softplus`] becomes the identity: above 20,
/// `ln(1 + e^v) − v < 2.1e-9`, below half an `f32` ulp of `v`.
pub const SOFTPLUS_LINEAR_ABOVE: f32 = 20.0;

impl OutputAct {
    /// The activation of `v`.
    #[inline(always)]
    pub fn apply(self, v: f32) -> f32 {
        match self {
            Self::Linear => v,
            Self::Tanh => libm::tanhf(v),
            Self::Softplus => {
                if v > SOFTPLUS_LINEAR_ABOVE {
                    v
                } else {
                    libm::log1pf(libm::expf(v))
                }
            }
        }
    }

    /// The derivative at the pre-activation whose activation is `y`.
    ///
    /// ```
    /// use r4_core::mlp::OutputAct;
    /// assert_eq!(OutputAct::Tanh.derivative_from_output(0.0), 1.0);
    /// assert_eq!(OutputAct::Linear.derivative_from_output(5.0), 1.0);
    /// // softplus' = sigmoid(v) = 1 − e^(−y)
    /// let y = OutputAct::Softplus.apply(0.0);
    /// assert!((OutputAct::Softplus.derivative_from_output(y) - 0.5).abs() < 1e-6);
    /// ```
    #[inline(always)]
    pub fn derivative_from_output(self, y: f32) -> f32 {
        match self {
            Self::Linear => 1.0,
            Self::Tanh => 1.0 - y * y,
            // σ(v) = 1 − e^(−softplus(v)); expm1 keeps it exact near 0.
            Self::Softplus => -libm::expm1f(-y),
        }
    }
}
