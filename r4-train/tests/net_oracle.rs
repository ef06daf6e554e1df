//! The trainer's batched faer forward and backward passes against r4-core's
//! single-sample reference (`Mlp::forward_with_activations`, `Mlp::backward`).

use r4_core::{Activations, Mlp, param_count};
use r4_train::train::net::{self, Tape};

mod common;
use common::lcg;

fn check<const I: usize, const H: usize, const L: usize, const P: usize>(seed: u64, rows: usize) {
    let mut s = seed;
    let mut m = Mlp::<I, H, L, P>::zeroed();
    m.params.iter_mut().for_each(|p| *p = lcg(&mut s) * 0.6);
    let x: Vec<f32> = (0..rows * I).map(|_| lcg(&mut s) * 2.0).collect();
    let dy: Vec<f32> = (0..rows).map(|_| lcg(&mut s)).collect();
    let shape = Mlp::<I, H, L, P>::shape();

    // Trainer: all rows at once.
    let mut y = vec![0.0f32; rows];
    let mut tape = Tape::default();
    net::forward(&shape, &m.params, &x, rows, &mut y, &mut tape);
    let mut grad = vec![0.0f32; P];
    net::backward(&shape, &m.params, &x, &dy, &mut tape, &mut grad);

    // Reference: one row at a time, gradients summed.
    let mut want = [0.0f32; P];
    let mut acts = Activations::<I, H, L>::new();
    for r in 0..rows {
        let xr: [f32; I] = core::array::from_fn(|j| x[r * I + j]);
        let yr = m.forward_with_activations(&xr, &mut acts);
        assert!(
            (yr - y[r]).abs() <= 1e-5 * (1.0 + yr.abs()),
            "row {r}: reference {yr}, trainer {}",
            y[r]
        );
        m.backward(&acts, dy[r], &mut want);
    }
    for (k, (&g, &w)) in grad.iter().zip(&want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-4 * (1.0 + w.abs()),
            "parameter {k}: reference {w}, trainer {g}"
        );
    }
}

#[test]
fn batched_backward_matches_the_reference_gradient() {
    check::<3, 5, 0, { param_count(3, 5, 0) }>(1, 17);
    check::<4, 6, 1, { param_count(4, 6, 1) }>(2, 33);
    check::<5, 7, 2, { param_count(5, 7, 2) }>(3, 64);
    check::<6, 9, 3, { param_count(6, 9, 3) }>(4, 40);
    check::<12, 32, 4, { param_count(12, 32, 4) }>(5, 25);
}
