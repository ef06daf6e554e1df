//! Reading `.npz` files (see [the data module](super)) with bounded work:
//! every member's header is read and checked against the other arrays and
//! against [`LoadOptions::max_input_bytes`] before any data is decompressed;
//! `obs` and `act` are decoded straight into the flat layout (padding
//! skipped, C or Fortran order), so one decoded copy exists; every member is
//! read to its end, so the archive's CRC-32 is verified.
//!
//! Two layouts are read: padded `[N, H, d]` arrays, and flat step arrays cut
//! into episodes by markers (see [`super::flat`]).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::flat::{self, Markers};
use super::npy::{Header, Values, read_header};
use super::ratings::as_rating;
use super::{DataError, Dataset, FlatLayout, LoadOptions, Steps};

pub(super) type Archive = zip::ZipArchive<File>;

/// Accepted names of each array, first preferred.
const OBS: &[&str] = &["obs", "observations"];
const ACT: &[&str] = &["act", "actions"];
const RATING: &[&str] = &["rating", "ratings"];
const LEN: &[&str] = &["len", "lengths"];
const TRUE_RETURN: &[&str] = &["true_return"];
const REWARDS: &[&str] = &["rewards", "reward"];

/// The archive member holding one of `names`, and the name found.
fn member_name(zip: &Archive, names: &[&str]) -> Option<(String, String)> {
    names.iter().find_map(|name| {
        let with = format!("{name}.npy");
        zip.file_names()
            .find(|n| *n == with || n == name)
            .map(|m| (m.to_owned(), (*name).to_owned()))
    })
}

/// An array present in the archive: its member, its name, its header.
pub(super) struct Array {
    member: String,
    name: String,
    pub(super) h: Header,
}

