//! A model file in other forms, for toolchains that do not read `.r4`:
//! an ONNX graph ([`onnx`]), the file's bytes as a C array ([`c_array`]) for
//! firmware without a file system, and the weights as numpy arrays
//! ([`weights_npz`]).
//!
//! ```text
//! model.r4 ─> r4_infer::Model ─┬─> onnx::encode     ─> model.onnx (Sub/Mul normalisation, Gemm/Relu or LeakyRelu (and Tanh) per member, mean, scale, shift)
//!                              ├─> c_array::encode  ─> model.h     (const bytes + length, 16-byte aligned)
//!                              └─> weights_npz      ─> model.npz   (mean, inv_std, m{k}_w{l}, m{k}_b{l}, ...)
//! ```

pub mod c_array;
pub mod onnx;
mod weights;

pub use weights::{weight_arrays, weights_npz};

/// One layer: fan-in, fan-out, `W` (`fan_in × fan_out`, row-major) and `b`.
pub(crate) type Layer<'m> = (usize, usize, &'m [f32], &'m [f32]);

/// The layers of member `k`.
pub(crate) fn member_layers<'m>(
    model: &r4_infer::Model<'m>,
    k: usize,
) -> Result<Vec<Layer<'m>>, r4_infer::InferError> {
    let shape = model.spec().shape()?;
    let p = model.member_params(k)?;
    Ok((0..shape.num_layers())
        .filter_map(|l| shape.layer(l))
        .map(|s| {
            (
                s.fan_in,
                s.fan_out,
                &p[s.offset..s.bias_offset()],
                &p[s.bias_offset()..s.end()],
            )
        })
        .collect())
}
