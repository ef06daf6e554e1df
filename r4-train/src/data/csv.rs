//! Reading `.csv` files (see [the data module](super)): one row per step.
//! Rows of one trajectory must be contiguous and in step order; the rating
//! and the true return must not change within a trajectory; every error
//! names the line and the column.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use super::npy::quote;
use super::{DataError, Dataset, LoadOptions, RawTrajectory, Steps};

/// Longest line accepted: far above any real row (1024 observation and
/// action columns of 30 characters are 60 KB), far below what an endless
/// line (`/dev/zero`) would make the parser buffer.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// A reader that fails on a line longer than [`MAX_LINE_BYTES`].
struct LineLimit<R> {
    inner: R,
    since_newline: usize,
}

impl<R: Read> Read for LineLimit<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'\n' {
                self.since_newline = 0;
            } else {
                self.since_newline += 1;
            }
        }
        if self.since_newline > MAX_LINE_BYTES {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("a line longer than {MAX_LINE_BYTES} bytes: not a CSV of trajectories"),
            ));
        }
        Ok(n)
    }
}

/// Header names of the trajectory column (any case), in step and ratings CSVs.
pub(crate) const TRAJECTORY_COLUMNS: &[&str] = &["trajectory", "traj", "episode", "id"];
/// Header names of the rating column (any case).
pub(crate) const RATING_COLUMNS: &[&str] = &["rating", "class"];

/// The column whose header is one of `names`, ignoring case; two such
/// columns are refused (which one is meant cannot be known), naming `what`.
pub(crate) fn column(
    headers: &::csv::StringRecord,
    names: &[&str],
    what: &str,
    path: &Path,
) -> Result<Option<usize>, DataError> {
    let mut found = headers
        .iter()
        .enumerate()
        .filter(|(_, h)| names.iter().any(|n| h.eq_ignore_ascii_case(n)));
    let first = found.next();
    if let (Some((a, ha)), Some((b, hb))) = (first, found.next()) {
        return Err(DataError::new(
            path,
            format!(
                "columns {} ({ha:?}) and {} ({hb:?}) both give the {what}: keep one",
                a + 1,
                b + 1
            ),
        ));
    }
    Ok(first.map(|(i, _)| i))
}

/// Loads a `.csv` file (see [the data module](super)) with the default
/// [`LoadOptions`].
pub fn load_csv(path: &Path) -> Result<Dataset, DataError> {
    load_csv_with(path, &LoadOptions::default())
}

/// Columns `prefix0, prefix1, ..` in index order, refusing gaps, duplicates
/// and malformed indices.
fn indexed(
    headers: &::csv::StringRecord,
    prefix: &str,
    file: &Path,
) -> Result<Vec<usize>, DataError> {
    let mut cols: Vec<(usize, usize)> = Vec::new();
    for (c, h) in headers.iter().enumerate() {
        if let Some(rest) = h.strip_prefix(prefix) {
            let k: usize = rest.parse().map_err(|_| {
                DataError::new(
                    file,
                    format!(
                        "column {} (header {}): expected {prefix}<index>",
                        c + 1,
                        quote(h)
                    ),
                )
            })?;
            cols.push((k, c));
        }
    }
    cols.sort();
    for w in cols.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(DataError::new(
                file,
                format!(
                    "columns {} and {} are both named {prefix}{}",
                    w[0].1 + 1,
                    w[1].1 + 1,
                    w[0].0
                ),
            ));
        }
    }
    for (want, &(k, _)) in cols.iter().enumerate() {
        if k != want {
            return Err(DataError::new(
                file,
                format!("columns {prefix}0..: {prefix}{want} is missing"),
            ));
        }
    }
    Ok(cols.into_iter().map(|(_, c)| c).collect())
}

/// Loads a `.csv` file, reading at most `opts.max_input_bytes` bytes
/// (warnings are dropped: see [`Dataset::load_with_warnings`]).
pub fn load_csv_with(path: &Path, opts: &LoadOptions) -> Result<Dataset, DataError> {
    load(path, opts, &mut Vec::new())
}

