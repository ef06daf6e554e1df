//! Datasets of rated trajectories: loading (NPZ, CSV), validation, and the
//! flat layout the trainer uses.
//!
//! # NPZ layout
//!
//! Padded trajectories:
//!
//! | key | dtype | shape | meaning |
//! |---|---|---|---|
//! | `obs` (or `observations`) | float32/float64 | `[N, H, obs_dim]` | observation `s_t`; rows `t >= len[i]` are padding |
//! | `act` (or `actions`) | float32/float64 (optional) | `[N, H, act_dim]` | action `a_t` |
//! | `len` | any integer (optional: all `H`) | `[N]` | valid steps of trajectory `i`, `1..=H` |
//! | `rating` | any integer or bool | `[N]` | class `0` (worst) .. `n-1` (best) |
//! | `true_return` | float (optional) | `[N]` | ground-truth return, for evaluation only |
//!
//! Or flat step arrays, as RL tools save them (see [`flat`] for the rules):
//! `observations` `[T, obs_dim]` (or `[T, envs, obs_dim]` for a
//! Stable-Baselines3 buffer), `actions` `[T, act_dim]`, and episode ends
//! given by `terminals`/`timeouts` (D4RL), `terminations`/`truncations`
//! (Minari, whose extra final observation per episode is dropped), `dones`
//! or `episode_starts` (Stable-Baselines3), or `len` `[N]`. `rating` and
//! `true_return` then have one entry per episode; without `true_return`,
//! `rewards` `[T]` are summed per episode for evaluation.
//!
//! Both `np.savez` and `np.savez_compressed` files are read.
//!
//! # Ratings
//!
//! Ratings may come with the data or from a separate CSV
//! ([`LoadOptions::ratings`]) with the columns `trajectory,rating`, naming
//! trajectories by their 0-based index (NPZ) or label (CSV); trajectories it
//! does not rate are left out with a warning. Ratings are integers on any
//! scale starting at [`LoadOptions::rating_base`]; a level with no
//! trajectory is a warning and the classes are re-indexed (an error with
//! [`LoadOptions::strict`]). Data without ratings loads when
//! [`LoadOptions::require_ratings`] is off (for relabelling a replay
//! buffer): it has `num_classes == 0`.
//!
//! # CSV layout
//!
//! One row per time step, a header naming the columns: `trajectory` (any
//! label; rows of one trajectory appear in step order), `rating`, `obs_0 ..
//! obs_{k-1}`, optionally `act_0 .. act_{m-1}` and `true_return` (constant
//! within a trajectory). Column order does not matter.
//!
//! ```text
//! trajectory,rating,obs_0,obs_1,act_0
//! ep0,2,0.10,0.00,0.5
//! ep0,2,0.12,0.01,0.4
//! ep1,0,0.90,0.30,-1.0
//! ```
//!
//! # Checks
//!
//! Every loader rejects, naming the file, the trajectory and the step: NaN or
//! infinite values in valid steps, ragged shapes, lengths out of range,
//! ratings below the base, fewer than two classes, and empty data.

use std::fs::File;
use std::path::{Path, PathBuf};

mod csv;
mod dataset;
mod error;
pub mod flat;
mod frames;
mod npy;
mod npz;
mod ratings;
mod write;

pub use self::csv::{MAX_LINE_BYTES, load_csv, load_csv_with};
pub use dataset::{Dataset, RawTrajectory};
pub use error::DataError;
pub use frames::{Frames, read_frames};
pub use npy::MAX_HEADER_BYTES;
pub use npz::{load_npz, load_npz_with, npz_step_dims};
pub use write::{encode_npy_f32, encode_npy_f64, write_dataset_npz, write_npy_f32};

/// The default [`LoadOptions::max_input_bytes`]: 4 GiB.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 4 << 30;

