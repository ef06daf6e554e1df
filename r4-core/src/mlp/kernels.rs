//! The arithmetic of a forward pass, shared by every front end: the dense
//! layer with its activation, the output dot product and activation, input
//! normalisation, and the one layer walk that strings them together.

use super::{HiddenAct, MlpShape, OutputAct};

const BLOCK: usize = 32;

/// How a kernel forms `acc + x * w`: [`Exact`] rounds the product and the
/// sum separately (the bit-identical path every build shares); a host-side
/// caller may supply a fused multiply-add (one rounding, faster where the
/// CPU has FMA, and not bit-identical to [`Exact`]).
pub trait MulAdd {
    /// `acc + x * w`.
    fn mul_add(acc: f32, x: f32, w: f32) -> f32;
}

/// `acc + x * w` with two roundings: the reference arithmetic.
#[derive(Debug, Clone, Copy)]
pub struct Exact;

impl MulAdd for Exact {
    #[inline(always)]
    fn mul_add(acc: f32, x: f32, w: f32) -> f32 {
        acc + x * w
    }
}

/// `out[k] = act(b[k] + Σ_j x[j] * w[j * n_out + k])`, summing `j` in order.
#[inline(always)]
pub(crate) fn dense(x: &[f32], w: &[f32], b: &[f32], out: &mut [f32], act: HiddenAct) {
    let n_out = b.len();
    let mut c0 = 0;
    while c0 + BLOCK <= n_out {
        dense_block::<BLOCK>(x, w, b, out, n_out, c0, act);
        c0 += BLOCK;
    }
    while c0 + 8 <= n_out {
        dense_block::<8>(x, w, b, out, n_out, c0, act);
        c0 += 8;
    }
    while c0 < n_out {
        dense_block::<1>(x, w, b, out, n_out, c0, act);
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
    act: HiddenAct,
) {
    let mut acc = [0.0f32; C];
    acc.copy_from_slice(&b[c0..c0 + C]);
    for (j, &xj) in x.iter().enumerate() {
        let row = &w[j * n_out + c0..j * n_out + c0 + C];
        for k in 0..C {
            acc[k] += xj * row[k];
        }
    }
    act.apply_all(&mut acc);
    out[c0..c0 + C].copy_from_slice(&acc);
}

/// `R` rows of [`dense`] at once: row `r` reads `x[r * stride..][..n_in]`
/// and writes `out[r * stride..][..n_out]`. Each weight row segment loaded
/// serves every row of the block, and each output is summed in the same
/// order as [`dense`] (bias first, then `j` ascending), so the bits are those
/// of `R` calls of [`dense`], for every `R` and block width `C`.
///
/// The outputs go in blocks of `C`, then of 64, 32 and 8 (where narrower
/// than `C`), then the last `n_out mod 8`. A sum is a chain of `n_in`
/// dependent additions, so a narrow block on its own waits out the adder's
/// latency at every step; the ladder keeps the blocks wide, and for one row
/// (where no other rows' chains fill the gaps) the last `n_out mod 8`
/// outputs are computed as the last 8 outputs, in the same pass as the last
/// block. Outputs computed twice get the same bits both times.
#[inline(always)]
pub(crate) fn dense_rows<M: MulAdd, const R: usize, const C: usize>(
    x: &[f32],
    n_in: usize,
    w: &[f32],
    b: &[f32],
    out: &mut [f32],
    stride: usize,
    act: HiddenAct,
) {
    const { assert!(C > 0, "a block holds at least one output") };
    let n_out = b.len();
    // What the blocks cover: every rung below C is a multiple of 8 (or C
    // itself is at most 8), so fewer than 8 outputs are left over.
    let wide = n_out / C * C;
    let tail_at = if C > 8 {
        wide + (n_out - wide) / 8 * 8
    } else {
        wide
    };
    // One row with a tail and at least 8 outputs: the last block takes the
    // last 8 outputs along (there is a block, since fewer than 8 are left
    // over).
    let fuse = R == 1 && tail_at < n_out && n_out >= 8;
    let args = (x, n_in, w, b, stride, act);
    let mut c0 = 0;
    // Blocks of `W` outputs from `c0` while they fit before `tail_at`.
    macro_rules! rung {
        ($w:tt) => {
            let end = c0 + (tail_at - c0) / $w * $w;
            while c0 < end {
                block::<M, R, $w>(args, out, c0, fuse && c0 + $w == tail_at);
                c0 += $w;
            }
        };
    }
    rung!(C);
    if C > 64 {
        rung!(64);
    }
    if C > 32 {
        rung!(32);
    }
    if C > 8 {
        rung!(8);
    }
    if tail_at < n_out && !fuse {
        macro_rules! tail {
            ($t:literal) => {
                rows_block::<M, R, 0, $t>(args, out, 0, tail_at)
            };
        }
        match n_out - tail_at {
            1 => tail!(1),
            2 => tail!(2),
            3 => tail!(3),
            4 => tail!(4),
            5 => tail!(5),
            6 => tail!(6),
            _ => tail!(7),
        }
    }
}

/// What every block of one layer shares: input rows, fan-in, weights,
/// biases, row stride and activation.
type LayerArgs<'a> = (&'a [f32], usize, &'a [f32], &'a [f32], usize, HiddenAct);

