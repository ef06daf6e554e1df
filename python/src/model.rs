//! `r4.Model`: a loaded reward model.

use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict};

use r4_infer::{InferError, OwnedModel};

use crate::arrays::{Input, check_finite, fmt_shape, ints};
use crate::errors::{IntoPy, data};

/// Steps below which a batch of trajectories runs on the calling thread.
const PARALLEL_ROWS: usize = 16_384;

/// A reward model (a `.r4` file), immutable and safe to share between
/// threads.
#[pyclass(module = "r4", frozen)]
pub struct Model {
    pub(crate) inner: Arc<OwnedModel>,
}

/// Per-call inputs, checked against the model.
struct Rows<'a> {
    obs: std::borrow::Cow<'a, [f32]>,
    act: std::borrow::Cow<'a, [f32]>,
    /// The leading axes (`[]`, `[N]` or `[N, H]`).
    lead: Vec<usize>,
    rows: usize,
}

static FLOAT32: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// `numpy.float32(x)`.
fn f32_scalar(py: Python<'_>, x: f32) -> PyResult<Py<PyAny>> {
    let t = FLOAT32.get_or_try_init(py, || {
        Ok::<_, PyErr>(py.import("numpy")?.getattr("float32")?.unbind())
    })?;
    Ok(t.bind(py).call1((x as f64,))?.unbind())
}

/// `f(first_row, part)` on contiguous parts of `out` of at least
/// `min_rows` rows each, on every core ([`r4_infer::rows::split_rows`], the
/// one row split of the C ABI and the trainer too); the first error (in row
/// order) wins.
fn par_rows<T: Send>(
    out: &mut [T],
    min_rows: usize,
    f: impl Fn(usize, &mut [T]) -> Result<(), InferError> + Sync,
) -> Result<(), InferError> {
    r4_infer::rows::split_rows(
        out,
        0,
        min_rows,
        || InferError::Malformed("worker panicked"),
        f,
    )
}

/// `threads=` as a count: None or 0 for every core; a negative number, a
/// bool or a non-integer is refused as a setting (not an `OverflowError`).
fn threads_arg(v: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(0);
    };
    let bad = || {
        crate::errors::err(
            crate::errors::Kind::Config,
            format!(
                "`threads` is {}; expected 0 (every core) or a positive integer",
                v.repr().map(|r| r.to_string()).unwrap_or_default()
            ),
        )
    };
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(bad());
    }
    let n: i64 = v.extract().map_err(|_| bad())?;
    usize::try_from(n).map_err(|_| bad())
}

impl Model {
    pub(crate) fn new(m: OwnedModel) -> Self {
        Self { inner: Arc::new(m) }
    }

    fn obs_dim(&self) -> usize {
        self.inner.spec().obs_dim as usize
    }

    fn uses_action(&self) -> bool {
        let s = self.inner.spec();
        s.uses_action && s.act_dim > 0
    }

    /// Checks `obs` (`[D]`, `[N, D]` or `[N, H, D]`) and `act` against the
    /// model and each other.
    fn rows<'a>(&self, obs: &'a Input<'_>, act: Option<&'a Input<'_>>) -> PyResult<Rows<'a>> {
        let od = self.obs_dim();
        if !(1..=3).contains(&obs.ndim()) {
            return Err(data(format!(
                "`obs` has shape {}; expected [D], [N, D] or [N, H, D]",
                fmt_shape(&obs.shape)
            )));
        }
        let (lead, last) = obs.shape.split_at(obs.ndim() - 1);
        if last[0] != od {
            return Err(data(format!(
                "`obs` has {} values per step; the model takes {od}",
                last[0]
            )));
        }
        let rows: usize = lead.iter().product();
        let obs_vals = obs.values();
        check_finite("obs", &obs.shape, &obs_vals)?;
        let act_vals = self.act_values(obs, act)?;
        if let Some(a) = act.filter(|_| self.uses_action()) {
            check_finite("act", &a.shape, &act_vals)?;
        }
        Ok(Rows {
            obs: obs_vals,
            act: act_vals,
            lead: lead.to_vec(),
            rows,
        })
    }