/// How a loader reads: limits, and where the ratings come from.
///
/// ```
/// use r4_train::data::{Dataset, LoadOptions};
/// let opts = LoadOptions { max_input_bytes: 1 << 20, rating_base: 1, ..LoadOptions::default() };
/// let err = Dataset::load_with("/no/such/file.npz", &opts).unwrap_err();
/// assert!(err.to_string().contains("file.npz"));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoadOptions {
    /// Most bytes a file may hold, and most bytes of array data an NPZ may
    /// decompress to (checked from the headers, before decompressing).
    pub max_input_bytes: u64,
    /// The lowest level of the rating scale (class 0): 1 for 1-based scales.
    pub rating_base: i64,
    /// Refuse, instead of warning about, rating levels no trajectory has
    /// and trajectories a ratings file leaves out.
    pub strict: bool,
    /// A `trajectory,rating` CSV whose ratings replace the data's own.
    pub ratings: Option<PathBuf>,
    /// Refuse data without ratings (off: load it unrated, for relabelling).
    pub require_ratings: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
            rating_base: 0,
            strict: false,
            ratings: None,
            require_ratings: true,
        }
    }
}

/// Where the steps of data read from flat step arrays came from, so that
/// per-step outputs can be written in the input's own layout (a replay
/// buffer's rewards).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FlatLayout {
    /// Shape of the input's step axes: `[T]` or `[T, envs]`.
    pub shape: Vec<usize>,
    /// For each dataset step (in dataset order), its index in the input's
    /// steps (C order over `shape`).
    pub rows: Vec<usize>,
}

/// What a loader read, before its ratings become classes.
pub(crate) struct Steps {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub obs: Vec<f32>,
    pub act: Vec<f32>,
    pub offsets: Vec<usize>,
    /// The file's own ratings, one per trajectory, on its scale.
    pub ratings: Option<Vec<i64>>,
    /// Trajectory names for a ratings file (`None`: 0-based indices).
    pub ids: Option<Vec<String>>,
    pub true_return: Option<Vec<f64>>,
    /// The padded `H` of `[N, H, d]` input (`None`: the longest trajectory).
    pub horizon: Option<usize>,
    pub layout: Option<FlatLayout>,
}

/// The first few of `names`, for a message.
fn first_few(names: &[String]) -> String {
    let mut s: Vec<String> = names.iter().take(5).map(|n| format!("{n:?}")).collect();
    if names.len() > 5 {
        s.push(format!("… ({} in all)", names.len()));
    }
    s.join(", ")
}

