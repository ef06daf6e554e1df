//! The reward network on the host: batched forward and backward over many
//! time steps with faer matrix products, in r4-core's flat parameter layout
//! (so the trained parameters are the file's parameters, unchanged).

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use r4_core::MlpShape;
use r4_core::mlp::{HiddenAct, OutputAct};
use rand::{Rng, RngExt};

/// Activations of one batched forward pass, kept for the backward pass.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    rows: usize,
    /// Post-activation outputs per hidden layer, each `rows × width` row-major.
    hidden: Vec<Vec<f32>>,
    /// The outputs after the output activation (kept only when it is not
    /// linear: its derivative needs them).
    out: Vec<f32>,
    /// Scratch for the backward pass.
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

/// PyTorch's default `nn.Linear` initialisation: weights and biases uniform in
/// `±1/sqrt(fan_in)`.
pub fn init_params(shape: &MlpShape, rng: &mut impl Rng) -> Vec<f32> {
    let mut p = vec![0.0f32; shape.param_count()];
    for l in 0..shape.num_layers() {
        let Some(s) = shape.layer(l) else { break };
        let bound = 1.0 / (s.fan_in as f32).sqrt();
        for v in &mut p[s.offset..s.end()] {
            *v = rng.random_range(-bound..bound);
        }
    }
    p
}

fn view<'a>(data: &'a [f32], rows: usize, cols: usize) -> MatRef<'a, f32> {
    MatRef::from_row_major_slice(&data[..rows * cols], rows, cols)
}

fn view_mut<'a>(data: &'a mut [f32], rows: usize, cols: usize) -> MatMut<'a, f32> {
    MatMut::from_row_major_slice_mut(&mut data[..rows * cols], rows, cols)
}

/// `out (rows) = x (rows × d) · params` for the network `shape`, recording
/// activations in `tape`. `x` is already normalised.
pub fn forward(
    shape: &MlpShape,
    params: &[f32],
    x: &[f32],
    rows: usize,
    out: &mut [f32],
    tape: &mut Tape,
) {
    tape.rows = rows;
    tape.hidden.resize(shape.depth(), Vec::new());
    for l in 0..shape.depth() {
        let Some(s) = shape.layer(l) else { break };
        let (w, b) = (
            &params[s.offset..s.bias_offset()],
            &params[s.bias_offset()..s.end()],
        );
        let (prev, cur) = tape.hidden.split_at_mut(l);
        let input: &[f32] = if l == 0 { x } else { &prev[l - 1] };
        let h = &mut cur[0];
        h.resize(rows * s.fan_out, 0.0);
        for r in 0..rows {
            h[r * s.fan_out..(r + 1) * s.fan_out].copy_from_slice(b);
        }
        matmul(
            view_mut(h, rows, s.fan_out),
            Accum::Add,
            view(input, rows, s.fan_in),
            view(w, s.fan_in, s.fan_out),
            1.0f32,
            Par::Seq,
        );
        match shape.hidden_act() {
            // Branch-free so it vectorises.
            HiddenAct::Relu => h.iter_mut().for_each(|v| *v = v.max(0.0)),
            act => h.iter_mut().for_each(|v| *v = act.apply(*v)),
        }
    }
    let Some(s) = shape.layer(shape.depth()) else {
        return;
    };
    let (w, b) = (&params[s.offset..s.bias_offset()], params[s.bias_offset()]);
    let last: &[f32] = if shape.depth() == 0 {
        x
    } else {
        &tape.hidden[shape.depth() - 1]
    };
    out[..rows].iter_mut().for_each(|o| *o = b);
    matmul(
        view_mut(out, rows, 1),
        Accum::Add,
        view(last, rows, s.fan_in),
        view(w, s.fan_in, 1),
        1.0f32,
        Par::Seq,
    );
    let act = shape.output_act();
    if act != OutputAct::Linear {
        out[..rows].iter_mut().for_each(|o| *o = act.apply(*o));
        tape.out.clear();
        tape.out.extend_from_slice(&out[..rows]);
    }
}