    /// The action values for `obs` (`[..., D]`): `[..., A]` with the same
    /// leading axes when the model reads actions, else empty (`act` ignored).
    fn act_values<'a>(
        &self,
        obs: &Input<'_>,
        act: Option<&'a Input<'_>>,
    ) -> PyResult<std::borrow::Cow<'a, [f32]>> {
        if !self.uses_action() {
            return Ok(std::borrow::Cow::Borrowed(&[][..]));
        }
        let ad = self.inner.spec().act_dim as usize;
        let act = act.ok_or_else(|| {
            data(format!(
                "the model takes actions ({ad} values per step) but `act` is None"
            ))
        })?;
        let mut want = obs.shape[..obs.ndim() - 1].to_vec();
        want.push(ad);
        if act.shape != want {
            return Err(data(format!(
                "`act` has shape {}; with `obs` of shape {} the model needs {}",
                fmt_shape(&act.shape),
                fmt_shape(&obs.shape),
                fmt_shape(&want)
            )));
        }
        Ok(act.values())
    }

    fn lengths(&self, lengths: &Bound<'_, PyAny>, n: usize, h: usize) -> PyResult<Vec<usize>> {
        let (v, shape) = ints(lengths, "lengths")?;
        if shape != [n] {
            return Err(data(format!(
                "`lengths` has shape {}; expected ({n},), one per trajectory",
                fmt_shape(&shape)
            )));
        }
        v.iter()
            .enumerate()
            .map(|(i, &l)| {
                if l < 1 || l as u64 > h as u64 {
                    Err(data(format!(
                        "lengths[{i}] is {l}; it must be in 1..={h} (the horizon of `obs`)"
                    )))
                } else {
                    Ok(l as usize)
                }
            })
            .collect()
    }

    fn reshape<'py>(py: Python<'py>, v: Vec<f32>, lead: &[usize]) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_vec(py, v).reshape(lead.to_vec())?.into_any())
    }
}