/// The `C` outputs from `c0`, with the last 8 outputs in the same pass
/// where `with_last_8`.
#[inline(always)]
fn block<M: MulAdd, const R: usize, const C: usize>(
    args: LayerArgs<'_>,
    out: &mut [f32],
    c0: usize,
    with_last_8: bool,
) {
    if with_last_8 {
        rows_block::<M, R, C, 8>(args, out, c0, args.3.len() - 8);
    } else {
        rows_block::<M, R, C, 0>(args, out, c0, 0);
    }
}

/// The `C` outputs from `c0` and the `T` outputs from `t0` of `R` rows, in
/// one pass over the inputs.
#[inline(always)]
fn rows_block<M: MulAdd, const R: usize, const C: usize, const T: usize>(
    (x, n_in, w, b, stride, act): LayerArgs<'_>,
    out: &mut [f32],
    c0: usize,
    t0: usize,
) {
    let n_out = b.len();
    if R == 0 || c0 + C > n_out || t0 + T > n_out || x.len() < (R - 1) * stride + n_in {
        return;
    }
    let xr: [&[f32]; R] = core::array::from_fn(|r| &x[r * stride..r * stride + n_in]);
    let mut acc = [[0.0f32; C]; R];
    let mut tacc = [[0.0f32; T]; R];
    for a in acc.iter_mut() {
        a.copy_from_slice(&b[c0..c0 + C]);
    }
    for t in tacc.iter_mut() {
        t.copy_from_slice(&b[t0..t0 + T]);
    }
    for j in 0..n_in {
        let row: &[f32; C] = match w[j * n_out + c0..j * n_out + c0 + C].try_into() {
            Ok(r) => r,
            Err(_) => return,
        };
        let trow: &[f32; T] = if T == 0 {
            &[0.0; T]
        } else {
            match w[j * n_out + t0..j * n_out + t0 + T].try_into() {
                Ok(r) => r,
                Err(_) => return,
            }
        };
        for r in 0..R {
            let xj = xr[r][j];
            for k in 0..C {
                acc[r][k] = M::mul_add(acc[r][k], xj, row[k]);
            }
            for k in 0..T {
                tacc[r][k] = M::mul_add(tacc[r][k], xj, trow[k]);
            }
        }
    }
    for (r, a) in acc.iter_mut().enumerate() {
        act.apply_all(a);
        out[r * stride + c0..r * stride + c0 + C].copy_from_slice(a);
    }
    for (r, t) in tacc.iter_mut().enumerate() {
        act.apply_all(t);
        out[r * stride + t0..r * stride + t0 + T].copy_from_slice(t);
    }
}

