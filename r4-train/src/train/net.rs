//! The reward network on the host: batched forward and backward over many
//! time steps with faer matrix products, in r4-core's flat parameter layout
//! (so the trained parameters are the file's parameters, unchanged).

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use r4_core::MlpShape;
use r4_core::mlp::{HiddenAct, OutputAct};
use rand::{Rng, RngExt};

/// Activations of one batched forward pass, kept for the backward pass.
///
/// Every matrix here is column-major (`rows × width`, one contiguous column
/// per unit), so each matrix product runs with the many rows as its long
/// dimension: the products' micro-kernels then tile it exactly, where a
/// row-major layout would put the 100 units there and leave a ragged 4 of
/// them to a mostly empty kernel.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    rows: usize,
    /// The inputs, transposed to column-major.
    xt: Vec<f32>,
    /// Post-activation outputs per hidden layer, column-major.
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

fn col<'a>(data: &'a [f32], rows: usize, cols: usize) -> MatRef<'a, f32> {
    MatRef::from_column_major_slice(&data[..rows * cols], rows, cols)
}

fn col_mut<'a>(data: &'a mut [f32], rows: usize, cols: usize) -> MatMut<'a, f32> {
    MatMut::from_column_major_slice_mut(&mut data[..rows * cols], rows, cols)
}

/// `Σ a_i b_i` in eight lanes (so it vectorises), in f32.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ac, bc) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ar.iter().zip(br) {
        tail += x * y;
    }
    acc.iter().sum::<f32>() + tail
}

