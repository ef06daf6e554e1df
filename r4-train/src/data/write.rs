//! Writing `.npy` and `.npz` files (numpy's formats), atomically.

use std::io::{self, Write};
use std::path::Path;

use npyz::WriterBuilder;

use super::Dataset;

fn write_array<T: npyz::Serialize + npyz::AutoSerialize + Copy, W: Write + io::Seek>(
    npz: &mut npyz::npz::NpzWriter<W>,
    name: &str,
    shape: &[u64],
    data: &[T],
) -> io::Result<()> {
    let opts =
        zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut w = npz
        .array::<T>(name, opts)?
        .default_dtype()
        .shape(shape)
        .begin_nd()?;
    w.extend(data.iter().copied())?;
    w.finish()
}

/// Writes `ds` as an `.npz` in the layout [`crate::data`] reads (padded to the
/// horizon, `np.savez_compressed` style), with `thresholds` when given.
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
    r4_infer::write_atomic(path, |f| {
        let mut npz = npyz::npz::NpzWriter::new(f);
        write_array(
            &mut npz,
            "obs",
            &[n as u64, h as u64, ds.obs_dim as u64],
            &obs,
        )?;
        write_array(
            &mut npz,
            "act",
            &[n as u64, h as u64, ds.act_dim as u64],
            &act,
        )?;
        write_array(&mut npz, "len", &[n as u64], &lens)?;
        write_array(&mut npz, "rating", &[n as u64], &ratings)?;
        if let Some(tr) = &ds.true_return {
            write_array(&mut npz, "true_return", &[n as u64], tr)?;
        }
        write_array(
            &mut npz,
            "thresholds",
            &[thresholds.len() as u64],
            thresholds,
        )?;
        npz.zip_writer().finish().map_err(io::Error::other)?;
        Ok(())
    })
}

/// Writes a float32 `.npy` of the given shape (row-major).
pub fn write_npy_f32(path: &Path, shape: &[u64], data: &[f32]) -> io::Result<()> {
    r4_infer::write_atomic(path, |f| {
        let mut buf = io::BufWriter::new(f);
        {
            let mut w = npyz::WriteOptions::new()
                .default_dtype()
                .shape(shape)
                .writer(&mut buf)
                .begin_nd()?;
            w.extend(data.iter().copied())?;
            w.finish()?;
        }
        buf.flush()
    })
}
