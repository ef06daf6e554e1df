//! Reading `.npz` files (see [the data module](super)) with bounded work:
//! every member's header is read and checked against the other arrays and
//! against [`LoadOptions::max_input_bytes`] before any data is decompressed;
//! `obs` and `act` are decoded straight into the flat layout (padding
//! skipped, C or Fortran order), so one decoded copy exists; every member is
//! read to its end, so the archive's CRC-32 is verified.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::npy::{Header, Values, read_header};
use super::{DataError, Dataset, LoadOptions};

type Archive = zip::ZipArchive<File>;

fn member_name(zip: &Archive, name: &str) -> Option<String> {
    let with = format!("{name}.npy");
    zip.file_names()
        .find(|n| *n == with || *n == name)
        .map(str::to_owned)
}

/// The header of array `name` (and its declared uncompressed size), or
/// `None` when the archive has no such array.
fn header(zip: &mut Archive, file: &Path, name: &str) -> Result<Option<Header>, DataError> {
    let Some(member) = member_name(zip, name) else {
        return Ok(None);
    };
    let bad = |m: String| DataError::new(file, format!("array {name:?}: {m}"));
    let mut f = zip.by_name(&member).map_err(|e| bad(e.to_string()))?;
    let declared = f.size();
    let h = read_header(&mut f).map_err(bad)?;
    let total = h
        .data_bytes()
        .and_then(|b| b.checked_add(h.header_bytes))
        .unwrap_or(u64::MAX);
    if declared != total {
        return Err(bad(format!(
            "the archive declares {declared} bytes, but shape {:?} of {}-byte values needs {total}",
            h.shape, h.dtype.size
        )));
    }
    Ok(Some(h))
}

