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

/// Evaluates a model and a soft rank, touching the core API.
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

/// Decodes a model file into caller storage and into a fixed-size model,
/// touching the r4-infer API: returns the reward of the zero input.
pub fn load(bytes: &[u8], storage: &mut [f32]) -> Result<f32, r4_infer::InferError> {
    let file = r4_infer::decode(bytes)?;
    let fixed: Reacher = file.to_fixed(0)?;
    let model = file.load_into(storage)?;
    let mut hv = heapless::Vec::<f32, 16>::new();
    let _ = file.load_into_heapless(&mut hv);
    let r = model.reward(&[0.0; 10], &[0.0; 2])?;
    Ok(r + fixed.forward(&[0.0; 12]))
}

#[cfg(feature = "proof")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