/// `R` rows of [`walk`] on a runtime shape: row `r`'s normalised input is
/// `b[r * stride..][..inputs]`, `a` and `b` hold at least `R * stride`
/// floats (`stride` at least the widest layer), and `out[r]` receives row
/// `r`'s output, with the bits of [`walk`].
#[inline(always)]
pub(crate) fn walk_rows<M: MulAdd, const R: usize, const C: usize>(
    shape: &MlpShape,
    params: &[f32],
    a: &mut [f32],
    b: &mut [f32],
    stride: usize,
    output_scale: f32,
    out: &mut [f32; R],
) {
    let n_in = shape.inputs();
    let hidden = shape.hidden();
    let act = shape.hidden_act();
    let out_act = shape.output_act();
    let mut offset = 0;
    let mut fan_in = n_in;
    for (l, &fan_out) in hidden.iter().enumerate() {
        let w = &params[offset..offset + fan_in * fan_out];
        let bias = &params[offset + fan_in * fan_out..offset + fan_in * fan_out + fan_out];
        // Layer 0 reads b and writes a, layer 1 reads a and writes b, ...
        if l % 2 == 0 {
            dense_rows::<M, R, C>(b, fan_in, w, bias, a, stride, act);
        } else {
            dense_rows::<M, R, C>(a, fan_in, w, bias, b, stride, act);
        }
        offset += fan_in * fan_out + fan_out;
        fan_in = fan_out;
    }
    let h: &[f32] = if hidden.len() % 2 == 1 { a } else { b };
    for (r, o) in out.iter_mut().enumerate() {
        *o = output::<M>(
            &h[r * stride..r * stride + fan_in],
            &params[offset..],
            out_act,
            output_scale,
        );
    }
}

/// The output layer on the last hidden layer `h` (or the input of a linear
/// model): `output_scale * τ(w · h + b)`, with `w` and `b` the first
/// `h.len() + 1` values of `params`.
#[inline(always)]
fn output<M: MulAdd>(h: &[f32], params: &[f32], act: OutputAct, output_scale: f32) -> f32 {
    let n = h.len();
    output_scale * act.apply(dot_out_with::<M>(h, &params[..n], params[n]))
}

/// `b + w · x` with the documented eight-way partial sums, with the
/// multiply-add `M`.
#[inline(always)]
pub(crate) fn dot_out_with<M: MulAdd>(x: &[f32], w: &[f32], b: f32) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut xc = x.chunks_exact(8);
    let mut wc = w.chunks_exact(8);
    for (xs, ws) in (&mut xc).zip(&mut wc) {
        for k in 0..8 {
            acc[k] = M::mul_add(acc[k], xs[k], ws[k]);
        }
    }
    for (k, (xv, wv)) in xc.remainder().iter().zip(wc.remainder()).enumerate() {
        acc[k] = M::mul_add(acc[k], *xv, *wv);
    }
    (((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))) + b
}

#[inline(always)]
pub(crate) fn normalize(x: &[f32], mean: &[f32], inv_std: &[f32], out: &mut [f32]) {
    for (((o, &xv), &m), &s) in out.iter_mut().zip(x).zip(mean).zip(inv_std) {
        *o = (xv - m) * s;
    }
}

/// The layer sizes a walk needs: a runtime [`MlpShape`], or [`Uniform`]
/// sizes known at compile time (so the fixed-size model's loops keep
/// constant trip counts after inlining).
pub(crate) trait Layout: Copy {
    /// Inputs of the first layer.
    fn inputs(self) -> usize;
    /// Hidden layers.
    fn depth(self) -> usize;
    /// Width of hidden layer `l < depth()`.
    fn width(self, l: usize) -> usize;
    /// The hidden activation.
    fn hidden_act(self) -> HiddenAct;
    /// The output activation.
    fn output_act(self) -> OutputAct;
}

impl Layout for &MlpShape {
    #[inline(always)]
    fn inputs(self) -> usize {
        MlpShape::inputs(self)
    }
    #[inline(always)]
    fn depth(self) -> usize {
        MlpShape::depth(self)
    }
    #[inline(always)]
    fn width(self, l: usize) -> usize {
        self.hidden()[l]
    }
    #[inline(always)]
    fn hidden_act(self) -> HiddenAct {
        MlpShape::hidden_act(self)
    }
    #[inline(always)]
    fn output_act(self) -> OutputAct {
        MlpShape::output_act(self)
    }
}

