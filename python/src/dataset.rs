//! `r4.Dataset`: rated trajectories.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use r4_train::data::{Dataset as Inner, LoadOptions};

use crate::arrays::{Input, fmt_shape, ints};
use crate::errors::{IntoPy, data, file_error, os_error};

/// The name under which arrays given from Python appear in messages.
const ARRAYS: &str = "<arrays>";

/// Rated trajectories: observations, actions, ratings, lengths and
/// (optionally) true returns for evaluation.
#[pyclass(module = "r4", frozen)]
pub struct Dataset {
    pub(crate) inner: Arc<Inner>,
}

impl Dataset {
    pub(crate) fn wrap(d: Inner) -> Self {
        Self { inner: Arc::new(d) }
    }
}

#[pymethods]
impl Dataset {
    /// Trajectories from padded arrays: `obs` `[N, H, D]`, `act`
    /// `[N, H, A]` (or None), integer `ratings` `[N]` (classes `0..K-1`,
    /// higher is better; `rating_base` is the scale's lowest level, e.g. 1
    /// for ratings 1..K, as `Dataset.load` takes it), `lengths` `[N]`
    /// (default all `H`; steps past a length are ignored) and `true_return`
    /// `[N]` (evaluation only). `obs` and `act` may be floats, integers or
    /// booleans, as the file loaders read them.
    #[new]
    #[pyo3(signature = (obs, act, ratings, lengths=None, true_return=None, rating_base=0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        act: Option<&Bound<'_, PyAny>>,
        ratings: &Bound<'_, PyAny>,
        lengths: Option<&Bound<'_, PyAny>>,
        true_return: Option<&Bound<'_, PyAny>>,
        rating_base: i64,
    ) -> PyResult<Self> {
        let obs = Input::extract_numbers(obs, "obs")?;
        if obs.ndim() != 3 {
            return Err(data(format!(
                "`obs` has shape {}; expected [N, H, D] (pad shorter trajectories and give `lengths`)",
                fmt_shape(&obs.shape)
            )));
        }
        let (n, h, od) = (obs.shape[0], obs.shape[1], obs.shape[2]);
        let act = act
            .filter(|a| !a.is_none())
            .map(|a| Input::extract_numbers(a, "act"))
            .transpose()?;
        let ad = match &act {
            None => 0,
            Some(a) => {
                if a.ndim() != 3 || a.shape[0] != n || a.shape[1] != h {
                    return Err(data(format!(
                        "`act` has shape {}; with `obs` of shape {} it must be ({n}, {h}, A)",
                        fmt_shape(&a.shape),
                        fmt_shape(&obs.shape)
                    )));
                }
                a.shape[2]
            }
        };
        let (r, rshape) = ints(ratings, "ratings")?;
        if rshape != [n] {
            return Err(data(format!(
                "`ratings` has shape {}; expected ({n},), one per trajectory",
                fmt_shape(&rshape)
            )));
        }
        let ratings = r
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                x.checked_sub(rating_base)
                    .and_then(|k| u32::try_from(k).ok())
                    .ok_or_else(|| {
                        if rating_base == 0 {
                            data(format!(
                                "ratings[{i}] is {x}; ratings are class indices 0..K-1 (give rating_base= for a scale that starts elsewhere)"
                            ))
                        } else {
                            data(format!(
                                "ratings[{i}] is {x}, below rating_base={rating_base}, the scale's lowest level"
                            ))
                        }
                    })
            })
            .collect::<PyResult<Vec<u32>>>()?;
        let lens: Vec<usize> = match lengths.filter(|l| !l.is_none()) {
            None => vec![h; n],
            Some(l) => {
                let (v, s) = ints(l, "lengths")?;
                if s != [n] {
                    return Err(data(format!(
                        "`lengths` has shape {}; expected ({n},), one per trajectory",
                        fmt_shape(&s)
                    )));
                }
                v.iter()
                    .enumerate()
                    .map(|(i, &x)| {
                        if x < 1 || x as u64 > h as u64 {
                            Err(data(format!("lengths[{i}] is {x}; it must be in 1..={h}")))
                        } else {
                            Ok(x as usize)
                        }
                    })
                    .collect::<PyResult<_>>()?
            }
        };
        let tr = match true_return.filter(|t| !t.is_none()) {
            None => None,
            Some(t) => {
                let t = Input::extract(t, "true_return")?;
                if t.shape != [n] {
                    return Err(data(format!(
                        "`true_return` has shape {}; expected ({n},)",
                        fmt_shape(&t.shape)
                    )));
                }
                Some(t.values_f64())
            }
        };
        let ov = obs.values();
        let av = act.as_ref().map(|a| a.values());
        let ds = py.detach(|| {
            let mut offsets = Vec::with_capacity(n + 1);
            offsets.push(0usize);
            let total: usize = lens.iter().sum();
            let mut o = Vec::with_capacity(total * od);
            let mut a = Vec::with_capacity(total * ad);
            for (i, &len) in lens.iter().enumerate() {
                o.extend_from_slice(&ov[i * h * od..(i * h + len) * od]);
                if let Some(av) = &av {
                    a.extend_from_slice(&av[i * h * ad..(i * h + len) * ad]);
                }
                offsets.push(offsets[i] + len);
            }
            let mut ds = Inner::from_flat(Path::new(ARRAYS), od, ad, o, a, offsets, ratings, tr)?;
            ds.horizon = h;
            Ok::<_, r4_train::data::DataError>(ds)
        });
        Ok(Self::wrap(ds.py()?))
    }

    /// Reads an `.npz` (padded or flat step arrays) or `.csv` file as
    /// `r4 train --data` does: `ratings` a `trajectory,rating` CSV that
    /// replaces the data's own, `rating_base` the scale's lowest level,
    /// `strict` refuses unused levels and unrated trajectories instead of
    /// warning (`UserWarning`), `require_ratings=False` loads unrated data,
    /// `max_input_bytes` (default 4 GiB) bounds what is read.
    #[staticmethod]
    #[pyo3(signature = (path, max_input_bytes=None, ratings=None, rating_base=0, strict=false, require_ratings=true))]
    fn load(
        py: Python<'_>,
        path: PathBuf,
        max_input_bytes: Option<u64>,
        ratings: Option<PathBuf>,
        rating_base: i64,
        strict: bool,
        require_ratings: bool,
    ) -> PyResult<Self> {
        let mut opts = LoadOptions {
            ratings,
            rating_base,
            strict,
            require_ratings,
            ..LoadOptions::default()
        };
        if let Some(m) = max_input_bytes {
            opts.max_input_bytes = m;
        }
        // A file that cannot be opened is a file error, as for `Model.load`.
        for p in std::iter::once(&path).chain(opts.ratings.as_ref()) {
            if let Err(e) = std::fs::metadata(p) {
                return Err(file_error(&e, format!("cannot read {}: {e}", p.display())));
            }
        }
        let (ds, warnings) = py.detach(|| Inner::load_with_warnings(&path, &opts)).py()?;
        for w in warnings {
            let msg = std::ffi::CString::new(w).unwrap_or_default();
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &msg,
                1,
            )?;
        }
        Ok(Self::wrap(ds))
    }

    /// Writes the dataset as an `.npz` file that `r4` and `Dataset.load`
    /// read back unchanged (unrated data without a rating array, so it loads
    /// back unrated with `require_ratings=False`).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| r4_train::data::write_dataset_npz(&path, &self.inner, &[]))
            .map_err(|e| os_error(&path, e))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Pickles everything the dataset holds (steps, ratings, classes, true
    /// returns, horizon and the flat-step layout), so `copy`, `deepcopy` and
    /// multiprocessing work; the state is checked again when unpickled.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyAny>,))> {
        let py = slf.py();
        let d = &slf.get().inner;
        let state = PyDict::new(py);
        state.set_item("obs_dim", d.obs_dim)?;
        state.set_item("act_dim", d.act_dim)?;
        state.set_item("obs", PyArray1::from_slice(py, &d.obs))?;
        state.set_item("act", PyArray1::from_slice(py, &d.act))?;
        state.set_item("offsets", d.offsets.clone())?;
        state.set_item("ratings", d.ratings.clone())?;
        state.set_item("num_classes", d.num_classes)?;
        state.set_item("true_return", d.true_return.clone())?;
        state.set_item("horizon", d.horizon)?;
        state.set_item(
            "layout",
            d.layout.as_ref().map(|l| (l.shape.clone(), l.rows.clone())),
        )?;
        let rebuild = slf.get_type().getattr("_from_state")?;
        Ok((rebuild, (state.into_any(),)))
    }

    /// The dataset a pickled state describes (see `__reduce__`), checked as
    /// a loaded file is.
    #[staticmethod]
    fn _from_state(state: &Bound<'_, PyDict>) -> PyResult<Self> {
        let item = |k: &str| -> PyResult<Bound<'_, PyAny>> {
            state
                .get_item(k)?
                .ok_or_else(|| data(format!("a pickled r4.Dataset without `{k}`")))
        };
        let obs: Vec<f32> = item("obs")?
            .extract::<numpy::PyReadonlyArray1<f32>>()?
            .as_slice()?
            .to_vec();
        let act: Vec<f32> = item("act")?
            .extract::<numpy::PyReadonlyArray1<f32>>()?
            .as_slice()?
            .to_vec();
        let layout: Option<(Vec<usize>, Vec<usize>)> = item("layout")?.extract()?;
        let ds = Inner {
            obs_dim: item("obs_dim")?.extract()?,
            act_dim: item("act_dim")?.extract()?,
            obs,
            act,
            offsets: item("offsets")?.extract()?,
            ratings: item("ratings")?.extract()?,
            num_classes: item("num_classes")?.extract()?,
            true_return: item("true_return")?.extract()?,
            horizon: item("horizon")?.extract()?,
            layout: layout.map(|(shape, rows)| r4_train::data::FlatLayout { shape, rows }),
        }
        .checked(Path::new("<pickled r4.Dataset>"))
        .py()?;
        Ok(Self::wrap(ds))
    }

    /// Equal when every step, rating, class count, true return and layout
    /// is equal.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Dataset>()
            .is_ok_and(|o| *o.get().inner == *self.inner)
    }

    fn __repr__(&self) -> String {
        let d = &self.inner;
        format!(
            "r4.Dataset({} trajectories, {} steps, obs_dim={}, act_dim={}, classes={:?})",
            d.len(),
            d.total_steps(),
            d.obs_dim,
            d.act_dim,
            d.class_counts()
        )
    }

    /// Observation values per step.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim
    }

    /// Action values per step (0 without actions).
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim
    }

    /// Rating classes (highest rating + 1).
    #[getter]
    fn num_classes(&self) -> usize {
        self.inner.num_classes
    }

    /// The longest trajectory (the padded arrays' `H`).
    #[getter]
    fn horizon(&self) -> usize {
        self.inner.horizon
    }

    /// Steps over all trajectories.
    #[getter]
    fn total_steps(&self) -> usize {
        self.inner.total_steps()
    }

    /// Trajectories per class.
    #[getter]
    fn class_counts(&self) -> Vec<usize> {
        self.inner.class_counts()
    }

    /// Ratings, int64 `[N]`.
    #[getter]
    fn ratings<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.inner.ratings.iter().map(|&r| r as i64))
    }

    /// Lengths, int64 `[N]`.
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(
            py,
            (0..self.inner.len()).map(|i| self.inner.traj_len(i) as i64),
        )
    }

    /// True returns, float64 `[N]`, or None.
    #[getter]
    fn true_return<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .true_return
            .as_ref()
            .map(|t| PyArray1::from_slice(py, t))
    }

    /// The padded arrays: a dict of `obs` `[N, H, D]` and `act` `[N, H, A]`
    /// (float32, zeros past each length), `ratings`, `lengths` and
    /// `true_return` (or None).
    fn to_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = &self.inner;
        let (n, h) = (d.len(), d.horizon.max(1));
        let pad = |x: &[f32], per: usize| {
            let mut out = vec![0.0f32; n * h * per];
            for i in 0..n {
                let (a, b) = (d.offsets[i], d.offsets[i + 1]);
                out[i * h * per..(i * h + b - a) * per].copy_from_slice(&x[a * per..b * per]);
            }
            out
        };
        let obs = PyArray1::from_vec(py, pad(&d.obs, d.obs_dim)).reshape(vec![n, h, d.obs_dim])?;
        let act = PyArray1::from_vec(py, pad(&d.act, d.act_dim)).reshape(vec![n, h, d.act_dim])?;
        let out = PyDict::new(py);
        out.set_item("obs", obs)?;
        out.set_item("act", act)?;
        out.set_item("ratings", self.ratings(py))?;
        out.set_item("lengths", self.lengths(py))?;
        out.set_item("true_return", self.true_return(py))?;
        Ok(out)
    }

    /// The trajectories at `indices` (in that order), as a new dataset.
    fn subset(&self, indices: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (idx, shape) = ints(indices, "indices")?;
        if shape.len() != 1 {
            return Err(data("`indices` must be one-dimensional"));
        }
        let n = self.inner.len();
        let idx = idx
            .iter()
            .map(|&i| {
                usize::try_from(i)
                    .ok()
                    .filter(|&i| i < n)
                    .ok_or_else(|| data(format!("index {i} is out of range 0..{n}")))
            })
            .collect::<PyResult<Vec<usize>>>()?;
        if idx.is_empty() {
            return Err(data("`indices` is empty"));
        }
        let sub = self.inner.subset(&idx);
        sub.validate(Path::new(ARRAYS)).py()?;
        Ok(Self::wrap(sub))
    }
}
