//! `r4.OnlineLearner` and `r4.FeedbackSchedule` over `r4_train::online`.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use numpy::PyArray1;
use r4_train::online::{Episode, FeedbackSchedule as Schedule, OnlineLearner as Learner};

use crate::arrays::{Input, fmt_shape};
use crate::dataset::Dataset;
use crate::errors::{IntoPy, data};
use crate::model::Model;
use crate::options::online_config;

/// Learns a reward while ratings arrive: add rated segments, train a few
/// steps at a time, pick what to ask next, relabel replay data.
#[pyclass(module = "r4")]
pub struct OnlineLearner {
    inner: Learner,
    obs_dim: usize,
    act_dim: usize,
}

impl OnlineLearner {
    /// `obs` `[T, D]` and `act` `[T, A]` (or None when the learner ignores
    /// actions) as flat float32 values.
    fn segment(
        &self,
        obs: &Bound<'_, PyAny>,
        act: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<f32>, Vec<f32>, usize)> {
        let o = Input::extract(obs, "obs")?;
        if o.ndim() != 2 || o.shape[1] != self.obs_dim {
            return Err(data(format!(
                "`obs` has shape {}; expected (T, {})",
                fmt_shape(&o.shape),
                self.obs_dim
            )));
        }
        let t = o.shape[0];
        let a = match act.filter(|a| !a.is_none()) {
            None => Vec::new(),
            Some(a) => {
                let a = Input::extract(a, "act")?;
                if a.shape != [t, self.act_dim] {
                    return Err(data(format!(
                        "`act` has shape {}; expected ({t}, {})",
                        fmt_shape(&a.shape),
                        self.act_dim
                    )));
                }
                a.values().into_owned()
            }
        };
        Ok((o.values().into_owned(), a, t))
    }
}

#[pymethods]
impl OnlineLearner {
    /// A learner for `obs_dim` observation and `act_dim` action values per
    /// step; keywords as `r4.train` (defaults: the paper's single-member
    /// recipe) plus `segment_len`, `recent`, `low_fraction`, `low_share`,
    /// `best_window` and `strategy` ("stratified" or "disagreement").
    #[new]
    #[pyo3(signature = (obs_dim, act_dim, **options))]
    fn new(obs_dim: usize, act_dim: usize, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let cfg = online_config(options)?;
        Ok(Self {
            inner: Learner::new(obs_dim, act_dim, cfg).py()?,
            obs_dim,
            act_dim,
        })
    }

    /// Adds a rated segment: `obs` `[T, D]`, `act` `[T, A]`, `rating` a
    /// class index.
    #[pyo3(signature = (obs, act, rating))]
    fn add(
        &mut self,
        obs: &Bound<'_, PyAny>,
        act: Option<&Bound<'_, PyAny>>,
        rating: u32,
    ) -> PyResult<()> {
        let (o, a, _) = self.segment(obs, act)?;
        self.inner.add(&o, &a, rating).py()
    }

    /// `steps` optimiser steps over the labels so far; the last step's mean
    /// loss, or None while fewer than two classes are rated.
    fn train(&mut self, py: Python<'_>, steps: usize) -> PyResult<Option<f64>> {
        let inner = &mut self.inner;
        py.detach(|| inner.train(steps)).py()
    }

    /// Starts a fresh Adam optimiser for every member (weights kept), as
    /// the R4 authors' online trainer does before each reward update.
    fn reset_optimizer(&mut self) {
        self.inner.reset_optimizer();
    }

    /// Picks `n` windows to ask a rater about from `episodes`, a list of
    /// `(obs [T, D], act [T, A])` pairs: a list of `(episode, start, length)`.
    fn select_queries(
        &mut self,
        episodes: Vec<(Bound<'_, PyAny>, Option<Bound<'_, PyAny>>)>,
        n: usize,
    ) -> PyResult<Vec<(usize, usize, usize)>> {
        let mut owned = Vec::with_capacity(episodes.len());
        for (i, (o, a)) in episodes.iter().enumerate() {
            let seg = self
                .segment(o, a.as_ref())
                .map_err(|e| data(format!("episode {i}: {e}")))?;
            owned.push(seg);
        }
        let eps: Vec<Episode<'_>> = owned
            .iter()
            .map(|(o, a, _)| Episode { obs: o, act: a })
            .collect();
        Ok(self
            .inner
            .select_queries(&eps, n)
            .into_iter()
            .map(|q| (q.episode, q.start, q.len))
            .collect())
    }

    /// Rewards of rows `obs` `[N, D]`, `act` `[N, A]`: the ensemble mean
    /// times the output scale a model from `to_model` would have (unit std
    /// over the labelled steps as of the last `train`; 1 before it), so they
    /// agree with that model's rewards.
    #[pyo3(signature = (obs, act=None))]
    fn relabel<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
        act: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (o, a, t) = self.segment(obs, act)?;
        let mut out = vec![0.0f32; t];
        let inner = &self.inner;
        py.detach(|| inner.relabel(&o, &a, &mut out)).py()?;
        Ok(PyArray1::from_vec(py, out))
    }

    /// Rated segments so far.
    #[getter]
    fn labels(&self) -> usize {
        self.inner.labels()
    }

    /// The rating of every segment so far, in the order they were added.
    #[getter]
    fn ratings(&self) -> Vec<u32> {
        self.inner.ratings().to_vec()
    }

    /// Replaces the rating of every segment so far (a list with one class
    /// index per segment, in the order they were added), keeping the
    /// weights: how a run switches rating scales, as the R4 authors' online
    /// loop re-bins its first labels into coarse bins at 40 labels.
    fn set_ratings(&mut self, ratings: Vec<u32>) -> PyResult<()> {
        self.inner.set_ratings(&ratings).py()
    }

    /// Distinct classes rated so far.
    #[getter]
    fn classes(&self) -> Vec<u32> {
        self.inner.classes()
    }

    /// Optimiser steps taken so far.
    #[getter]
    fn steps_done(&self) -> usize {
        self.inner.steps_done()
    }

    /// The labels as a dataset (None before any).
    fn dataset(&self) -> PyResult<Option<Dataset>> {
        Ok(self.inner.dataset().map(Dataset::wrap))
    }

    /// The current ensemble as a model (None before any training).
    fn to_model(&self) -> PyResult<Option<Model>> {
        let Some(t) = self.inner.to_trained().py()? else {
            return Ok(None);
        };
        let bytes = r4_infer::encode(&t.parts()).py()?;
        Ok(Some(Model::new(
            r4_infer::OwnedModel::from_bytes(&bytes).py()?,
        )))
    }
}

/// When to ask for feedback: after each gap of environment steps (the last
/// gap repeats), `per_round` queries, `budget` in all.
#[pyclass(module = "r4")]
pub struct FeedbackSchedule {
    inner: Schedule,
}

#[pymethods]
impl FeedbackSchedule {
    /// A schedule; every gap and `per_round` must be positive.
    #[new]
    fn new(gaps: Vec<usize>, per_round: usize, budget: usize) -> PyResult<Self> {
        Ok(Self {
            inner: Schedule::new(gaps, per_round, budget).py()?,
        })
    }

    /// Queries due at environment step `step` (0 when none).
    fn due(&mut self, step: usize) -> usize {
        self.inner.due(step)
    }

    /// Queries handed out so far.
    #[getter]
    fn used(&self) -> usize {
        self.inner.used()
    }

    /// Queries left in the budget.
    #[getter]
    fn remaining(&self) -> usize {
        self.inner.remaining()
    }
}