/// `L` ReLU hidden layers of width `H` after `I` inputs, then the output
/// activation it holds.
#[derive(Clone, Copy)]
pub(crate) struct Uniform<const I: usize, const H: usize, const L: usize>(pub(crate) OutputAct);

impl<const I: usize, const H: usize, const L: usize> Layout for Uniform<I, H, L> {
    #[inline(always)]
    fn inputs(self) -> usize {
        I
    }
    #[inline(always)]
    fn depth(self) -> usize {
        L
    }
    #[inline(always)]
    fn width(self, _: usize) -> usize {
        H
    }
    #[inline(always)]
    fn hidden_act(self) -> HiddenAct {
        HiddenAct::Relu
    }
    #[inline(always)]
    fn output_act(self) -> OutputAct {
        self.0
    }
}

/// The forward pass from a normalised input: hidden layers ping-pong between
/// `a` and `b` (each at least as wide as the widest hidden layer), then the
/// output `output_scale * τ(w_out · h + b_out)` (τ the shape's output
/// activation).
///
/// The input is `x` when given, else `b[..shape.inputs()]` (so a caller with
/// two equal buffers needs no third for the input). `record(l, h)` sees each
/// hidden layer's post-activation output. Every front end computes through here, so
/// their bits agree.
#[inline(always)]
pub(crate) fn walk(
    shape: impl Layout,
    params: &[f32],
    x: Option<&[f32]>,
    a: &mut [f32],
    b: &mut [f32],
    output_scale: f32,
    mut record: impl FnMut(usize, &[f32]),
) -> f32 {
    let n_in = shape.inputs();
    let input: &[f32] = match x {
        Some(x) => x,
        None => &b[..n_in],
    };
    let (act, out_act) = (shape.hidden_act(), shape.output_act());
    if shape.depth() == 0 {
        return output::<Exact>(&input[..n_in], params, out_act, output_scale);
    }
    // The first layer apart: its fan-in is the input size, the others' the
    // hidden width (constant for fixed-size models).
    let fan_out = shape.width(0);
    dense(
        &input[..n_in],
        &params[..n_in * fan_out],
        &params[n_in * fan_out..n_in * fan_out + fan_out],
        &mut a[..fan_out],
        act,
    );
    record(0, &a[..fan_out]);
    let mut offset = n_in * fan_out + fan_out;
    let mut fan_in = fan_out;
    for l in 1..shape.depth() {
        let fan_out = shape.width(l);
        let w = &params[offset..offset + fan_in * fan_out];
        let bias = &params[offset + fan_in * fan_out..offset + fan_in * fan_out + fan_out];
        if l % 2 == 0 {
            dense(&b[..fan_in], w, bias, &mut a[..fan_out], act);
            record(l, &a[..fan_out]);
        } else {
            dense(&a[..fan_in], w, bias, &mut b[..fan_out], act);
            record(l, &b[..fan_out]);
        }
        offset += fan_in * fan_out + fan_out;
        fan_in = fan_out;
    }
    let h = if shape.depth() % 2 == 1 {
        &a[..fan_in]
    } else {
        &b[..fan_in]
    };
    output::<Exact>(h, &params[offset..], out_act, output_scale)
}

/// Calls `f` with two scratch buffers of at least `width` floats (at most
/// [`MAX_WIDTH`](super::MAX_WIDTH)), which live in a frame of their own sized
/// to the next power of two from 64: the stack a call takes follows the
/// model's width, and only the arm taken holds any.
#[inline(always)]
pub fn with_scratch<R>(width: usize, f: impl FnOnce(&mut [f32], &mut [f32]) -> R) -> R {
    match width {
        0..=64 => scratch::<64, R>(f),
        65..=128 => scratch::<128, R>(f),
        129..=256 => scratch::<256, R>(f),
        257..=512 => scratch::<512, R>(f),
        _ => scratch::<{ super::MAX_WIDTH }, R>(f),
    }
}

#[inline(never)]
fn scratch<const W: usize, R>(f: impl FnOnce(&mut [f32], &mut [f32]) -> R) -> R {
    let mut a = [0.0f32; W];
    let mut b = [0.0f32; W];
    f(&mut a, &mut b)
}
