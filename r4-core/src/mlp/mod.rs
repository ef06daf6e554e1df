//! The reward network: a multilayer perceptron with ReLU (or leaky ReLU)
//! hidden layers and a scalar output (linear, or tanh), evaluated without heap
//! or panics.
//!
//! Two front ends share one layer walk ([`kernels`](self) in `kernels.rs`),
//! so they produce identical bits:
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
//! h_l    = σ(W_l h_{l-1} + b_l)           l = 1..L          hidden layers
//! y      = output_scale * τ(w_out · h_L + b_out)             scalar output
//! ```
//!
//! σ is ReLU unless the shape says leaky ReLU (slope [`LEAKY_SLOPE`] below 0);
//! τ is the identity unless the shape says tanh (libm's `tanhf`), see
//! [`MlpShape::with_activations`]. The fixed-size [`Mlp`] is always ReLU and
//! linear. With `L = 0` the model is the linear reward
//! `y = output_scale * (w · x̂ + b)`.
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
//!
//! # Files
//!
//! * `shape.rs`: [`MlpShape`] and [`LayerSpan`], the flat layout;
//! * `act.rs`: [`HiddenAct`] and [`OutputAct`], the nonlinearities;
//! * `kernels.rs`: the dense-layer and output kernels and the one layer walk
//!   that every forward pass (fixed, runtime-shaped, activation-recording)
//!   goes through;
//! * `view.rs`: [`MlpView`], runtime-shaped over borrowed slices;
//! * `fixed.rs`: [`Mlp`] with const-generic sizes, and [`Mlp::backward`], the
//!   reference gradient of one sample. The trainer (r4-train) computes
//!   gradients with batched faer products instead; its tests check them
//!   against [`Mlp::backward`].

mod act;
mod fixed;
mod kernels;
mod shape;
mod view;

pub use act::{HiddenAct, LEAKY_SLOPE, OutputAct, SOFTPLUS_LINEAR_ABOVE};
pub use fixed::{Activations, Mlp};
pub use kernels::{Exact, MulAdd, with_scratch};
pub use shape::{LayerSpan, MlpShape};
pub use view::MlpView;

pub use crate::limits::{MAX_HIDDEN_LAYERS, MAX_WIDTH};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::MlpError;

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
        for act in [OutputAct::Linear, OutputAct::Tanh, OutputAct::Softplus] {
            check_grad_with::<I, H, L, P>(seed, act);
        }
    }

    fn check_grad_with<const I: usize, const H: usize, const L: usize, const P: usize>(
        seed: u64,
        act: OutputAct,
    ) {
        let mut m = random::<I, H, L, P>(seed).with_output_act(act);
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
        assert!(
            worst < 2e-2,
            "{act:?}: worst relative gradient error {worst}"
        );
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
    fn leaky_relu_and_tanh_follow_the_definition_in_every_walk() {
        // 2 -> 3 -> out, with a negative pre-activation in the hidden layer.
        let shape = MlpShape::new(2, &[3])
            .unwrap()
            .with_activations(HiddenAct::LeakyRelu, OutputAct::Tanh);
        #[rustfmt::skip]
        let params = [
            1.0, -1.0, 0.5,
            2.0, -1.0, -0.5,
            0.1, 0.2, 0.3, // b1
            0.5, 1.0, -0.25, // w_out
            0.25,          // b_out
        ];
        let v = MlpView::new(shape, &params, &[0.0, 0.0], &[1.0, 1.0], 2.0).unwrap();
        // pre = [3.1, -1.8, 0.3] -> h = [3.1, -0.018, 0.3];
        // out = 2 tanh(1.55 - 0.018 - 0.075 + 0.25)
        let want = 2.0 * libm::tanh(1.55f64 - 0.018 - 0.075 + 0.25);
        let y = v.forward(&[1.0, 1.0]).unwrap();
        assert!((y as f64 - want).abs() < 1e-6, "{y} vs {want}");
        // The row-blocked walk gives the same bits.
        let (mut a, mut b) = ([0.0f32; 12], [0.0f32; 12]);
        let mut out = [0.0f32; 4];
        let x = [1.0f32, 1.0, -2.0, 0.5, 0.3, -0.7, 4.0, 4.0];
        v.forward_rows_with::<Exact, 4, 8>(&x, &[], &mut a, &mut b, &mut out)
            .unwrap();
        for r in 0..4 {
            let one = v.forward(&x[2 * r..2 * r + 2]).unwrap();
            assert_eq!(out[r].to_bits(), one.to_bits(), "row {r}");
        }
        // The plain shape differs: ReLU zeroes the middle unit, no tanh.
        let plain = MlpView::new(
            MlpShape::new(2, &[3]).unwrap(),
            &params,
            &[0.0; 2],
            &[1.0; 2],
            2.0,
        )
        .unwrap();
        let y = plain.forward(&[1.0, 1.0]).unwrap();
        assert!((y - 2.0 * (1.55 - 0.075 + 0.25)).abs() < 1e-5, "{y}");
    }

    #[test]
    fn softplus_output_follows_the_definition_in_every_walk() {
        let shape = MlpShape::new(2, &[3])
            .unwrap()
            .with_activations(HiddenAct::Relu, OutputAct::Softplus);
        #[rustfmt::skip]
        let params = [
            1.0, -1.0, 0.5,
            2.0, -1.0, -0.5,
            0.1, 0.2, 0.3, // b1
            0.5, 1.0, -0.25, // w_out
            -3.0,          // b_out
        ];
        let v = MlpView::new(shape, &params, &[0.0, 0.0], &[1.0, 1.0], 2.0).unwrap();
        // pre = [3.1, -1.8, 0.3] -> h = [3.1, 0, 0.3];
        // out = 2 softplus(1.55 - 0.075 - 3)
        let want = 2.0 * libm::log1p(libm::exp(1.55f64 - 0.075 - 3.0));
        let y = v.forward(&[1.0, 1.0]).unwrap();
        assert!((y as f64 - want).abs() < 1e-6, "{y} vs {want}");
        let (mut a, mut b) = ([0.0f32; 12], [0.0f32; 12]);
        let mut out = [0.0f32; 4];
        let x = [1.0f32, 1.0, -2.0, 0.5, 30.0, -0.7, -40.0, 4.0];
        v.forward_rows_with::<Exact, 4, 8>(&x, &[], &mut a, &mut b, &mut out)
            .unwrap();
        for r in 0..4 {
            let one = v.forward(&x[2 * r..2 * r + 2]).unwrap();
            assert_eq!(out[r].to_bits(), one.to_bits(), "row {r}");
            assert!(one > 0.0, "row {r}: {one}");
        }
        // Either side of the switch to the identity agrees to rounding,
        // and the derivative is the sigmoid of the pre-activation.
        let sp = OutputAct::Softplus;
        let t = crate::mlp::SOFTPLUS_LINEAR_ABOVE;
        assert!(
            (sp.apply(t) - sp.apply(f32::from_bits(t.to_bits() + 1))).abs()
                <= 4.0 * f32::EPSILON * t
        );
        for v in [-15.0f32, -2.0, 0.0, 0.7, 5.0, 25.0] {
            let sig = 1.0 / (1.0 + libm::exp(-(v as f64)));
            let d = sp.derivative_from_output(sp.apply(v)) as f64;
            assert!((d - sig).abs() < 1e-6 * (1.0 + sig), "{v}: {d} vs {sig}");
        }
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
