//! The dataset every loader builds and the trainer reads: rated
//! trajectories in one flat layout, with their checks and subsets.

use std::path::Path;

use super::{DataError, FlatLayout};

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
    /// `self`, once every check a loaded file gets has passed, and the
    /// structural ones a file's reader makes by construction (offsets from 0,
    /// in order, matching the values; one true return per trajectory; a
    /// layout row per step inside its shape; a horizon at least the longest
    /// trajectory): for a dataset rebuilt from its fields (a pickle).
    ///
    /// ```
    /// let (ds, _) = r4_train::sim::arm::generate(8, 2, 0);
    /// let p = std::path::Path::new("x");
    /// assert_eq!(ds.clone().checked(p).unwrap(), ds);
    /// let bad = r4_train::data::Dataset { offsets: vec![0, 99], ..ds };
    /// assert!(bad.checked(p).is_err());
    /// ```
    pub fn checked(self, file: &Path) -> Result<Self, DataError> {
        let bad = |m: &str| Err(DataError::new(file, m.to_string()));
        let steps = self.offsets.last().copied().unwrap_or(0);
        if self.obs_dim == 0
            || self.offsets.first() != Some(&0)
            || self.offsets.windows(2).any(|w| w[1] < w[0])
            || self.offsets.len() != self.ratings.len() + 1
            || Some(self.obs.len()) != steps.checked_mul(self.obs_dim)
            || Some(self.act.len()) != steps.checked_mul(self.act_dim)
        {
            return bad("offsets, ratings and values do not describe the same trajectories");
        }
        let longest = self
            .offsets
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or(0);
        if self.horizon < longest {
            return bad("the horizon is shorter than the longest trajectory");
        }
        if self
            .true_return
            .as_ref()
            .is_some_and(|t| t.len() != self.ratings.len())
        {
            return bad("one true return per trajectory is needed");
        }
        if let Some(l) = &self.layout {
            let cells = l.shape.iter().try_fold(1usize, |a, &b| a.checked_mul(b));
            if l.rows.len() != steps || cells.is_none_or(|c| l.rows.iter().any(|&r| r >= c)) {
                return bad("the step layout does not match the steps");
            }
        }
        self.validate(file)?;
        Ok(self)
    }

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

    /// Checks the invariants listed in [the module docs](crate::data) (unrated data,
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
    pub(super) fn validate_classes(&self, file: &Path) -> Result<(), DataError> {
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
}