/// `Σ a_i` in eight lanes (so it vectorises), in f32.
fn sum(a: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let c = a.chunks_exact(8);
    let tail: f32 = c.remainder().iter().sum();
    for x in c {
        for k in 0..8 {
            acc[k] += x[k];
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `out (rows) = x (rows × d) · params` for the network `shape`, recording
/// activations in `tape`. `x` is already normalised, row-major.
pub fn forward(
    shape: &MlpShape,
    params: &[f32],
    x: &[f32],
    rows: usize,
    out: &mut [f32],
    tape: &mut Tape,
) {
    let d = shape.inputs();
    tape.rows = rows;
    tape.xt.resize(rows * d, 0.0);
    for (r, xr) in x[..rows * d].chunks_exact(d.max(1)).enumerate() {
        for (j, &v) in xr.iter().enumerate() {
            tape.xt[j * rows + r] = v;
        }
    }
    tape.hidden.resize(shape.depth(), Vec::new());
    let act = shape.hidden_act();
    for l in 0..shape.depth() {
        let Some(s) = shape.layer(l) else { break };
        let (w, b) = (
            &params[s.offset..s.bias_offset()],
            &params[s.bias_offset()..s.end()],
        );
        let (prev, cur) = tape.hidden.split_at_mut(l);
        let input: &[f32] = if l == 0 { &tape.xt } else { &prev[l - 1] };
        let h = &mut cur[0];
        h.resize(rows * s.fan_out, 0.0);
        matmul(
            col_mut(h, rows, s.fan_out),
            Accum::Replace,
            col(input, rows, s.fan_in),
            view(w, s.fan_in, s.fan_out),
            1.0f32,
            Par::Seq,
        );
        // Bias and activation in one pass over each unit's column.
        for (hc, &bj) in h.chunks_exact_mut(rows.max(1)).zip(b) {
            match act {
                HiddenAct::Relu => hc.iter_mut().for_each(|v| *v = (*v + bj).max(0.0)),
                act => hc.iter_mut().for_each(|v| *v = act.apply(*v + bj)),
            }
        }
    }
    let Some(s) = shape.layer(shape.depth()) else {
        return;
    };
    let (w, b) = (&params[s.offset..s.bias_offset()], params[s.bias_offset()]);
    let last: &[f32] = if shape.depth() == 0 {
        &tape.xt
    } else {
        &tape.hidden[shape.depth() - 1]
    };
    let out = &mut out[..rows];
    out.iter_mut().for_each(|o| *o = b);
    for (hc, &wj) in last.chunks_exact(rows.max(1)).zip(w) {
        for (o, &v) in out.iter_mut().zip(hc) {
            *o += wj * v;
        }
    }
    let act = shape.output_act();
    if act != OutputAct::Linear {
        out.iter_mut().for_each(|o| *o = act.apply(*o));
        tape.out.clear();
        tape.out.extend_from_slice(out);
    }
}

/// Adds `Σ_r d_out[r] · ∂out[r]/∂θ` to `grad`, for the forward pass in `tape`
/// (which holds that pass's inputs).
pub fn backward(
    shape: &MlpShape,
    params: &[f32],
    d_out: &[f32],
    tape: &mut Tape,
    grad: &mut [f32],
) {
    let rows = tape.rows;
    if rows == 0 {
        return;
    }
    // Through the output activation: d_out ⊙ τ'(pre-activation).
    // The tape's outputs are used once, so they become the scaled gradient.
    let act = shape.output_act();
    let mut through = std::mem::take(&mut tape.out);
    let d_out: &[f32] = if act == OutputAct::Linear {
        &d_out[..rows]
    } else {
        for (t, &d) in through.iter_mut().zip(&d_out[..rows]) {
            *t = d * act.derivative_from_output(*t);
        }
        &through
    };
    let depth = shape.depth();
    let Some(s) = shape.layer(depth) else { return };
    let xt = std::mem::take(&mut tape.xt);
    let last: &[f32] = if depth == 0 {
        &xt
    } else {
        &tape.hidden[depth - 1]
    };
    // Output layer: g_w = lastᵀ d_out, g_b = Σ d_out.
    {
        let (gw, gb) = grad[s.offset..s.end()].split_at_mut(s.fan_in);
        for (g, hc) in gw.iter_mut().zip(last.chunks_exact(rows)) {
            *g += dot(hc, d_out);
        }
        gb[0] += sum(d_out);
    }
    if depth > 0 {
        // delta = (d_out w_outᵀ) ⊙ σ'(h), column by column.
        let hidden_act = shape.hidden_act();
        let w_out = &params[s.offset..s.bias_offset()];
        let width = s.fan_in;
        let mut delta = std::mem::take(&mut tape.delta);
        delta.resize(rows * width, 0.0);
        for ((dc, hc), &wj) in delta
            .chunks_exact_mut(rows)
            .zip(last.chunks_exact(rows))
            .zip(w_out)
        {
            first_delta(hidden_act, dc, hc, d_out, wj);
        }
        let mut prev = std::mem::take(&mut tape.delta_prev);
        for l in (0..depth).rev() {
            let Some(s) = shape.layer(l) else { break };
            let input: &[f32] = if l == 0 { &xt } else { &tape.hidden[l - 1] };
            {
                let (gw, gb) = grad[s.offset..s.end()].split_at_mut(s.fan_in * s.fan_out);
                matmul(
                    MatMut::from_row_major_slice_mut(gw, s.fan_in, s.fan_out),
                    Accum::Add,
                    col(input, rows, s.fan_in).transpose(),
                    col(&delta, rows, s.fan_out),
                    1.0f32,
                    Par::Seq,
                );
                for (g, dc) in gb.iter_mut().zip(delta.chunks_exact(rows)) {
                    *g += sum(dc);
                }
            }
            if l == 0 {
                break;
            }
            // delta_prev = (delta Wᵀ) ⊙ σ'(input)
            prev.resize(rows * s.fan_in, 0.0);
            let w = &params[s.offset..s.bias_offset()];
            matmul(
                col_mut(&mut prev, rows, s.fan_in),
                Accum::Replace,
                col(&delta, rows, s.fan_out),
                view(w, s.fan_in, s.fan_out).transpose(),
                1.0f32,
                Par::Seq,
            );
            for (pc, hc) in prev.chunks_exact_mut(rows).zip(input.chunks_exact(rows)) {
                mask(hidden_act, pc, hc);
            }
            std::mem::swap(&mut delta, &mut prev);
        }
        tape.delta = delta;
        tape.delta_prev = prev;
    }
    tape.xt = xt;
    tape.out = through;
}

/// `d = (g · w) ⊙ σ'(h)`: the first deltas below the output, one column.
fn first_delta(act: HiddenAct, d: &mut [f32], h: &[f32], g: &[f32], w: f32) {
    // Branch-free so it vectorises.
    match act {
        HiddenAct::Relu => {
            for ((dv, &hv), &gv) in d.iter_mut().zip(h).zip(g) {
                *dv = if hv > 0.0 { gv * w } else { 0.0 };
            }
        }
        act => {
            for ((dv, &hv), &gv) in d.iter_mut().zip(h).zip(g) {
                *dv = act.derivative_from_output(hv) * (gv * w);
            }
        }
    }
}

/// `d ⊙= σ'(h)`, one column.
fn mask(act: HiddenAct, d: &mut [f32], h: &[f32]) {
    match act {
        HiddenAct::Relu => {
            for (dv, &hv) in d.iter_mut().zip(h) {
                *dv = if hv > 0.0 { *dv } else { 0.0 };
            }
        }
        act => {
            for (dv, &hv) in d.iter_mut().zip(h) {
                *dv *= act.derivative_from_output(hv);
            }
        }
    }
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
            backward(&shape, &params, &c, &mut tape, &mut grad);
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