/// The header of the first of `names` the archive holds, or `None`.
pub(super) fn array(
    zip: &mut Archive,
    file: &Path,
    names: &[&str],
) -> Result<Option<Array>, DataError> {
    let Some((member, name)) = member_name(zip, names) else {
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
    drop(f);
    Ok(Some(Array { member, name, h }))
}

/// Streams the values of `a` into `sink` in storage order, then checks that
/// the member ends there (and its CRC).
pub(super) fn read_values(
    zip: &mut Archive,
    file: &Path,
    a: &Array,
    sink: impl FnOnce(&mut Values<&mut zip::read::ZipFile<'_>>) -> std::io::Result<()>,
) -> Result<(), DataError> {
    let bad = |m: String| DataError::new(file, format!("array {:?}: {m}", a.name));
    let mut f = zip.by_name(&a.member).map_err(|e| bad(e.to_string()))?;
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

/// All values of `a` in C order (a 1-D or 2-D array).
fn values_c(zip: &mut Archive, file: &Path, a: &Array) -> Result<Vec<f64>, DataError> {
    let n = a.h.elements as usize;
    let mut out = vec![0.0; n];
    let (rows, cols) = match a.h.shape[..] {
        [r, c] => (r as usize, c as usize),
        _ => (n, 1),
    };
    read_values(zip, file, a, |v| {
        if a.h.fortran && cols > 1 {
            for c in 0..cols {
                for r in 0..rows {
                    out[r * cols + c] = v.next_value()?;
                }
            }
        } else {
            for x in out.iter_mut() {
                *x = v.next_value()?;
            }
        }
        Ok(())
    })?;
    Ok(out)
}

fn as_int(x: f64, file: &Path, name: &str, i: usize) -> Result<i64, DataError> {
    as_rating(x).map_err(|_| {
        DataError::new(file, format!("array {name:?} holds {x}, not an integer")).at(i, None)
    })
}

/// Decodes `a` (shape `[leading.., d]`, C or Fortran order) into `total`
/// rows of `d` values: source row `r` (C order over the leading axes) goes
/// to row `rows[r]`, or nowhere when that is `usize::MAX`.
fn rows_into(
    zip: &mut Archive,
    file: &Path,
    a: &Array,
    rows: &[usize],
    total: usize,
) -> Result<Vec<f32>, DataError> {
    let shape = &a.h.shape;
    let d = shape[shape.len() - 1] as usize;
    let lead: Vec<usize> = shape[..shape.len() - 1]
        .iter()
        .map(|&x| x as usize)
        .collect();
    let src_rows: usize = lead.iter().product();
    debug_assert_eq!(src_rows, rows.len());
    let mut out = vec![0.0f32; total * d];
    read_values(zip, file, a, |v| {
        if a.h.fortran && lead.len() == 2 {
            // First index fastest: (k, a1, a0) loops, row = a0 * A1 + a1.
            let (a0n, a1n) = (lead[0], lead[1]);
            for k in 0..d {
                for a1 in 0..a1n {
                    for a0 in 0..a0n {
                        let x = v.next_value()?;
                        let dst = rows[a0 * a1n + a1];
                        if dst != usize::MAX {
                            out[dst * d + k] = x as f32;
                        }
                    }
                }
            }
        } else if a.h.fortran {
            for k in 0..d {
                for &dst in rows {
                    let x = v.next_value()?;
                    if dst != usize::MAX {
                        out[dst * d + k] = x as f32;
                    }
                }
            }
        } else {
            for &dst in rows {
                if dst == usize::MAX {
                    for _ in 0..d {
                        v.next_value()?;
                    }
                } else {
                    for x in &mut out[dst * d..(dst + 1) * d] {
                        *x = v.next_value()? as f32;
                    }
                }
            }
        }
        Ok(())
    })?;
    Ok(out)
}

/// The observation and action values per step that the `.npz` at `path`
/// declares (the last dimension of its `obs` and `act` arrays; 0 actions
/// without an `act` array), read from the array headers alone: nothing is
/// decompressed, so a command can refuse data that cannot fit its model
/// before reading it. `None` when the archive has no `obs` array (the full
/// load then says what is missing).
///
/// ```
/// let (ds, th) = r4_train::sim::arm::generate(4, 2, 0);
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("d.npz");
/// r4_train::data::write_dataset_npz(&p, &ds, &th)?;
/// assert_eq!(r4_train::data::npz_step_dims(&p)?, Some((10, 2)));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn npz_step_dims(path: &Path) -> Result<Option<(usize, usize)>, DataError> {
    let file = std::fs::File::open(path).map_err(|e| DataError::new(path, e.to_string()))?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| DataError::new(path, format!("not an .npz (zip) archive: {e}")))?;
    // [.., D]; a one-dimensional array is one value a step.
    let last = |a: &Array| match a.h.shape.as_slice() {
        [.., d] if a.h.shape.len() >= 2 => *d as usize,
        _ => 1,
    };
    let Some(obs) = array(&mut zip, path, OBS)? else {
        return Ok(None);
    };
    let act = array(&mut zip, path, ACT)?;
    Ok(Some((last(&obs), act.as_ref().map_or(0, last))))
}

/// Loads an `.npz` file (see [the data module](super)) with the default
/// [`LoadOptions`].
pub fn load_npz(path: &Path) -> Result<Dataset, DataError> {
    load_npz_with(path, &LoadOptions::default())
}

/// Loads an `.npz` file with the given options (warnings, such as re-indexed
/// rating levels, are dropped: see [`Dataset::load_with_warnings`]).
pub fn load_npz_with(path: &Path, opts: &LoadOptions) -> Result<Dataset, DataError> {
    load(path, opts, &mut Vec::new())
}

/// Every array the loader may read, with its header.
struct Found {
    obs: Array,
    act: Option<Array>,
    rating: Option<Array>,
    len: Option<Array>,
    true_return: Option<Array>,
    rewards: Option<Array>,
    markers: Vec<(flat::Marker, Array)>,
}

fn find(zip: &mut Archive, path: &Path, opts: &LoadOptions) -> Result<Found, DataError> {
    let obs = array(zip, path, OBS)?.ok_or_else(|| {
        DataError::new(
            path,
            format!(
                "missing array \"obs\" (or \"observations\"); the archive holds {:?}",
                zip.file_names()
                    .map(|n| n.trim_end_matches(".npy"))
                    .take(12)
                    .collect::<Vec<_>>()
            ),
        )
    })?;
    let mut markers = Vec::new();
    for &(kind, name) in flat::MARKERS {
        if let Some(a) = array(zip, path, &[name])? {
            markers.push((kind, a));
        }
    }
    let found = Found {
        obs,
        act: array(zip, path, ACT)?,
        rating: array(zip, path, RATING)?,
        len: array(zip, path, LEN)?,
        true_return: array(zip, path, TRUE_RETURN)?,
        rewards: array(zip, path, REWARDS)?,
        markers,
    };
    // Everything that may be decompressed, before any of it is.
    let decoded: u64 = [
        Some(&found.obs),
        found.act.as_ref(),
        found.rating.as_ref(),
        found.len.as_ref(),
        found.true_return.as_ref(),
        found.rewards.as_ref(),
    ]
    .into_iter()
    .flatten()
    .chain(found.markers.iter().map(|(_, a)| a))
    .map(|a| a.h.data_bytes().unwrap_or(u64::MAX))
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
    Ok(found)
}

/// One integer per trajectory from the 1-D array `a`, or why not.
fn per_trajectory(
    zip: &mut Archive,
    path: &Path,
    a: &Array,
    n: usize,
    what: &str,
) -> Result<Vec<f64>, DataError> {
    if a.h.shape != [n as u64] {
        return Err(DataError::new(
            path,
            format!(
                "{} must have shape [{n}], one per {what}, has {:?}",
                a.name, a.h.shape
            ),
        ));
    }
    values_c(zip, path, a)
}

pub(crate) fn load(
    path: &Path,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Dataset, DataError> {
    let file = super::open_bounded(path, opts)?;
    let mut zip = zip::ZipArchive::new(file)
        .map_err(|e| DataError::new(path, format!("cannot open as npz: {e}")))?;
    let f = find(&mut zip, path, opts)?;
    let flat_layout = !f.markers.is_empty() || f.obs.h.shape.len() == 2;
    let mut steps = if flat_layout {
        flat_steps(&mut zip, path, &f)?
    } else {
        padded_steps(&mut zip, path, &f)?
    };
    let n = steps.offsets.len() - 1;
    let per = if flat_layout {
        "episode the step arrays mark"
    } else {
        "trajectory"
    };
    if let Some(a) = &f.rating {
        let raw = per_trajectory(&mut zip, path, a, n, per)?;
        steps.ratings = Some(
            raw.into_iter()
                .enumerate()
                .map(|(i, x)| as_int(x, path, &a.name, i))
                .collect::<Result<_, _>>()?,
        );
    }
    if let Some(a) = &f.true_return {
        steps.true_return = Some(per_trajectory(&mut zip, path, a, n, per)?);
    }
    super::assemble(path, steps, opts, warnings)
}

/// `[N, H, d]` arrays with optional lengths.
fn padded_steps(zip: &mut Archive, path: &Path, f: &Found) -> Result<Steps, DataError> {
    let sh = &f.obs.h.shape;
    if sh.len() != 3 {
        return Err(DataError::new(
            path,
            format!(
                "{} must be [N, H, obs_dim] (or flat [T, obs_dim] with episode ends), has shape {sh:?}",
                f.obs.name
            ),
        ));
    }
    let (n, h, od) = (sh[0], sh[1], sh[2]);
    if let Some(a) = &f.act {
        let s = &a.h.shape;
        if s.len() != 3 || s[0] != n || s[1] != h {
            return Err(DataError::new(
                path,
                format!(
                    "{} must be [N, H, act_dim] = [{n}, {h}, _] like {}, has shape {s:?}",
                    a.name, f.obs.name
                ),
            ));
        }
    }
    if n == 0 {
        return Err(DataError::new(path, "no trajectories"));
    }
    if od == 0 {
        return Err(DataError::new(path, "obs_dim is 0"));
    }
    let (n, h) = (n as usize, h as usize);
    let lens: Vec<usize> = match &f.len {
        None => vec![h; n],
        Some(a) => {
            let raw = per_trajectory(zip, path, a, n, "trajectory")?;
            let mut lens = Vec::with_capacity(n);
            for (i, x) in raw.into_iter().enumerate() {
                let l = as_int(x, path, &a.name, i)?;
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
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0usize);
    for &l in &lens {
        offsets.push(offsets[offsets.len() - 1] + l);
    }
    let total = offsets[n];
    let mut rows = vec![usize::MAX; n * h];
    for i in 0..n {
        for t in 0..lens[i] {
            rows[i * h + t] = offsets[i] + t;
        }
    }
    let obs = rows_into(zip, path, &f.obs, &rows, total)?;
    let (act_dim, act) = match &f.act {
        None => (0, Vec::new()),
        Some(a) => (
            a.h.shape[2] as usize,
            rows_into(zip, path, a, &rows, total)?,
        ),
    };
    Ok(Steps {
        obs_dim: od as usize,
        act_dim,
        obs,
        act,
        offsets,
        ratings: None,
        ids: None,
        true_return: None,
        horizon: Some(h),
        layout: None,
    })
}

/// Flat step arrays `[T, d]` (or `[T, E, d]`, `E` environments) cut into
/// episodes by markers or lengths.
fn flat_steps(zip: &mut Archive, path: &Path, f: &Found) -> Result<Steps, DataError> {
    let osh = &f.obs.h.shape;
    if osh.len() != 2 && osh.len() != 3 {
        return Err(DataError::new(
            path,
            format!(
                "flat {} must be [T, obs_dim] or [T, envs, obs_dim], has shape {osh:?}",
                f.obs.name
            ),
        ));
    }
    let lead_obs = &osh[..osh.len() - 1];
    let envs = if osh.len() == 3 { osh[1] as usize } else { 1 };
    // The steps: actions' rows when there are actions, else observations'.
    let steps_shape: Vec<u64> = match &f.act {
        Some(a) => {
            let s = &a.h.shape;
            if s.len() != osh.len() || (osh.len() == 3 && s[1] != osh[1]) {
                return Err(DataError::new(
                    path,
                    format!(
                        "{} has shape {s:?}, which does not match {} {osh:?}",
                        a.name, f.obs.name
                    ),
                ));
            }
            s[..s.len() - 1].to_vec()
        }
        None => lead_obs.to_vec(),
    };
    let m = steps_shape[0] as usize;
    let mut marks = Markers::new(m, envs);
    for (kind, a) in &f.markers {
        if a.h.shape != steps_shape {
            return Err(DataError::new(
                path,
                format!(
                    "{} has shape {:?}, but the steps are {steps_shape:?}",
                    a.name, a.h.shape
                ),
            ));
        }
        let v = values_c(zip, path, a)?;
        marks.add(*kind, &v);
    }
    let episodes = match &f.len {
        Some(a) if f.markers.is_empty() => {
            if envs != 1 {
                return Err(DataError::new(
                    path,
                    format!(
                        "{} with several environments needs episode markers, not lengths",
                        f.obs.name
                    ),
                ));
            }
            let k = a.h.shape.first().copied().unwrap_or(0) as usize;
            let raw = per_trajectory(zip, path, a, k, "episode")?;
            let mut lens = Vec::with_capacity(k);
            for (i, x) in raw.into_iter().enumerate() {
                let l = as_int(x, path, &a.name, i)?;
                if l < 1 {
                    return Err(DataError::new(path, format!("length {l} is below 1")).at(i, None));
                }
                lens.push(l as usize);
            }
            flat::from_lengths(&lens, m).map_err(|e| DataError::new(path, e))?
        }
        None if f.markers.is_empty() => {
            return Err(DataError::new(
                path,
                format!(
                    "{} is flat ({osh:?}) but the archive marks no episode ends: give \"terminals\"/\"timeouts\", \"terminations\"/\"truncations\", \"dones\", \"episode_starts\" or \"len\"",
                    f.obs.name
                ),
            ));
        }
        _ => marks.episodes(),
    };
    if episodes.is_empty() {
        return Err(DataError::new(path, "no steps"));
    }
    // Observation rows: one per step, or one more per episode (Minari's
    // final observation), which is dropped.
    let obs_rows = lead_obs[0] as usize;
    let extra = if obs_rows == m {
        false
    } else if envs == 1 && obs_rows == m + episodes.len() {
        true
    } else {
        return Err(DataError::new(
            path,
            format!(
                "{} has {obs_rows} rows for {m} steps in {} episodes: expected {m} (or {} with a final observation per episode)",
                f.obs.name,
                episodes.len(),
                m + episodes.len()
            ),
        ));
    };
    let layout = flat::layout(&episodes, m, envs);
    let total = layout.rows.len();
    let step_rows = flat::dest_rows(&layout.rows, m * envs);
    let obs_map = if extra {
        flat::dest_rows_with_final(&episodes, obs_rows)
    } else {
        step_rows.clone()
    };
    let obs_dim = osh[osh.len() - 1] as usize;
    if obs_dim == 0 {
        return Err(DataError::new(path, "obs_dim is 0"));
    }
    let obs = rows_into(zip, path, &f.obs, &obs_map, total)?;
    let (act_dim, act) = match &f.act {
        None => (0, Vec::new()),
        Some(a) => (
            *a.h.shape.last().unwrap_or(&0) as usize,
            rows_into(zip, path, a, &step_rows, total)?,
        ),
    };
    let mut offsets = Vec::with_capacity(episodes.len() + 1);
    offsets.push(0);
    for e in &episodes {
        offsets.push(offsets[offsets.len() - 1] + e.len);
    }
    // Undiscounted episode returns from per-step rewards, for evaluation.
    let true_return = match &f.rewards {
        Some(a) if f.true_return.is_none() && a.h.shape == steps_shape => {
            let r = values_c(zip, path, a)?;
            Some(
                episodes
                    .iter()
                    .map(|e| (0..e.len).map(|t| r[(e.start + t) * envs + e.env]).sum())
                    .collect(),
            )
        }
        _ => None,
    };
    Ok(Steps {
        obs_dim,
        act_dim,
        obs,
        act,
        offsets,
        ratings: None,
        ids: None,
        true_return,
        horizon: None,
        layout: Some(FlatLayout {
            shape: steps_shape.iter().map(|&x| x as usize).collect(),
            rows: layout.rows,
        }),
    })
}
