//! Helpers shared by the C ABI's tests and benchmarks.
#![allow(dead_code)]

/// An encoded 10-obs, 2-act model with `hidden` layers and `members`
/// members: weights from a fixed LCG in `±weight_scale / 2`, every input's
/// normalisation `(x - mean) * inv_std`.
pub fn model_bytes(
    hidden: &[u32],
    members: u32,
    weight_scale: f32,
    mean: f32,
    inv_std: f32,
) -> Vec<u8> {
    let mut spec = r4_infer::ModelSpec::new(10, 2, true, hidden).unwrap();
    spec.members = members;
    let d = spec.input_dim();
    let p = spec.params_per_member().unwrap() * members as usize;
    let mut s = 7u32;
    let params: Vec<f32> = (0..p)
        .map(|_| {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * weight_scale
        })
        .collect();
    let (mean, inv) = (vec![mean; d], vec![inv_std; d]);
    r4_infer::encode(&r4_infer::ModelParts {
        spec,
        input_mean: &mean,
        input_inv_std: &inv,
        params: &params,
    })
    .unwrap()
}
