//! Datasets of rated trajectories: loading (NPZ, CSV), validation, and the
//! flat layout the trainer uses.
//!
//! # NPZ layout
//!
//! | key | dtype | shape | meaning |
//! |---|---|---|---|
//! | `obs` | float32/float64 | `[N, H, obs_dim]` | observation `s_t`; rows `t >= len[i]` are padding |
//! | `act` | float32/float64 (optional) | `[N, H, act_dim]` | action `a_t` |
//! | `len` | any integer (optional: all `H`) | `[N]` | valid steps of trajectory `i`, `1..=H` |
//! | `rating` | any integer | `[N]` | class `0` (worst) .. `n-1` (best) |
//! | `true_return` | float (optional) | `[N]` | ground-truth return, for evaluation only |
//!
//! Both `np.savez` and `np.savez_compressed` files are read.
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
//! negative ratings, a class in `0..n-1` with no trajectory, fewer than two
//! classes, and empty data.

use std::collections::HashMap;
use std::fmt;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

/// A problem with input data, located as precisely as possible.
#[derive(Debug, Clone, PartialEq)]
pub struct DataError {
    /// The file.
    pub file: PathBuf,
    /// Trajectory index (0-based, in file order), when known.
    pub trajectory: Option<usize>,
    /// Step within the trajectory, when known.
    pub step: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl DataError {
    fn new(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            trajectory: None,
            step: None,
            message: message.into(),
        }
    }
    fn at(mut self, trajectory: usize, step: Option<usize>) -> Self {
        self.trajectory = Some(trajectory);
        self.step = step;
        self
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(t) = self.trajectory {
            write!(f, ": trajectory {t}")?;
        }
        if let Some(s) = self.step {
            write!(f, ", step {s}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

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
            c[r as usize] += 1;
        }
        c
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

    /// Checks the invariants listed in [the module docs](self).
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

    /// Loads `.npz` or `.csv` by extension.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DataError> {
        let path = path.as_ref();
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
        {
            Some(e) if e == "npz" => load_npz(path),
            Some(e) if e == "csv" => load_csv(path),
            _ => Err(DataError::new(
                path,
                "unknown data format: expected a .npz or .csv file",
            )),
        }
    }
}

fn read_array<R: Read + Seek>(
    npz: &mut npyz::npz::NpzArchive<R>,
    file: &Path,
    name: &str,
) -> Result<Option<(Vec<u64>, NumArray)>, DataError> {
    let arr = npz
        .by_name(name)
        .map_err(|e| DataError::new(file, format!("cannot read array {name:?}: {e}")))?;
    let Some(arr) = arr else { return Ok(None) };
    let shape = arr.shape().to_vec();
    let bad = |e: std::io::Error| DataError::new(file, format!("cannot read array {name:?}: {e}"));
    let arr = match arr.try_data::<f32>() {
        Ok(r) => {
            return Ok(Some((
                shape,
                NumArray::F(r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<f64>() {
        Ok(r) => {
            let v: Vec<f64> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((shape, NumArray::D(v))));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<i64>() {
        Ok(r) => {
            return Ok(Some((
                shape,
                NumArray::I(r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<i32>() {
        Ok(r) => {
            let v: Vec<i32> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((
                shape,
                NumArray::I(v.into_iter().map(i64::from).collect()),
            )));
        }
        Err(a) => a,
    };
    let arr = match arr.try_data::<u8>() {
        Ok(r) => {
            let v: Vec<u8> = r.collect::<std::io::Result<Vec<_>>>().map_err(bad)?;
            return Ok(Some((
                shape,
                NumArray::I(v.into_iter().map(i64::from).collect()),
            )));
        }
        Err(a) => a,
    };
    Err(DataError::new(
        file,
        format!(
            "array {name:?} has unsupported dtype {}",
            arr.dtype().descr()
        ),
    ))
}

enum NumArray {
    F(Vec<f32>),
    D(Vec<f64>),
    I(Vec<i64>),
}

impl NumArray {
    fn floats(self) -> Vec<f32> {
        match self {
            Self::F(v) => v,
            Self::D(v) => v.into_iter().map(|x| x as f32).collect(),
            Self::I(v) => v.into_iter().map(|x| x as f32).collect(),
        }
    }
    fn doubles(self) -> Vec<f64> {
        match self {
            Self::F(v) => v.into_iter().map(f64::from).collect(),
            Self::D(v) => v,
            Self::I(v) => v.into_iter().map(|x| x as f64).collect(),
        }
    }
    fn ints(self, file: &Path, name: &str) -> Result<Vec<i64>, DataError> {
        match self {
            Self::I(v) => Ok(v),
            Self::F(v) => v
                .into_iter()
                .map(|x| float_to_int(x as f64, file, name))
                .collect(),
            Self::D(v) => v.into_iter().map(|x| float_to_int(x, file, name)).collect(),
        }
    }
}

fn float_to_int(x: f64, file: &Path, name: &str) -> Result<i64, DataError> {
    if x.is_finite() && x.fract() == 0.0 {
        Ok(x as i64)
    } else {
        Err(DataError::new(
            file,
            format!("array {name:?} holds {x}, not an integer"),
        ))
    }
}

/// Loads an `.npz` file (see [the module docs](self)).
pub fn load_npz(path: &Path) -> Result<Dataset, DataError> {
    let mut npz = npyz::npz::NpzArchive::open(path)
        .map_err(|e| DataError::new(path, format!("cannot open as npz: {e}")))?;
    let (oshape, obs) = read_array(&mut npz, path, "obs")?
        .ok_or_else(|| DataError::new(path, "missing array \"obs\""))?;
    if oshape.len() != 3 {
        return Err(DataError::new(
            path,
            format!("obs must be [N, H, obs_dim], has shape {oshape:?}"),
        ));
    }
    let (n, h, od) = (oshape[0] as usize, oshape[1] as usize, oshape[2] as usize);
    let obs = obs.floats();
    let (ad, act) = match read_array(&mut npz, path, "act")? {
        None => (0, Vec::new()),
        Some((s, a)) => {
            if s.len() != 3 || s[0] as usize != n || s[1] as usize != h {
                return Err(DataError::new(
                    path,
                    format!(
                        "act must be [N, H, act_dim] = [{n}, {h}, _] like obs, has shape {s:?}"
                    ),
                ));
            }
            (s[2] as usize, a.floats())
        }
    };
    let (rshape, ratings) = read_array(&mut npz, path, "rating")?
        .ok_or_else(|| DataError::new(path, "missing array \"rating\""))?;
    if rshape != [n as u64] {
        return Err(DataError::new(
            path,
            format!("rating must have shape [{n}], has {rshape:?}"),
        ));
    }
    let ratings = ratings.ints(path, "rating")?;
    let lens = match read_array(&mut npz, path, "len")? {
        None => vec![h as i64; n],
        Some((s, l)) => {
            if s != [n as u64] {
                return Err(DataError::new(
                    path,
                    format!("len must have shape [{n}], has {s:?}"),
                ));
            }
            l.ints(path, "len")?
        }
    };
    let tr = match read_array(&mut npz, path, "true_return")? {
        None => None,
        Some((s, t)) => {
            if s != [n as u64] {
                return Err(DataError::new(
                    path,
                    format!("true_return must have shape [{n}], has {s:?}"),
                ));
            }
            Some(t.doubles())
        }
    };
    if n == 0 {
        return Err(DataError::new(path, "no trajectories"));
    }
    if od == 0 {
        return Err(DataError::new(path, "obs_dim is 0"));
    }
    let mut trajs = Vec::with_capacity(n);
    for i in 0..n {
        let len = lens[i];
        if len < 1 || len as usize > h {
            return Err(
                DataError::new(path, format!("length {len} out of range 1..={h}")).at(i, None),
            );
        }
        let len = len as usize;
        let o = obs[i * h * od..(i * h + len) * od].to_vec();
        let a = if ad > 0 {
            act[i * h * ad..(i * h + len) * ad].to_vec()
        } else {
            Vec::new()
        };
        trajs.push((o, a, ratings[i], tr.as_ref().map(|t| t[i])));
    }
    let mut ds = Dataset::from_trajectories(path, od, ad, trajs)?;
    ds.horizon = h;
    Ok(ds)
}

/// Loads a `.csv` file (see [the module docs](self)).
pub fn load_csv(path: &Path) -> Result<Dataset, DataError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| DataError::new(path, format!("cannot open: {e}")))?;
    let headers = rdr
        .headers()
        .map_err(|e| DataError::new(path, format!("cannot read header: {e}")))?
        .clone();
    let find = |names: &[&str]| {
        headers
            .iter()
            .position(|h| names.iter().any(|n| h.eq_ignore_ascii_case(n)))
    };
    let id_col = find(&["trajectory", "traj", "episode", "id"])
        .ok_or_else(|| DataError::new(path, "no trajectory column (header `trajectory`)"))?;
    let rating_col =
        find(&["rating", "class"]).ok_or_else(|| DataError::new(path, "no `rating` column"))?;
    let tr_col = find(&["true_return"]);
    let indexed = |prefix: &str| -> Result<Vec<usize>, DataError> {
        let mut cols: Vec<(usize, usize)> = Vec::new();
        for (c, h) in headers.iter().enumerate() {
            if let Some(rest) = h.strip_prefix(prefix) {
                let k: usize = rest.parse().map_err(|_| {
                    DataError::new(path, format!("column {h:?}: expected {prefix}<index>"))
                })?;
                cols.push((k, c));
            }
        }
        cols.sort();
        for (want, &(k, _)) in cols.iter().enumerate() {
            if k != want {
                return Err(DataError::new(
                    path,
                    format!("columns {prefix}0..: {prefix}{want} is missing"),
                ));
            }
        }
        Ok(cols.into_iter().map(|(_, c)| c).collect())
    };
    let obs_cols = indexed("obs_")?;
    let act_cols = indexed("act_")?;
    if obs_cols.is_empty() {
        return Err(DataError::new(path, "no obs_0.. columns"));
    }
    let mut order: Vec<String> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut trajs: Vec<RawTrajectory> = Vec::new();
    for (row, rec) in rdr.records().enumerate() {
        let line = row + 2;
        let rec = rec.map_err(|e| DataError::new(path, format!("line {line}: {e}")))?;
        let id = rec.get(id_col).unwrap_or("").to_string();
        let t = *index.entry(id.clone()).or_insert_with(|| {
            order.push(id.clone());
            trajs.push((Vec::new(), Vec::new(), i64::MIN, None));
            trajs.len() - 1
        });
        let step = trajs[t].0.len() / obs_cols.len();
        let num = |c: usize, what: &str| -> Result<f64, DataError> {
            let s = rec.get(c).unwrap_or("");
            s.parse::<f64>().map_err(|_| {
                DataError::new(path, format!("line {line}: {what} {s:?} is not a number"))
                    .at(t, Some(step))
            })
        };
        let rating = num(rating_col, "rating")?;
        if rating.fract() != 0.0 {
            return Err(DataError::new(
                path,
                format!("line {line}: rating {rating} is not an integer"),
            )
            .at(t, Some(step)));
        }
        let rating = rating as i64;
        if trajs[t].2 != i64::MIN && trajs[t].2 != rating {
            return Err(DataError::new(
                path,
                format!(
                    "line {line}: rating {rating} differs from the trajectory's earlier rating {}",
                    trajs[t].2
                ),
            )
            .at(t, Some(step)));
        }
        trajs[t].2 = rating;
        for &c in &obs_cols {
            let v = num(c, "obs")?;
            trajs[t].0.push(v as f32);
        }
        for &c in &act_cols {
            let v = num(c, "act")?;
            trajs[t].1.push(v as f32);
        }
        if let Some(c) = tr_col {
            trajs[t].3 = Some(num(c, "true_return")?);
        }
    }
    if trajs.is_empty() {
        return Err(DataError::new(path, "no rows"));
    }
    Dataset::from_trajectories(path, obs_cols.len(), act_cols.len(), trajs)
}
