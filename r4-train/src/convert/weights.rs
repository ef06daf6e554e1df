//! The weights as numpy arrays.

use std::io::{self, Write};
use std::path::Path;

use r4_infer::{Activation, InferError, Model, OutputActivation};

use super::member_layers;
use crate::data::{encode_npy_f32, encode_npy_f64};

/// The arrays of [`weights_npz`]: `(name, shape, values)`.
///
/// `mean`, `inv_std` `[D]` (inputs are `(x − mean) · inv_std` with
/// `x = [s, a]`, or `s` for state-only models), `output_scale`,
/// `output_shift`, `gamma` `[]`, the activations as numbers:
/// `negative_slope` `[]` (the hidden activation is `max(h, 0) +
/// negative_slope · min(h, 0)`: 0 for ReLU, 0.01 for leaky ReLU) and
/// `tanh_output` `[]` (1 when `f_k` ends in `tanh`, else 0), `softplus_output`
/// `[]` (1 when it ends in `softplus`, `ln(1 + e^x)`, else 0), and per member
/// `k` and layer `l` `m{k}_w{l}` `[fan_in, fan_out]` and `m{k}_b{l}`
/// `[fan_out]` (the hidden activation between layers):
/// `r = output_scale · mean_k(f_k(z)) + output_shift`.
#[allow(clippy::type_complexity)]
pub fn weight_arrays(model: &Model<'_>) -> Result<Vec<(String, Vec<u64>, Vec<f64>)>, InferError> {
    let spec = model.spec();
    let (mean, inv) = model.normalization();
    let f = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
    let mut out = vec![
        ("mean".to_string(), vec![mean.len() as u64], f(mean)),
        ("inv_std".to_string(), vec![inv.len() as u64], f(inv)),
        (
            "output_scale".to_string(),
            vec![],
            vec![spec.output_scale as f64],
        ),
        (
            "output_shift".to_string(),
            vec![],
            vec![spec.output_shift as f64],
        ),
        ("gamma".to_string(), vec![], vec![spec.gamma]),
        (
            "negative_slope".to_string(),
            vec![],
            vec![match spec.activation {
                Activation::LeakyRelu => r4_infer::r4_core::mlp::LEAKY_SLOPE as f64,
                _ => 0.0,
            }],
        ),
        (
            "tanh_output".to_string(),
            vec![],
            vec![(spec.output_activation == OutputActivation::Tanh) as u8 as f64],
        ),
        (
            "softplus_output".to_string(),
            vec![],
            vec![(spec.output_activation == OutputActivation::Softplus) as u8 as f64],
        ),
    ];
    for k in 0..model.members() {
        for (l, (fi, fo, w, b)) in member_layers(model, k)?.into_iter().enumerate() {
            out.push((format!("m{k}_w{l}"), vec![fi as u64, fo as u64], f(w)));
            out.push((format!("m{k}_b{l}"), vec![fo as u64], f(b)));
        }
    }
    Ok(out)
}

/// Writes the weights as an `.npz` (float32 arrays, `gamma` float64),
/// atomically.
pub fn weights_npz(model: &Model<'_>, path: &Path) -> io::Result<()> {
    let arrays = weight_arrays(model).map_err(io::Error::other)?;
    r4_infer::write_atomic(path, |file| {
        let mut z = zip::ZipWriter::new(file);
        let opts =
            zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, shape, v) in &arrays {
            let bytes = if name == "gamma" {
                encode_npy_f64(shape, v)
            } else {
                let v32: Vec<f32> = v.iter().map(|&x| x as f32).collect();
                encode_npy_f32(shape, &v32)
            };
            z.start_file(format!("{name}.npy"), opts)
                .map_err(io::Error::other)?;
            z.write_all(&bytes)?;
        }
        z.finish().map_err(io::Error::other)?;
        Ok(())
    })
}
