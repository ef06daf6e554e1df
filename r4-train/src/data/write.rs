//! Writing `.npy` and `.npz` files (numpy's formats), atomically.

use std::io::{self, Write};
use std::path::Path;

use super::Dataset;
use super::npy::{encode_f32, encode_f64, encode_i64};

/// Writes `ds` as an `.npz` in the layout [`crate::data`] reads (padded to the
/// horizon, `np.savez_compressed` style), with `thresholds` when given.
/// Unrated data ([`Dataset::is_rated`] false) is written without a `rating`
/// array, so it loads back unrated rather than as one class.
pub fn write_dataset_npz(path: &Path, ds: &Dataset, thresholds: &[f64]) -> io::Result<()> {
    let (n, h) = (ds.len(), ds.horizon.max(1));
    let mut obs = vec![0.0f32; n * h * ds.obs_dim];
    let mut act = vec![0.0f32; n * h * ds.act_dim];
    for i in 0..n {
        let (a, b) = (ds.offsets[i], ds.offsets[i + 1]);
        obs[i * h * ds.obs_dim..(i * h + b - a) * ds.obs_dim]
            .copy_from_slice(&ds.obs[a * ds.obs_dim..b * ds.obs_dim]);
        act[i * h * ds.act_dim..(i * h + b - a) * ds.act_dim]
            .copy_from_slice(&ds.act[a * ds.act_dim..b * ds.act_dim]);
    }
    let lens: Vec<i64> = (0..n).map(|i| ds.traj_len(i) as i64).collect();
    let ratings: Vec<i64> = ds.ratings.iter().map(|&r| r as i64).collect();
    let (n64, h64) = (n as u64, h as u64);
    let mut members = vec![
        ("obs", encode_f32(&[n64, h64, ds.obs_dim as u64], &obs)),
        ("act", encode_f32(&[n64, h64, ds.act_dim as u64], &act)),
        ("len", encode_i64(&[n64], &lens)),
    ];
    if ds.is_rated() {
        members.push(("rating", encode_i64(&[n64], &ratings)));
    }
    if let Some(tr) = &ds.true_return {
        members.push(("true_return", encode_f64(&[n64], tr)));
    }
    members.push((
        "thresholds",
        encode_f64(&[thresholds.len() as u64], thresholds),
    ));
    r4_infer::write_atomic(path, |f| {
        let mut z = zip::ZipWriter::new(f);
        let opts =
            zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in &members {
            z.start_file(format!("{name}.npy"), opts)
                .map_err(io::Error::other)?;
            z.write_all(bytes)?;
        }
        z.finish().map_err(io::Error::other)?;
        Ok(())
    })
}

/// The bytes of a float32 `.npy` of `shape` (row-major values).
pub fn encode_npy_f32(shape: &[u64], v: &[f32]) -> Vec<u8> {
    encode_f32(shape, v)
}

/// The bytes of a float64 `.npy` of `shape` (row-major values).
pub fn encode_npy_f64(shape: &[u64], v: &[f64]) -> Vec<u8> {
    encode_f64(shape, v)
}

/// Writes a float32 `.npy` of the given shape (row-major).
pub fn write_npy_f32(path: &Path, shape: &[u64], data: &[f32]) -> io::Result<()> {
    let bytes = encode_f32(shape, data);
    r4_infer::write_atomic(path, |f| f.write_all(&bytes))
}
