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
mod error;
pub mod flat;
mod npy;
mod npz;
mod ratings;
mod write;

pub use self::csv::{MAX_LINE_BYTES, load_csv, load_csv_with};
pub use error::DataError;
pub use npy::MAX_HEADER_BYTES;
pub use npz::{Frames, load_npz, load_npz_with, read_frames};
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

/// One trajectory before validation: `len × obs_dim` observations, `len ×
/// act_dim` actions, the rating, and the true return if known.
pub type RawTrajectory = (Vec<f32>, Vec<f32>, i64, Option<f64>);

/// Rated trajectories in a flat layout: all steps of all trajectories, one
/// after the other.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Observation size.
    pub obs_dim: usize,
    /// Action size (0 when the data has no actions).
    pub act_dim: usize,
    /// `total_steps × obs_dim`, row-major.
    pub obs: Vec<f32>,
    /// `total_steps × act_dim`, row-major.
    pub act: Vec<f32>,
    /// Step offsets: trajectory `i` holds steps `offsets[i]..offsets[i+1]`.
    pub offsets: Vec<usize>,
    /// Rating class of each trajectory.
    pub ratings: Vec<u32>,
    /// Number of classes `n` (ratings are `0..n`).
    pub num_classes: usize,
    /// Ground-truth returns, for evaluation only.
    pub true_return: Option<Vec<f64>>,
    /// Longest trajectory (the `H` of `[N, H]` outputs).
    pub horizon: usize,
    /// Where the steps came from, when the input was flat step arrays.
    pub layout: Option<FlatLayout>,
}

impl Dataset {
    /// Number of trajectories.
    pub fn len(&self) -> usize {
        self.ratings.len()
    }

    /// Whether there are no trajectories.
    pub fn is_empty(&self) -> bool {
        self.ratings.is_empty()
    }

    /// Steps of trajectory `i`.
    pub fn traj_len(&self, i: usize) -> usize {
        self.offsets[i + 1] - self.offsets[i]
    }

    /// Total steps.
    pub fn total_steps(&self) -> usize {
        *self.offsets.last().unwrap_or(&0)
    }