#[pymethods]
impl Model {
    /// Loads a model file.
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let m = py.detach(|| r4_infer::load(&path)).py()?;
        Ok(Self::new(m))
    }

    /// A model from the bytes of a model file.
    #[staticmethod]
    fn from_bytes(b: &[u8]) -> PyResult<Self> {
        Ok(Self::new(OwnedModel::from_bytes(b).py()?))
    }

    /// The model file's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = r4_infer::encode(&self.inner.parts()).py()?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Pickles through the model file's bytes (so `copy`, `deepcopy`,
    /// multiprocessing and `SubprocVecEnv` work): the copy gives the same
    /// rewards bit for bit.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let py = slf.py();
        let from_bytes = slf.get_type().getattr("from_bytes")?;
        Ok((from_bytes, (slf.get().to_bytes(py)?,)))
    }

    /// Equal when the model files are equal, byte for byte.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let Ok(other) = other.cast::<Model>() else {
            return Ok(false);
        };
        let (a, b) = (self.inner.parts(), other.get().inner.parts());
        Ok(r4_infer::encode(&a).py()? == r4_infer::encode(&b).py()?)
    }

    /// A hash of the model file's bytes (models are immutable).
    fn __hash__(&self) -> PyResult<u64> {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        r4_infer::encode(&self.inner.parts()).py()?.hash(&mut h);
        Ok(h.finish())
    }

    /// Writes the model file (atomically: a failed write leaves any old
    /// file intact).
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let parts = self.inner.parts();
        py.detach(|| r4_infer::save(&path, &parts)).py()
    }

    /// What the model is: sizes, network, ensemble, training settings, the
    /// loss that trained it (`loss`) and its per-step reward on the training
    /// data (`reward_stats`: `mean`, `std`, `fraction_positive`,
    /// `return_length_corr`); both are `None` in files written before
    /// format version 4, and `reward_stats` in models trained without a fit
    /// (the online learner's).
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::info::info_dict(py, self.inner.spec())
    }

    /// The network's numbers, for other frameworks: `mean` and `inv_std`
    /// (inputs are `(x - mean) * inv_std`, `x` = `[s, a]` or `s`),
    /// `output_scale`, `output_shift`, and per member a list of layers
    /// `(W [fan_in, fan_out], b [fan_out])`, float32, the model's hidden
    /// activation (`info["activation"]`: ReLU or leaky ReLU) between layers
    /// and its output activation `τ` (`info["output_activation"]`: linear,
    /// tanh or softplus) on the last:
    /// `r = mean_k(output_scale * τ(f_k(x))) + output_shift`
    /// (`r4.torch.RewardNet` builds exactly this).
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.inner.model();
        let spec = self.inner.spec();
        let shape = spec.shape().py()?;
        let (mean, inv_std) = m.normalization();
        let d = PyDict::new(py);
        d.set_item("mean", PyArray1::from_slice(py, mean))?;
        d.set_item("inv_std", PyArray1::from_slice(py, inv_std))?;
        d.set_item("output_scale", spec.output_scale)?;
        d.set_item("output_shift", spec.output_shift)?;
        let members = pyo3::types::PyList::empty(py);
        for k in 0..spec.members as usize {
            let p = m.member_params(k).py()?;
            let layers = pyo3::types::PyList::empty(py);
            for l in 0..shape.num_layers() {
                let Some(span) = shape.layer(l) else { break };
                let w = PyArray1::from_slice(py, &p[span.offset..span.bias_offset()])
                    .reshape(vec![span.fan_in, span.fan_out])?;
                let b = PyArray1::from_slice(py, &p[span.bias_offset()..span.end()]);
                layers.append((w, b))?;
            }
            members.append(layers)?;
        }
        d.set_item("members", members)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let s = self.inner.spec();
        format!(
            "r4.Model(obs_dim={}, act_dim={}, state_only={}, hidden={:?}, members={}, gamma={})",
            s.obs_dim,
            s.act_dim,
            if s.uses_action { "False" } else { "True" },
            s.hidden_widths(),
            s.members,
            s.gamma
        )
    }

    /// Per-step rewards: `obs` of shape `[D]` (one step), `[N, D]` or
    /// `[N, H, D]` gives float32 of shape `[]`, `[N]` or `[N, H]`. `act`
    /// matches `obs` with the action size last (ignored by state-only
    /// models). With `lengths` (for `[N, H, D]`), steps past each length are
    /// 0 and are not read.
    ///
    /// Batches run on all cores (`threads` sets how many; the result does
    /// not depend on it). `fast=True` uses fused multiply-adds where the CPU
    /// has them: faster for relabelling on the host, not bit-identical to
    /// the device path (within 1e-5 of max(1, |r|)).
    #[pyo3(signature = (obs, act=None, lengths=None, fast=false, threads=None))]
    fn reward<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        act: Option<&Bound<'py, PyAny>>,
        lengths: Option<&Bound<'py, PyAny>>,
        fast: bool,
        threads: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let threads = threads_arg(threads)?;
        let obs = Input::extract(obs, "obs")?;
        let act = act
            .filter(|a| !a.is_none())
            .map(|a| Input::extract(a, "act"))
            .transpose()?;
        if let Some(l) = lengths.filter(|l| !l.is_none()) {
            return self.reward_padded(py, &obs, act.as_ref(), l);
        }
        let r = self.rows(&obs, act.as_ref())?;
        let m = self.inner.model();
        if r.lead.is_empty() {
            let v = m.reward(&r.obs, &r.act).py()?;
            return Ok(f32_scalar(py, v)?.into_bound(py));
        }
        let mut out = vec![0.0f32; r.rows];
        py.detach(|| m.reward_rows(&r.obs, &r.act, &mut out, threads, fast))
            .py()?;
        Self::reshape(py, out, &r.lead)
    }

    /// Ensemble mean and standard deviation of the members' rewards, each
    /// shaped like [`reward`](Self::reward)'s result (the std is 0 for a
    /// single-member model).
    #[pyo3(signature = (obs, act=None))]
    fn reward_ensemble<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        act: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let obs = Input::extract(obs, "obs")?;
        let act = act
            .filter(|a| !a.is_none())
            .map(|a| Input::extract(a, "act"))
            .transpose()?;
        let r = self.rows(&obs, act.as_ref())?;
        let m = self.inner.model();
        if r.lead.is_empty() {
            let (mu, sd) = m.reward_ensemble(&r.obs, &r.act).py()?;
            return Ok((
                f32_scalar(py, mu)?.into_bound(py),
                f32_scalar(py, sd)?.into_bound(py),
            ));
        }
        let (od, ad) = (self.obs_dim(), r.act.len() / r.rows.max(1));
        let mut out = vec![(0.0f32, 0.0f32); r.rows];
        py.detach(|| {
            par_rows(&mut out, r4_infer::rows::ROWS_PER_THREAD, |start, chunk| {
                for (i, o) in chunk.iter_mut().enumerate() {
                    let row = start + i;
                    *o = m.reward_ensemble(
                        &r.obs[row * od..(row + 1) * od],
                        &r.act[row * ad..(row + 1) * ad],
                    )?;
                }
                Ok(())
            })
        })
        .py()?;
        let (mu, sd): (Vec<f32>, Vec<f32>) = out.into_iter().unzip();
        Ok((
            Self::reshape(py, mu, &r.lead)?,
            Self::reshape(py, sd, &r.lead)?,
        ))
    }

    /// Predicted returns `Σ_t γ^t r_t` (float64, the model's γ) of
    /// trajectories `obs` `[N, H, D]` (or one, `[H, D]`, giving a scalar),
    /// each `lengths[i]` steps long (default: all `H`).
    #[pyo3(signature = (obs, act=None, lengths=None))]
    fn returns<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        act: Option<&Bound<'py, PyAny>>,
        lengths: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let obs_in = Input::extract(obs, "obs")?;
        let act_in = act
            .filter(|a| !a.is_none())
            .map(|a| Input::extract(a, "act"))
            .transpose()?;
        let single = obs_in.ndim() == 2;
        if !(2..=3).contains(&obs_in.ndim()) {
            return Err(data(format!(
                "`obs` has shape {}; expected [N, H, D] (or [H, D] for one trajectory)",
                fmt_shape(&obs_in.shape)
            )));
        }
        let (n, h) = if single {
            (1, obs_in.shape[0])
        } else {
            (obs_in.shape[0], obs_in.shape[1])
        };
        let lens = match lengths.filter(|l| !l.is_none()) {
            Some(l) if !single => self.lengths(l, n, h)?,
            Some(_) => {
                return Err(data(
                    "`lengths` needs `obs` of shape [N, H, D]; slice a single trajectory instead",
                ));
            }
            None => vec![h; n],
        };
        let out = self.padded(py, &obs_in, act_in.as_ref(), &lens, h, |m, o, a, len| {
            m.trajectory_return(o, a, len).map(|g| vec![g])
        })?;
        let g: Vec<f64> = out.into_iter().flatten().collect();
        if single {
            return Ok(g[0].into_pyobject(py)?.into_any());
        }
        Ok(PyArray1::from_vec(py, g).into_any())
    }
}

