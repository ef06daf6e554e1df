//! Uses every embedded crate of r4 from a `#![no_std]` crate.
//!
//! Run `cargo check -p r4-nostd-check --features proof` on its own: the
//! `proof` feature installs a panic handler, which clashes with std's if any
//! dependency pulls std in.
#![no_std]
#![deny(missing_docs)]

use r4_core::softrank::{Pav, Regularization, SoftRanker};
use r4_core::{Mlp, param_count};

/// A reward model of the size of the Reacher task.
pub type Reacher = Mlp<12, 100, 2, { param_count(12, 100, 2) }>;

/// Evaluates a model and a soft rank, touching the embedded API.
pub fn touch(model: &Reacher, x: &[f32; 12]) -> f32 {
    let r = model.forward(x);
    let mut op = match Pav::<4>::new(1.0, Regularization::L2) {
        Ok(op) => op,
        Err(_) => return r,
    };
    let mut ranks = [0.0f64; 4];
    let _ = op.ranks(&[r as f64, 0.0, 1.0, 2.0], &mut ranks);
    r + ranks[0] as f32
}

#[cfg(feature = "proof")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