/// Adds `Σ_r d_out[r] · ∂out[r]/∂θ` to `grad`, for the forward pass in `tape`.
pub fn backward(
    shape: &MlpShape,
    params: &[f32],
    x: &[f32],
    d_out: &[f32],
    tape: &mut Tape,
    grad: &mut [f32],
) {
    let rows = tape.rows;
    // Through the output activation: d_out ⊙ τ'(pre-activation).
    // The tape's outputs are used once, so they become the scaled gradient.
    let act = shape.output_act();
    let mut through = std::mem::take(&mut tape.out);
    let d_out: &[f32] = if act == OutputAct::Linear {
        d_out
    } else {
        for (t, &d) in through.iter_mut().zip(&d_out[..rows]) {
            *t = d * act.derivative_from_output(*t);
        }
        &through
    };
    let depth = shape.depth();
    let Some(s) = shape.layer(depth) else { return };
    let last: &[f32] = if depth == 0 {
        x
    } else {
        &tape.hidden[depth - 1]
    };
    // Output layer: g_w = lastᵀ d_out, g_b = Σ d_out.
    {
        let (gw, gb) = grad[s.offset..s.end()].split_at_mut(s.fan_in);
        matmul(
            view_mut(gw, s.fan_in, 1),
            Accum::Add,
            view(last, rows, s.fan_in).transpose(),
            view(d_out, rows, 1),
            1.0f32,
            Par::Seq,
        );
        gb[0] += d_out[..rows].iter().sum::<f32>();
    }
    if depth == 0 {
        return;
    }
    // delta = (d_out w_outᵀ) ⊙ σ'(h)
    let hidden_act = shape.hidden_act();
    let w_out = &params[s.offset..s.bias_offset()];
    let width = s.fan_in;
    let mut delta = std::mem::take(&mut tape.delta);
    delta.resize(rows * width, 0.0);
    for r in 0..rows {
        let h = &last[r * width..(r + 1) * width];
        let d = &mut delta[r * width..(r + 1) * width];
        let g = d_out[r];
        for ((dv, &hv), &wv) in d.iter_mut().zip(h).zip(w_out) {
            *dv = hidden_act.derivative_from_output(hv) * (g * wv);
        }
    }
    let mut prev = std::mem::take(&mut tape.delta_prev);
    for l in (0..depth).rev() {
        let Some(s) = shape.layer(l) else { break };
        let input: &[f32] = if l == 0 { x } else { &tape.hidden[l - 1] };
        {
            let (gw, gb) = grad[s.offset..s.end()].split_at_mut(s.fan_in * s.fan_out);
            matmul(
                view_mut(gw, s.fan_in, s.fan_out),
                Accum::Add,
                view(input, rows, s.fan_in).transpose(),
                view(&delta, rows, s.fan_out),
                1.0f32,
                Par::Seq,
            );
            for r in 0..rows {
                for (g, &d) in gb
                    .iter_mut()
                    .zip(&delta[r * s.fan_out..(r + 1) * s.fan_out])
                {
                    *g += d;
                }
            }
        }
        if l == 0 {
            break;
        }
        // delta_prev = (delta Wᵀ) ⊙ σ'(input)
        prev.resize(rows * s.fan_in, 0.0);
        let w = &params[s.offset..s.bias_offset()];
        matmul(
            view_mut(&mut prev, rows, s.fan_in),
            Accum::Replace,
            view(&delta, rows, s.fan_out),
            view(w, s.fan_in, s.fan_out).transpose(),
            1.0f32,
            Par::Seq,
        );
        match hidden_act {
            HiddenAct::Relu => {
                for (p, &h) in prev.iter_mut().zip(&input[..rows * s.fan_in]) {
                    *p = if h > 0.0 { *p } else { 0.0 };
                }
            }
            act => {
                for (p, &h) in prev.iter_mut().zip(&input[..rows * s.fan_in]) {
                    *p *= act.derivative_from_output(h);
                }
            }
        }
        std::mem::swap(&mut delta, &mut prev);
    }
    tape.delta = delta;
    tape.delta_prev = prev;
    tape.out = through;
}

/// Per-row outputs for many rows, in chunks (no tape kept), for evaluation.
pub fn predict(shape: &MlpShape, params: &[f32], x: &[f32], rows: usize, out: &mut [f32]) {
    let d = shape.inputs();
    let mut tape = Tape::default();
    const CHUNK: usize = 4096;
    let mut r0 = 0;
    while r0 < rows {
        let n = CHUNK.min(rows - r0);
        forward(
            shape,
            params,
            &x[r0 * d..(r0 + n) * d],
            n,
            &mut out[r0..r0 + n],
            &mut tape,
        );
        r0 += n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use r4_core::mlp::{HiddenAct, OutputAct};
    use rand::SeedableRng;

    /// `Σ_r c_r out_r` and its gradient by `backward`, against central
    /// differences in f64-accumulated f32 arithmetic, for every activation.
    #[test]
    fn backward_matches_finite_differences_for_every_activation() {
        for (h, o) in [
            (HiddenAct::Relu, OutputAct::Linear),
            (HiddenAct::LeakyRelu, OutputAct::Linear),
            (HiddenAct::Relu, OutputAct::Tanh),
            (HiddenAct::LeakyRelu, OutputAct::Tanh),
            (HiddenAct::Relu, OutputAct::Softplus),
            (HiddenAct::LeakyRelu, OutputAct::Softplus),
        ] {
            let shape = MlpShape::new(3, &[5, 4]).unwrap().with_activations(h, o);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
            let params = init_params(&shape, &mut rng);
            let rows = 7;
            let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
            let c: Vec<f32> = (0..rows).map(|_| rng.random_range(-1.0..1.0)).collect();
            let f = |p: &[f32]| -> f64 {
                let mut out = vec![0.0; rows];
                forward(&shape, p, &x, rows, &mut out, &mut Tape::default());
                out.iter()
                    .zip(&c)
                    .map(|(a, b)| (*a as f64) * (*b as f64))
                    .sum()
            };
            let mut tape = Tape::default();
            let mut out = vec![0.0; rows];
            forward(&shape, &params, &x, rows, &mut out, &mut tape);
            let mut grad = vec![0.0f32; params.len()];
            backward(&shape, &params, &x, &c, &mut tape, &mut grad);
            let step = 1e-3f32;
            for i in 0..params.len() {
                let (mut up, mut down) = (params.clone(), params.clone());
                up[i] += step;
                down[i] -= step;
                let fd = (f(&up) - f(&down)) / (2.0 * step as f64);
                assert!(
                    (fd - grad[i] as f64).abs() <= 2e-3 * (1.0 + fd.abs()),
                    "{h:?} {o:?} parameter {i}: finite difference {fd}, gradient {}",
                    grad[i]
                );
            }
        }
    }
}