/// Turns what a loader read into a validated dataset: ratings from the
/// ratings file or the data, mapped to classes.
pub(crate) fn assemble(
    file: &Path,
    s: Steps,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Dataset, DataError> {
    let n = s.offsets.len() - 1;
    let mut keep: Option<Vec<usize>> = None;
    let raw = match &opts.ratings {
        Some(rp) => {
            let mut map = ratings::read_file(rp, opts)?;
            if s.ratings.is_some() {
                warnings.push(format!(
                    "{}: its own ratings are replaced by those in {}",
                    file.display(),
                    rp.display()
                ));
            }
            let id = |i: usize| {
                s.ids
                    .as_ref()
                    .map_or_else(|| i.to_string(), |v| v[i].clone())
            };
            let (mut raw, mut kept, mut unrated) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..n {
                match map.remove(&id(i)) {
                    Some(r) => {
                        raw.push(r);
                        kept.push(i);
                    }
                    None => unrated.push(id(i)),
                }
            }
            if !map.is_empty() {
                let mut extra: Vec<String> = map.into_keys().collect();
                extra.sort();
                return Err(DataError::new(
                    rp,
                    format!(
                        "rates trajectories {} that {} does not hold (it has {n}, named {})",
                        first_few(&extra),
                        file.display(),
                        if s.ids.is_some() {
                            "by their \"trajectory\" label"
                        } else {
                            "0-based"
                        }
                    ),
                ));
            }
            if !unrated.is_empty() {
                let what = format!(
                    "{} of the {n} trajectories of {} have no rating in it ({})",
                    unrated.len(),
                    file.display(),
                    first_few(&unrated)
                );
                if opts.strict {
                    return Err(DataError::new(rp, format!("{what} (`strict`)")));
                }
                warnings.push(format!("{}: {what}; they are left out", rp.display()));
                keep = Some(kept);
            }
            Some(raw)
        }
        None => s.ratings,
    };
    let horizon = s.horizon;
    let mut ds = Dataset {
        obs_dim: s.obs_dim,
        act_dim: s.act_dim,
        obs: s.obs,
        act: s.act,
        offsets: s.offsets,
        ratings: vec![0; n],
        num_classes: 0,
        true_return: s.true_return,
        horizon: 0,
        layout: s.layout,
    };
    ds.horizon = (0..n).map(|i| ds.traj_len(i)).max().unwrap_or(0);
    ds.validate(file)?;
    if let Some(k) = &keep {
        ds = ds.subset(k);
    } else if let Some(h) = horizon {
        ds.horizon = h;
    }
    match raw {
        Some(raw) => {
            let c = ratings::classes(file, &raw, opts, warnings)?;
            ds.num_classes = c.ratings.iter().max().map_or(0, |&m| m as usize + 1);
            ds.ratings = c.ratings;
            ds.validate_classes(file)?;
        }
        None if opts.require_ratings => {
            return Err(DataError::new(
                file,
                "no ratings: the data has no \"rating\" array or column (or give them in a separate file with `ratings`)",
            ));
        }
        None => {}
    }
    Ok(ds)
}

/// Opens `path` for reading, refusing a regular file larger than the limit
/// (devices and pipes are read with the limit applied by the reader).
pub(crate) fn open_bounded(path: &Path, opts: &LoadOptions) -> Result<File, DataError> {
    let f = File::open(path).map_err(|e| DataError::new(path, format!("cannot open: {e}")))?;
    let meta = f
        .metadata()
        .map_err(|e| DataError::new(path, format!("cannot read its metadata: {e}")))?;
    if meta.is_dir() {
        return Err(DataError::new(path, "is a folder, not a data file"));
    }
    if meta.is_file() && meta.len() > opts.max_input_bytes {
        return Err(DataError::new(
            path,
            format!(
                "the file has {} bytes, above the input limit of {} bytes (raise it with --max-input-bytes / LoadOptions::max_input_bytes)",
                meta.len(),
                opts.max_input_bytes
            ),
        ));
    }
    Ok(f)
}

impl Dataset {
    /// Loads `.npz` or `.csv` by extension, with the default [`LoadOptions`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DataError> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// Loads `.npz` or `.csv` by extension, with `opts`; warnings (rating
    /// levels re-indexed, trajectories a ratings file leaves out) are
    /// dropped, see [`Self::load_with_warnings`].
    pub fn load_with(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Self, DataError> {
        Self::load_with_warnings(path, opts).map(|(ds, _)| ds)
    }

    /// Loads `.npz` or `.csv` by extension, with `opts`, and says what it
    /// noticed but accepted.
    ///
    /// ```
    /// use r4_train::data::{Dataset, LoadOptions};
    /// let dir = tempfile::tempdir()?;
    /// let p = dir.path().join("d.csv");
    /// // Ratings 1 and 3 of a scale starting at 1: level 2 is unused.
    /// std::fs::write(&p, "trajectory,rating,obs_0\na,1,0.5\nb,3,0.1\n")?;
    /// let opts = LoadOptions { rating_base: 1, ..LoadOptions::default() };
    /// let (ds, warnings) = Dataset::load_with_warnings(&p, &opts)?;
    /// assert_eq!((ds.ratings.clone(), ds.num_classes), (vec![0, 1], 2));
    /// assert!(warnings[0].contains("level 2 "));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn load_with_warnings(
        path: impl AsRef<Path>,
        opts: &LoadOptions,
    ) -> Result<(Self, Vec<String>), DataError> {
        let path = path.as_ref();
        let mut warnings = Vec::new();
        let ds = match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
        {
            Some(e) if e == "npz" => npz::load(path, opts, &mut warnings),
            Some(e) if e == "csv" => self::csv::load(path, opts, &mut warnings),
            _ => Err(DataError::new(
                path,
                "unknown data format: expected a .npz or .csv file",
            )),
        }?;
        Ok((ds, warnings))
    }
}