impl Model {
    /// Rewards of padded trajectories: zeros past each length.
    fn reward_padded<'py>(
        &self,
        py: Python<'py>,
        obs: &Input<'_>,
        act: Option<&Input<'_>>,
        lengths: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        if obs.ndim() != 3 {
            return Err(data(format!(
                "`lengths` needs `obs` of shape [N, H, D]; it has shape {}",
                fmt_shape(&obs.shape)
            )));
        }
        let (n, h) = (obs.shape[0], obs.shape[1]);
        let lens = self.lengths(lengths, n, h)?;
        let out = self.padded(py, obs, act, &lens, h, |m, o, a, len| {
            let mut r = vec![0.0f32; h];
            m.reward_batch(o, a, &mut r[..len])?;
            Ok(r)
        })?;
        Self::reshape(py, out.into_iter().flatten().collect(), &[n, h])
    }

    /// Runs `f` on the first `lens[i]` steps of every trajectory of padded
    /// `[N, H, ·]` inputs (only those steps are checked and read).
    #[allow(clippy::type_complexity)]
    fn padded<T: Send>(
        &self,
        py: Python<'_>,
        obs: &Input<'_>,
        act: Option<&Input<'_>>,
        lens: &[usize],
        h: usize,
        f: impl Fn(&r4_infer::Model<'_>, &[f32], &[f32], usize) -> Result<T, InferError> + Sync,
    ) -> PyResult<Vec<T>> {
        let od = self.obs_dim();
        if obs.shape.last() != Some(&od) {
            return Err(data(format!(
                "`obs` has {} values per step; the model takes {od}",
                obs.shape.last().copied().unwrap_or(0)
            )));
        }
        let ov = obs.values();
        let av = self.act_values(obs, act)?;
        let ad = if self.uses_action() {
            self.inner.spec().act_dim as usize
        } else {
            0
        };
        // Only the steps within each length are inputs.
        for (i, &len) in lens.iter().enumerate() {
            let o = &ov[i * h * od..(i * h + len) * od];
            if let Some(j) = o.iter().position(|v| !v.is_finite()) {
                return Err(data(format!(
                    "obs[{i}, {}, {}] is {}; inputs must be finite",
                    j / od,
                    j % od,
                    o[j]
                )));
            }
            if ad > 0 {
                let a = &av[i * h * ad..(i * h + len) * ad];
                if let Some(j) = a.iter().position(|v| !v.is_finite()) {
                    return Err(data(format!(
                        "act[{i}, {}, {}] is {}; inputs must be finite",
                        j / ad,
                        j % ad,
                        a[j]
                    )));
                }
            }
        }
        let m = self.inner.model();
        let mut out: Vec<Option<T>> = (0..lens.len()).map(|_| None).collect();
        py.detach(|| {
            let work = |start: usize, chunk: &mut [Option<T>]| {
                for (k, o) in chunk.iter_mut().enumerate() {
                    let i = start + k;
                    let len = lens[i];
                    *o = Some(f(
                        &m,
                        &ov[i * h * od..(i * h + len) * od],
                        &av[i * h * ad..(i * h + len) * ad],
                        len,
                    )?);
                }
                Ok(())
            };
            if lens.len() * h < PARALLEL_ROWS {
                work(0, &mut out)
            } else {
                par_rows(&mut out, 1, work)
            }
        })
        .py()?;
        // Every slot was filled (an error returns above).
        out.into_iter().collect::<Option<Vec<T>>>().ok_or_else(|| {
            pyo3::exceptions::PyRuntimeError::new_err("r4: a trajectory was skipped")
        })
    }
}

/// Benchmark helper: `n` single-step rewards of (`obs`, `act`) in a Rust
/// loop; returns the seconds they took (the Rust cost of one call, without
/// Python's).
#[pyfunction]
#[pyo3(signature = (model, obs, act, n))]
pub fn _reward_loop(
    py: Python<'_>,
    model: &Model,
    obs: &Bound<'_, PyAny>,
    act: Option<&Bound<'_, PyAny>>,
    n: usize,
) -> PyResult<f64> {
    let obs = Input::extract(obs, "obs")?;
    let act = act
        .filter(|a| !a.is_none())
        .map(|a| Input::extract(a, "act"))
        .transpose()?;
    let r = model.rows(&obs, act.as_ref())?;
    let m = model.inner.model();
    py.detach(|| {
        let start = std::time::Instant::now();
        let mut acc = 0.0f32;
        for _ in 0..n {
            acc += m.reward(std::hint::black_box(&r.obs), std::hint::black_box(&r.act))?;
        }
        std::hint::black_box(acc);
        Ok::<_, InferError>(start.elapsed().as_secs_f64())
    })
    .py()
}