    /// Trajectories per class.
    pub fn class_counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.num_classes];
        for &r in &self.ratings {
            if let Some(x) = c.get_mut(r as usize) {
                *x += 1;
            }
        }
        c
    }

    /// Whether the trajectories are rated (unrated data has no classes).
    pub fn is_rated(&self) -> bool {
        self.num_classes > 0
    }

    /// A dataset from per-trajectory parts, validated. `obs[i]` holds
    /// `len_i × obs_dim` values, `act[i]` `len_i × act_dim`.
    pub fn from_trajectories(
        file: &Path,
        obs_dim: usize,
        act_dim: usize,
        trajectories: Vec<RawTrajectory>,
    ) -> Result<Self, DataError> {
        let mut ds = Self {
            obs_dim,
            act_dim,
            obs: Vec::new(),
            act: Vec::new(),
            offsets: vec![0],
            ratings: Vec::new(),
            num_classes: 0,
            true_return: None,
            horizon: 0,
            layout: None,
        };
        let mut tr = Vec::new();
        let have_tr = trajectories.iter().all(|t| t.3.is_some());
        for (i, (o, a, rating, ret)) in trajectories.into_iter().enumerate() {
            if obs_dim == 0 || o.len() % obs_dim != 0 {
                return Err(DataError::new(
                    file,
                    "observation values are not a whole number of steps",
                )
                .at(i, None));
            }
            let len = o.len() / obs_dim;
            if a.len() != len * act_dim {
                return Err(DataError::new(
                    file,
                    format!("{} action values for {len} steps of {act_dim}", a.len()),
                )
                .at(i, None));
            }
            ds.obs.extend_from_slice(&o);
            ds.act.extend_from_slice(&a);
            ds.offsets.push(ds.obs.len() / obs_dim);
            if rating < 0 || rating > u32::MAX as i64 {
                return Err(DataError::new(
                    file,
                    format!("rating {rating} is not a class index 0..n-1"),
                )
                .at(i, None));
            }
            ds.ratings.push(rating as u32);
            if let Some(r) = ret {
                tr.push(r);
            }
        }
        if have_tr && !ds.ratings.is_empty() {
            ds.true_return = Some(tr);
        }
        ds.num_classes = ds.ratings.iter().max().map_or(0, |&m| m as usize + 1);
        ds.horizon = (0..ds.len()).map(|i| ds.traj_len(i)).max().unwrap_or(0);
        ds.validate(file)?;
        Ok(ds)
    }

    /// A dataset from the flat layout, validated: `offsets` (starting at 0,
    /// non-decreasing) cut `obs` (`obs_dim` per step) and `act` (`act_dim`
    /// per step) into trajectories; `file` names the source in errors.
    ///
    /// ```
    /// use r4_train::data::Dataset;
    /// let ds = Dataset::from_flat(
    ///     "windows".as_ref(), 1, 0, vec![0.0, 1.0, 2.0], vec![], vec![0, 1, 3], vec![0, 1], None,
    /// )?;
    /// assert_eq!((ds.len(), ds.horizon, ds.num_classes), (2, 2, 2));
    /// # Ok::<(), r4_train::data::DataError>(())
    /// ```
    #[allow(clippy::too_many_arguments)]
    pub fn from_flat(
        file: &Path,
        obs_dim: usize,
        act_dim: usize,
        obs: Vec<f32>,
        act: Vec<f32>,
        offsets: Vec<usize>,
        ratings: Vec<u32>,
        true_return: Option<Vec<f64>>,
    ) -> Result<Self, DataError> {
        let steps = offsets.last().copied().unwrap_or(0);
        if offsets.first() != Some(&0)
            || offsets.windows(2).any(|w| w[1] < w[0])
            || offsets.len() != ratings.len() + 1
        {
            return Err(DataError::new(
                file,
                "trajectory offsets must start at 0, never decrease and hold one entry per trajectory plus one",
            ));
        }
        if obs_dim == 0
            || Some(obs.len()) != steps.checked_mul(obs_dim)
            || Some(act.len()) != steps.checked_mul(act_dim)
        {
            return Err(DataError::new(
                file,
                format!(
                    "{} observation and {} action values for {steps} steps of {obs_dim} and {act_dim}",
                    obs.len(),
                    act.len()
                ),
            ));
        }
        if true_return
            .as_ref()
            .is_some_and(|t| t.len() != ratings.len())
        {
            return Err(DataError::new(
                file,
                "one true return per trajectory is needed",
            ));
        }
        let num_classes = ratings.iter().max().map_or(0, |&m| m as usize + 1);
        let horizon = offsets.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        let ds = Self {
            obs_dim,
            act_dim,
            obs,
            act,
            offsets,
            ratings,
            num_classes,
            true_return,
            horizon,
            layout: None,
        };
        ds.validate(file)?;
        Ok(ds)
    }

    /// Checks the invariants listed in [the module docs](self) (unrated data,
    /// `num_classes == 0`, is checked for its values only).
    pub fn validate(&self, file: &Path) -> Result<(), DataError> {
        if self.is_empty() {
            return Err(DataError::new(file, "no trajectories"));
        }
        for i in 0..self.len() {
            let len = self.traj_len(i);
            if len == 0 {
                return Err(DataError::new(
                    file,
                    "trajectory has no steps (length must be at least 1)",
                )
                .at(i, None));
            }
            let s0 = self.offsets[i];
            for t in 0..len {
                let row = &self.obs[(s0 + t) * self.obs_dim..(s0 + t + 1) * self.obs_dim];
                if let Some(k) = row.iter().position(|v| !v.is_finite()) {
                    return Err(
                        DataError::new(file, format!("obs[{k}] is {}", row[k])).at(i, Some(t))
                    );
                }
                let row = &self.act[(s0 + t) * self.act_dim..(s0 + t + 1) * self.act_dim];
                if let Some(k) = row.iter().position(|v| !v.is_finite()) {
                    return Err(
                        DataError::new(file, format!("act[{k}] is {}", row[k])).at(i, Some(t))
                    );
                }
            }
            if let Some(tr) = &self.true_return {
                if !tr[i].is_finite() {
                    return Err(
                        DataError::new(file, format!("true_return is {}", tr[i])).at(i, None)
                    );
                }
            }
        }
        if self.ratings.len() != self.len() {
            return Err(DataError::new(file, "one rating per trajectory is needed"));
        }
        if self.num_classes == 0 {
            return match self.ratings.iter().position(|&r| r != 0) {
                Some(i) => Err(
                    DataError::new(file, "unrated data (no classes) holds a rating").at(i, None),
                ),
                None => Ok(()),
            };
        }
        self.validate_classes(file)
    }

    /// The class checks of [`Self::validate`].
    fn validate_classes(&self, file: &Path) -> Result<(), DataError> {
        if let Some(i) = self
            .ratings
            .iter()
            .position(|&r| r as usize >= self.num_classes)
        {
            return Err(DataError::new(
                file,
                format!(
                    "rating {} is not a class of 0..{}",
                    self.ratings[i], self.num_classes
                ),
            )
            .at(i, None));
        }
        if self.num_classes > self.len() {
            // Some class is empty; find it without counting every class (a
            // rating of 4294967295 must not allocate billions of counters).
            let mut seen = self.ratings.clone();
            seen.sort_unstable();
            seen.dedup();
            let k = seen
                .iter()
                .enumerate()
                .find(|&(i, &c)| c as usize != i)
                .map_or(seen.len(), |(i, _)| i);
            return Err(DataError::new(
                file,
                format!(
                    "class {k} has no trajectory (ratings must cover 0..{}, and there are {} trajectories)",
                    self.num_classes - 1,
                    self.len()
                ),
            ));
        }
        let counts = self.class_counts();
        if self.num_classes < 2 {
            return Err(DataError::new(
                file,
                format!(
                    "ratings need at least 2 classes, found {}",
                    self.num_classes
                ),
            ));
        }
        if let Some(k) = counts.iter().position(|&c| c == 0) {
            return Err(DataError::new(
                file,
                format!(
                    "class {k} has no trajectory (ratings must cover 0..{}; counts per class: {counts:?})",
                    self.num_classes - 1
                ),
            ));
        }
        Ok(())
    }

    /// The trajectories at `idx` (in that order; repeats allowed).
    pub fn subset(&self, idx: &[usize]) -> Self {
        let mut ds = Self {
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            obs: Vec::new(),
            act: Vec::new(),
            offsets: vec![0],
            ratings: Vec::with_capacity(idx.len()),
            num_classes: self.num_classes,
            true_return: self
                .true_return
                .as_ref()
                .map(|_| Vec::with_capacity(idx.len())),
            horizon: 0,
            layout: None,
        };
        for &i in idx {
            let (a, b) = (self.offsets[i], self.offsets[i + 1]);
            ds.obs
                .extend_from_slice(&self.obs[a * self.obs_dim..b * self.obs_dim]);
            ds.act
                .extend_from_slice(&self.act[a * self.act_dim..b * self.act_dim]);
            ds.offsets
                .push(ds.offsets.last().copied().unwrap_or(0) + b - a);
            ds.ratings.push(self.ratings[i]);
            if let (Some(dst), Some(src)) = (ds.true_return.as_mut(), self.true_return.as_ref()) {
                dst.push(src[i]);
            }
            ds.horizon = ds.horizon.max(b - a);
        }
        ds
    }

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