/// Streams the values of array `name` into `sink(position, value)` in
/// storage order, then checks that the member ends there (and its CRC).
fn read_values(
    zip: &mut Archive,
    file: &Path,
    name: &str,
    mut sink: impl FnMut(&mut Values<&mut zip::read::ZipFile<'_>>) -> std::io::Result<()>,
) -> Result<(), DataError> {
    let bad = |m: String| DataError::new(file, format!("array {name:?}: {m}"));
    let member = member_name(zip, name).ok_or_else(|| bad("missing".into()))?;
    let mut f = zip.by_name(&member).map_err(|e| bad(e.to_string()))?;
    let h = read_header(&mut f).map_err(bad)?;
    let mut values = Values::new(&mut f, &h);
    sink(&mut values).map_err(|e| bad(format!("cannot read its values: {e}")))?;
    let rest = values.into_inner();
    let mut tail = [0u8; 64];
    match rest.read(&mut tail) {
        Ok(0) => Ok(()),
        Ok(_) => Err(bad("bytes after the values".into())),
        Err(e) => Err(bad(format!("{e} (the archive is corrupt)"))),
    }
}

/// The values of a 1-D array of `n` entries.
fn vector(zip: &mut Archive, file: &Path, name: &str, n: usize) -> Result<Vec<f64>, DataError> {
    let mut out = Vec::with_capacity(n);
    read_values(zip, file, name, |v| {
        for _ in 0..n {
            out.push(v.next_value()?);
        }
        Ok(())
    })?;
    Ok(out)
}

fn as_int(x: f64, file: &Path, name: &str, i: usize) -> Result<i64, DataError> {
    if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.0e15 {
        Ok(x as i64)
    } else {
        Err(DataError::new(file, format!("array {name:?} holds {x}, not an integer")).at(i, None))
    }
}

/// Reads the `[N, H, dim]` array `name` into the flat layout given by `lens`
/// and `offsets` (steps `t >= lens[i]` skipped).
fn steps(
    zip: &mut Archive,
    file: &Path,
    name: &str,
    h: &Header,
    lens: &[usize],
    offsets: &[usize],
) -> Result<Vec<f32>, DataError> {
    let (n, hor, d) = (
        h.shape[0] as usize,
        h.shape[1] as usize,
        h.shape[2] as usize,
    );
    let total = *offsets.last().unwrap_or(&0);
    let mut out = vec![0.0f32; total * d];
    read_values(zip, file, name, |v| {
        if h.fortran {
            for k in 0..d {
                for t in 0..hor {
                    for i in 0..n {
                        let x = v.next_value()?;
                        if t < lens[i] {
                            out[(offsets[i] + t) * d + k] = x as f32;
                        }
                    }
                }
            }
        } else {
            for i in 0..n {
                for t in 0..hor {
                    for k in 0..d {
                        let x = v.next_value()?;
                        if t < lens[i] {
                            out[(offsets[i] + t) * d + k] = x as f32;
                        }
                    }
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}

/// Loads an `.npz` file (see [the data module](super)) with the default
/// [`LoadOptions`].
pub fn load_npz(path: &Path) -> Result<Dataset, DataError> {
    load_npz_with(path, &LoadOptions::default())
}

/// Loads an `.npz` file with the given limits.
pub fn load_npz_with(path: &Path, opts: &LoadOptions) -> Result<Dataset, DataError> {
    let file = super::open_bounded(path, opts)?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| DataError::new(path, format!("cannot open as npz: {e}")))?;
    let missing = |n: &str| DataError::new(path, format!("missing array {n:?}"));
    let obs_h = header(&mut zip, path, "obs")?.ok_or_else(|| missing("obs"))?;
    if obs_h.shape.len() != 3 {
        return Err(DataError::new(
            path,
            format!("obs must be [N, H, obs_dim], has shape {:?}", obs_h.shape),
        ));
    }
    let (n, h, od) = (obs_h.shape[0], obs_h.shape[1], obs_h.shape[2]);
    let act_h = header(&mut zip, path, "act")?;
    if let Some(a) = &act_h {
        if a.shape.len() != 3 || a.shape[0] != n || a.shape[1] != h {
            return Err(DataError::new(
                path,
                format!(
                    "act must be [N, H, act_dim] = [{n}, {h}, _] like obs, has shape {:?}",
                    a.shape
                ),
            ));
        }
    }
    let vec_header = |zip: &mut Archive, name: &str, required: bool| {
        let hd = match header(zip, path, name)? {
            Some(hd) => hd,
            None if required => return Err(missing(name)),
            None => return Ok(None),
        };
        if hd.shape != [n] {
            return Err(DataError::new(
                path,
                format!("{name} must have shape [{n}], has {:?}", hd.shape),
            ));
        }
        Ok(Some(hd))
    };
    let rating_h = vec_header(&mut zip, "rating", true)?;
    let len_h = vec_header(&mut zip, "len", false)?;
    let tr_h = vec_header(&mut zip, "true_return", false)?;
    // Everything that will be decompressed, before any of it is.
    let decoded: u64 = [
        Some(&obs_h),
        act_h.as_ref(),
        rating_h.as_ref(),
        len_h.as_ref(),
        tr_h.as_ref(),
    ]
    .into_iter()
    .flatten()
    .map(|hd| hd.data_bytes().unwrap_or(u64::MAX))
    .fold(0u64, u64::saturating_add);
    if decoded > opts.max_input_bytes {
        return Err(DataError::new(
            path,
            format!(
                "the arrays hold {decoded} bytes, above the input limit of {} bytes (raise it with --max-input-bytes / LoadOptions::max_input_bytes)",
                opts.max_input_bytes
            ),
        ));
    }
    if n == 0 {
        return Err(DataError::new(path, "no trajectories"));
    }
    if od == 0 {
        return Err(DataError::new(path, "obs_dim is 0"));
    }
    let (n, h) = (n as usize, h as usize);
    let ratings = vector(&mut zip, path, "rating", n)?
        .into_iter()
        .enumerate()
        .map(|(i, x)| as_int(x, path, "rating", i))
        .collect::<Result<Vec<i64>, _>>()?;
    if let Some((i, r)) = ratings
        .iter()
        .enumerate()
        .find(|&(_, &r)| r < 0 || r as u64 >= n as u64)
    {
        return Err(DataError::new(
            path,
            format!("rating {r} is not a class index 0..n-1 with n at most the {n} trajectories"),
        )
        .at(i, None));
    }
    let lens: Vec<usize> = match len_h {
        None => vec![h; n],
        Some(_) => {
            let raw = vector(&mut zip, path, "len", n)?;
            let mut lens = Vec::with_capacity(n);
            for (i, x) in raw.into_iter().enumerate() {
                let l = as_int(x, path, "len", i)?;
                if l < 1 || l as u64 > h as u64 {
                    return Err(
                        DataError::new(path, format!("length {l} out of range 1..={h}"))
                            .at(i, None),
                    );
                }
                lens.push(l as usize);
            }
            lens
        }
    };
    let true_return = match tr_h {
        None => None,
        Some(_) => Some(vector(&mut zip, path, "true_return", n)?),
    };
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for &l in &lens {
        offsets.push(offsets[offsets.len() - 1] + l);
    }
    let obs = steps(&mut zip, path, "obs", &obs_h, &lens, &offsets)?;
    let (ad, act) = match &act_h {
        None => (0, Vec::new()),
        Some(a) => (
            a.shape[2] as usize,
            steps(&mut zip, path, "act", a, &lens, &offsets)?,
        ),
    };
    let mut ds = Dataset::from_flat(
        path,
        od as usize,
        ad,
        obs,
        act,
        offsets,
        ratings.into_iter().map(|r| r as u32).collect(),
        true_return,
    )?;
    ds.horizon = h;
    Ok(ds)
}