pub(crate) fn load(
    path: &Path,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Dataset, DataError> {
    let file = super::open_bounded(path, opts)?;
    let limit = opts.max_input_bytes;
    let mut rdr = ::csv::ReaderBuilder::new()
        .trim(::csv::Trim::All)
        .from_reader(LineLimit {
            inner: file.take(limit.saturating_add(1)),
            since_newline: 0,
        });
    let headers = rdr
        .headers()
        .map_err(|e| DataError::new(path, format!("cannot read header: {e}")))?
        .clone();
    let id_col = column(&headers, TRAJECTORY_COLUMNS, "trajectory", path)?
        .ok_or_else(|| DataError::new(path, "no trajectory column (header \"trajectory\")"))?;
    let rating_col = column(&headers, RATING_COLUMNS, "rating", path)?;
    let tr_col = column(&headers, &["true_return"], "true return", path)?;
    let obs_cols = indexed(&headers, "obs_", path)?;
    let act_cols = indexed(&headers, "act_", path)?;
    if obs_cols.is_empty() {
        return Err(DataError::new(path, "no obs_0.. columns"));
    }
    let name = |c: usize| headers.get(c).unwrap_or("").to_string();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut ids: Vec<String> = Vec::new();
    let mut trajs: Vec<RawTrajectory> = Vec::new();
    let mut current: Option<usize> = None;
    let mut rec = ::csv::StringRecord::new();
    let mut line = 1usize;
    loop {
        let more = rdr
            .read_record(&mut rec)
            .map_err(|e| DataError::new(path, format!("line {}: {e}", line + 1)))?;
        if !more {
            break;
        }
        line = rec.position().map_or(line + 1, |p| p.line() as usize);
        if rdr.position().byte() > limit {
            return Err(DataError::new(
                path,
                format!(
                    "more than the input limit of {limit} bytes (raise it with --max-input-bytes / LoadOptions::max_input_bytes)"
                ),
            ));
        }
        let id = rec.get(id_col).unwrap_or("");
        let t = match index.get(id) {
            Some(&t) if current == Some(t) => t,
            Some(&t) => {
                return Err(DataError::new(
                    path,
                    format!(
                        "line {line}, column {}: trajectory {} reappears after other trajectories (the rows of a trajectory must be contiguous)",
                        name(id_col),
                        quote(id)
                    ),
                )
                .at(t, None));
            }
            None => {
                trajs.push((Vec::new(), Vec::new(), i64::MIN, None));
                index.insert(id.to_string(), trajs.len() - 1);
                ids.push(id.to_string());
                trajs.len() - 1
            }
        };
        current = Some(t);
        let step = trajs[t].0.len() / obs_cols.len();
        let num = |c: usize, what: &str| -> Result<f64, DataError> {
            let s = rec.get(c).unwrap_or("");
            s.parse::<f64>().map_err(|_| {
                DataError::new(
                    path,
                    format!(
                        "line {line}, column {}: {what} {} is not a number",
                        name(c),
                        quote(s)
                    ),
                )
                .at(t, Some(step))
            })
        };
        if let Some(rating_col) = rating_col {
            let rating = num(rating_col, "rating")?;
            if rating.fract() != 0.0 {
                return Err(DataError::new(
                    path,
                    format!(
                        "line {line}, column {}: rating {rating} is not an integer",
                        name(rating_col)
                    ),
                )
                .at(t, Some(step)));
            }
            if rating.abs() >= 9.0e15 {
                return Err(DataError::new(
                    path,
                    format!(
                        "line {line}, column {}: rating {rating:e} is out of range",
                        name(rating_col)
                    ),
                )
                .at(t, Some(step)));
            }
            let rating = rating as i64;
            if trajs[t].2 != i64::MIN && trajs[t].2 != rating {
                return Err(DataError::new(
                    path,
                    format!(
                        "line {line}, column {}: rating {rating} differs from the trajectory's earlier rating {}",
                        name(rating_col),
                        trajs[t].2
                    ),
                )
                .at(t, Some(step)));
            }
            trajs[t].2 = rating;
        }
        for &c in &obs_cols {
            let v = num(c, "obs")?;
            trajs[t].0.push(v as f32);
        }
        for &c in &act_cols {
            let v = num(c, "act")?;
            trajs[t].1.push(v as f32);
        }
        if let Some(c) = tr_col {
            let v = num(c, "true_return")?;
            match trajs[t].3 {
                Some(prev) if prev.to_bits() != v.to_bits() => {
                    return Err(DataError::new(
                        path,
                        format!(
                            "line {line}, column {}: {v} differs from the trajectory's earlier true return {prev} (it must be constant within a trajectory)",
                            name(c)
                        ),
                    )
                    .at(t, Some(step)));
                }
                _ => trajs[t].3 = Some(v),
            }
        }
    }
    if trajs.is_empty() {
        return Err(DataError::new(path, "no rows"));
    }
    let (od, ad) = (obs_cols.len(), act_cols.len());
    let mut steps = Steps {
        obs_dim: od,
        act_dim: ad,
        obs: Vec::new(),
        act: Vec::new(),
        offsets: vec![0],
        ratings: rating_col.map(|_| Vec::with_capacity(trajs.len())),
        ids: Some(ids),
        true_return: tr_col.map(|_| Vec::with_capacity(trajs.len())),
        horizon: None,
        layout: None,
    };
    for (o, a, r, ret) in trajs {
        steps.obs.extend_from_slice(&o);
        steps.act.extend_from_slice(&a);
        steps.offsets.push(steps.obs.len() / od);
        if let Some(v) = steps.ratings.as_mut() {
            v.push(r);
        }
        if let (Some(v), Some(x)) = (steps.true_return.as_mut(), ret) {
            v.push(x);
        }
    }
    super::assemble(path, steps, opts, warnings)
}
