//! The Train button: one training run at a time on a background thread, on
//! a snapshot of the ratings, so rating goes on meanwhile.
//!
//! A run holds out a class-stratified fifth of the rated trajectories and
//! fits the studio's [`Recipe`] to the rest through [`fit`], as `r4 train`
//! does: λ chosen on validation splits of that rest (a fixed λ without a
//! search), then the ensemble on all of it. It reports λ and its choice, pairwise accuracy on the held-out part,
//! TAC (tau-b against `true_return`, when the data has it) on the held-out
//! part and on every trajectory of the data, and the certificate's verdict
//! for a linear reward on the rated trajectories. It saves
//! `models/model-NNNN.r4`, its report `.json` and the evaluation picture
//! `.svg` (predicted return by class).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use serde::Serialize;
use serde_json::{Value, json};
use tokio::sync::watch;

use super::project::Project;
use super::{RequestError, Studio, StudioError};
use crate::data::Dataset;
use crate::fit::{Fitted, Observer, Recipe, fit};
use crate::metrics::{Metrics, kendall_tau_b};
use crate::train::{
    Choice, Scored, SearchError, TrainError, holds_two_classes, score_line, stratified_split,
};

/// Most optimiser steps the page may ask for.
pub(crate) const MAX_STEPS: usize = 200_000;

/// What the page is told about training.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub(crate) struct Status {
    /// `idle`, `running`, `done`, `failed` or `cancelled`.
    pub state: &'static str,
    /// Steps done over all members, and their total.
    pub step: usize,
    pub total: usize,
    pub message: String,
    /// The report of the finished run.
    pub result: Option<Value>,
}

/// The latest model's per-trajectory query scores.
struct Latest {
    scores: Vec<f64>,
    why: &'static str,
}

/// Training runs of one studio.
pub(crate) struct Jobs {
    running: AtomicBool,
    stop: AtomicBool,
    pub(crate) status: watch::Sender<Status>,
    latest: Mutex<Option<Arc<Latest>>>,
}

impl Jobs {
    pub(crate) fn new(project: &Project) -> Self {
        // The last saved report, so the page shows it after a restart.
        let last = project
            .versions()
            .last()
            .and_then(|&v| std::fs::read(project.model_path(v, "json")).ok())
            .and_then(|b| serde_json::from_slice::<Value>(&b).ok());
        let (status, _) = watch::channel(Status {
            state: if last.is_some() { "done" } else { "idle" },
            step: 0,
            total: 0,
            message: String::new(),
            result: last,
        });
        Self {
            running: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            status,
            latest: Mutex::new(None),
        }
    }

    /// The latest model's query scores and what they mean.
    pub(crate) fn scores(&self) -> Option<(Vec<f64>, &'static str)> {
        let l = self.latest.lock().unwrap_or_else(|p| p.into_inner());
        l.as_ref().map(|l| (l.scores.clone(), l.why))
    }

    /// Marks a run of `total` steps as started with `message`, or refuses
    /// when one is going; the last result stays on show until it ends.
    fn begin(&self, total: usize, message: String) -> Result<(), RequestError> {
        if self
            .running
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            return Err(RequestError::Busy("a training run is already going".into()));
        }
        self.stop.store(false, Ordering::SeqCst);
        // (The borrow must end before the send.)
        let previous = self.status.borrow().result.clone();
        self.set(Status {
            state: "running",
            step: 0,
            total,
            message,
            result: previous,
        });
        Ok(())
    }

    pub(crate) fn cancel(&self) -> bool {
        let running = self.running.load(Ordering::SeqCst);
        if running {
            self.stop.store(true, Ordering::SeqCst);
        }
        running
    }

    fn set(&self, s: Status) {
        self.status.send_replace(s);
    }
}

/// Starts a training run of `steps` optimiser steps per member (the
/// configured number when `None`).
pub(crate) fn start(studio: &Arc<Studio>, steps: Option<usize>) -> Result<(), RequestError> {
    let mut recipe = studio.cfg.recipe.clone();
    if let Some(s) = steps {
        if s == 0 || s > MAX_STEPS {
            return Err(RequestError::Bad(format!(
                "steps must be 1 to {MAX_STEPS}, not {s}"
            )));
        }
        recipe.train.steps = s;
        recipe.train.eval_every = recipe.train.eval_every.min(s);
    }
    let (ds, idx) = studio.rated_dataset()?;
    trainable(&ds)?;
    // The held-out fifth: the search and the training never see it.
    let (train_idx, held_idx) = stratified_split(&ds, 0.2, studio.cfg.seed);
    let train_ds = ds.subset(&train_idx);
    let held = ds.subset(&held_idx);
    let held = (held.len() >= 2 && holds_two_classes(&held)).then_some(held);
    let search_steps = recipe.search_steps(&train_ds);
    let total = recipe.total_steps(&train_ds);
    let jobs = &studio.jobs;
    let search = if search_steps > 0 {
        "choosing λ, then "
    } else {
        ""
    };
    jobs.begin(
        total,
        format!(
            "{search}training on {} of {} rated trajectories",
            train_ds.len(),
            ds.len()
        ),
    )?;
    let studio = Arc::clone(studio);
    let spawned = std::thread::Builder::new()
        .name("r4-studio-train".into())
        .spawn(move || {
            let jobs = &studio.jobs;
            let sets = Sets {
                rated: &ds,
                idx: &idx,
                train: &train_ds,
                held: held.as_ref(),
            };
            let outcome = run(&studio, &recipe, &sets, total);
            let status = finished(jobs, outcome, total);
            jobs.running.store(false, Ordering::SeqCst);
            jobs.set(status);
        });
    if let Err(e) = spawned {
        jobs.running.store(false, Ordering::SeqCst);
        return Err(RequestError::Failed(StudioError::Config(format!(
            "cannot start the training thread: {e}"
        ))));
    }
    Ok(())
}

/// Refuses a rated set that cannot train: fewer than two classes, or a
/// class with fewer than two rated trajectories.
fn trainable(ds: &Dataset) -> Result<(), RequestError> {
    let counts = ds.class_counts();
    if ds.num_classes < 2 {
        return Err(RequestError::Bad(
            "training needs ratings in at least two classes".into(),
        ));
    }
    if counts.iter().any(|&c| c < 2) {
        return Err(RequestError::Bad(format!(
            "training needs at least two rated trajectories in every class used (rated per class: {counts:?})"
        )));
    }
    Ok(())
}

/// The status a run ends with: done with its result, or cancelled or failed
/// with the previous result kept.
fn finished(jobs: &Jobs, outcome: Result<Value, RunError>, total: usize) -> Status {
    match outcome {
        Ok(result) => Status {
            state: "done",
            step: total,
            total,
            message: format!("saved {}", result["model"].as_str().unwrap_or("the model")),
            result: Some(result),
        },
        Err(e) => {
            let cancelled = matches!(
                &e,
                RunError::Train(TrainError::Cancelled { .. })
                    | RunError::Search(SearchError::Train(TrainError::Cancelled { .. }))
            );
            Status {
                state: if cancelled { "cancelled" } else { "failed" },
                step: 0,
                total,
                message: e.to_string(),
                result: jobs.status.borrow().result.clone(),
            }
        }
    }
}

#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("choosing λ: {0}")]
    Search(SearchError),
    #[error(transparent)]
    Studio(#[from] StudioError),
    #[error("{0}")]
    Other(String),
}

/// The rated trajectories of a run: all of them (`idx`: their rows in the
/// data), the part trained on, and the held-out part (when it holds two
/// classes).
struct Sets<'a> {
    rated: &'a Dataset,
    idx: &'a [usize],
    train: &'a Dataset,
    held: Option<&'a Dataset>,
}

/// The page's view of a fit: one count over the search's trainings and the
/// final one (each step call is one step of one member), about a hundred
/// updates a run, and each score and the choice as the status message.
struct PageObserver<'a> {
    jobs: &'a Jobs,
    done: AtomicUsize,
    total: usize,
}

impl Observer for PageObserver<'_> {
    fn step(&self, _member: usize, _step: usize, _message: &str) {
        let (jobs, total) = (self.jobs, self.total);
        let sum = (self.done.fetch_add(1, Ordering::Relaxed) + 1).min(total);
        let old = jobs.status.borrow().step;
        if sum * 100 / total.max(1) != old * 100 / total.max(1) {
            jobs.status.send_modify(|s| s.step = sum);
        }
    }

    fn scored(&self, scored: &Scored, splits: usize) {
        let line = score_line(scored, splits);
        self.jobs
            .status
            .send_modify(|s| s.message = format!("choosing λ: {line}"));
    }

    fn chosen(&self, choice: &Choice) {
        let how = match &choice.skipped {
            Some(why) => format!("not chosen: {why}"),
            None => format!(
                "chosen, mean validation pairwise accuracy {:.4}",
                choice.accuracy.unwrap_or(f64::NAN)
            ),
        };
        let output = choice
            .output
            .map_or(String::new(), |o| format!(" and a {} output", o.name()));
        self.jobs.status.send_modify(|s| {
            s.message = format!("training with λ = {}{output} ({how})", choice.l2);
        });
    }
}

/// One run: the fit, then [`publish`].
fn run(studio: &Studio, recipe: &Recipe, sets: &Sets<'_>, total: usize) -> Result<Value, RunError> {
    let jobs = &studio.jobs;
    let observer = PageObserver {
        jobs,
        done: AtomicUsize::new(0),
        total,
    };
    let fitted =
        fit(recipe, sets.train, sets.held, &observer, &jobs.stop).map_err(|e| match e {
            SearchError::Train(t) => RunError::Train(t),
            e => RunError::Search(e),
        })?;
    publish(studio, &fitted, sets)
}

/// A fitted model made the project's next version: the model file, its
/// picture, the rewards of every trajectory (for the next queries), the
/// certificate, and the result record written beside them.
fn publish(studio: &Studio, fitted: &Fitted, sets: &Sets<'_>) -> Result<Value, RunError> {
    let jobs = &studio.jobs;
    let (ds, idx, train_ds, held) = (sets.rated, sets.idx, sets.train, sets.held);
    let (cfg, trained, fin) = (&fitted.train, &fitted.trained, &fitted.finished);
    let choice = fitted.choice.as_ref().map(|c| c.report.clone());
    let search_seconds = fitted.search_seconds;
    let project = &studio.project;
    let version = project.versions().last().map_or(1, |v| v + 1);
    let model_path = project.model_path(version, "r4");
    std::fs::create_dir_all(project.models_dir())
        .map_err(|e| StudioError::io(&project.models_dir(), e))?;
    r4_infer::write_atomic(&model_path, |f| std::io::Write::write_all(f, &fin.bytes))
        .map_err(|e| StudioError::io(&model_path, e))?;
    let owned =
        r4_infer::OwnedModel::from_bytes(&fin.bytes).map_err(|e| RunError::Other(e.to_string()))?;
    let model = owned.model();
    let all = &*studio.data();
    let pred_all = crate::eval::returns(&model, all, cfg.threads)
        .map_err(|e| RunError::Other(e.to_string()))?;
    let tac_all = all
        .true_return
        .as_ref()
        .and_then(|t| kendall_tau_b(&pred_all, t));
    let pred_rated: Vec<f64> = idx.iter().map(|&i| pred_all[i]).collect();
    // Raters see the ratings' side only: true returns (and TAC) are for the
    // owner's evaluation view (`--evaluation`).
    let shown = if studio.cfg.evaluation {
        ds.clone()
    } else {
        Dataset {
            true_return: None,
            ..ds.clone()
        }
    };
    let m_rated = Metrics::of(&pred_rated, &shown);
    // The picture of every rated trajectory by class.
    let svg_path = project.model_path(version, "svg");
    let title =
        crate::plot::eval_title(&format!("model {version:04}, rated trajectories"), &m_rated);
    let names = studio.project.labels.clone();
    crate::plot::write_eval_named(
        &svg_path,
        crate::plot::Format::Svg,
        &shown,
        &pred_rated,
        &title,
        Some(&names),
    )
    .map_err(|e| RunError::Other(e.to_string()))?;
    let certificate = certificate(ds, cfg.state_only);
    let (scores, why) = query_scores(&model, all, &pred_all, &pred_rated, ds, cfg.state_only);
    *jobs.latest.lock().unwrap_or_else(|p| p.into_inner()) = Some(Arc::new(Latest { scores, why }));
    let result = json!({
        "version": version,
        "model": format!("models/model-{version:04}.r4"),
        "picture": format!("models/model-{version:04}.svg"),
        "trained_on": train_ds.len(),
        "held_out": held.map_or(0, |h| h.len()),
        "held_out_pairwise_accuracy": fin.test.and_then(|m| m.pairwise_accuracy),
        "held_out_tac": fin.test.and_then(|m| m.tau_b).filter(|_| studio.cfg.evaluation),
        "train_pairwise_accuracy": fin.train.pairwise_accuracy,
        "tac_all": tac_all.filter(|_| studio.cfg.evaluation),
        "trajectories": all.len(),
        "certificate": certificate,
        "steps": cfg.steps,
        "members": cfg.ensemble,
        "loss": cfg.loss,
        "l2": cfg.l2,
        "output_activation": cfg.output_activation.name(),
        "l2_choice": choice,
        "seconds": trained.seconds,
        "search_seconds": search_seconds,
        "reward_stats": fitted.reward.json(),
    });
    let json_path = project.model_path(version, "json");
    let text = serde_json::to_vec_pretty(&result).expect("json serializes");
    r4_infer::write_atomic(&json_path, |f| std::io::Write::write_all(f, &text))
        .map_err(|e| StudioError::io(&json_path, e))?;
    Ok(result)
}

/// After a restart: the query scores of the latest saved model, so that
/// "most informative" goes on from it (nothing when there is no model, or it
/// does not fit the data).
pub(crate) fn restore_scores(studio: &Studio) {
    let project = &studio.project;
    let Some(&v) = project.versions().last() else {
        return;
    };
    let Ok(bytes) = std::fs::read(project.model_path(v, "r4")) else {
        return;
    };
    let Ok(owned) = r4_infer::OwnedModel::from_bytes(&bytes) else {
        return;
    };
    let model = owned.model();
    let all = studio.data();
    let Ok(pred_all) = crate::eval::returns(&model, &all, studio.cfg.recipe.train.threads) else {
        return;
    };
    let Ok((rated, idx)) = studio.rated_dataset() else {
        return;
    };
    let pred_rated: Vec<f64> = idx.iter().map(|&i| pred_all[i]).collect();
    let state_only = !model.spec().uses_action;
    let (scores, why) = query_scores(&model, &all, &pred_all, &pred_rated, &rated, state_only);
    *studio.jobs.latest.lock().unwrap_or_else(|p| p.into_inner()) =
        Some(Arc::new(Latest { scores, why }));
}

/// The certificate's verdict for a linear reward `w·[s, a]` on the rated
/// trajectories.
fn certificate(ds: &Dataset, state_only: bool) -> Value {
    let opts = crate::certify::ReportOptions {
        features: crate::certify::FeatureConfig {
            state_only,
            ..crate::certify::FeatureConfig::default()
        },
        soft: false,
        ..crate::certify::ReportOptions::default()
    };
    match crate::certify::report(ds, &opts, None) {
        Ok(r) => json!({
            "feasible": r.cert.feasible,
            "margin": r.cert.margin,
            "conflicts": r.cert.conflicts.len(),
            "verdict": if r.cert.feasible {
                "a linear reward respects every rating"
            } else {
                "no linear reward respects every rating"
            },
        }),
        Err(e) => json!({ "error": e.to_string() }),
    }
}

/// Query scores of every trajectory under the new model (higher: ask
/// sooner); see [`super::Strategy::Informative`].
fn query_scores(
    model: &r4_infer::Model<'_>,
    all: &Dataset,
    pred_all: &[f64],
    pred_rated: &[f64],
    rated: &Dataset,
    state_only: bool,
) -> (Vec<f64>, &'static str) {
    let k = model.members();
    let spread = std_of(pred_all).max(1e-12);
    if k >= 2 {
        let mut out = vec![0f32; k];
        let scores = (0..all.len())
            .map(|i| {
                let mut r = vec![0f64; k];
                for t in all.offsets[i]..all.offsets[i + 1] {
                    let obs = &all.obs[t * all.obs_dim..(t + 1) * all.obs_dim];
                    let act = if state_only {
                        &[][..]
                    } else {
                        &all.act[t * all.act_dim..(t + 1) * all.act_dim]
                    };
                    if model.member_rewards(obs, act, &mut out).is_ok() {
                        for (x, &o) in r.iter_mut().zip(&out) {
                            *x += o as f64;
                        }
                    }
                }
                std_of(&r) / spread
            })
            .collect();
        return (scores, "largest ensemble disagreement");
    }
    // One member: nearness to a boundary between adjacent classes' mean
    // predicted returns.
    let mut means: Vec<f64> = (0..rated.num_classes as u32)
        .filter_map(|c| {
            let v: Vec<f64> = pred_rated
                .iter()
                .zip(&rated.ratings)
                .filter(|&(_, &r)| r == c)
                .map(|(&p, _)| p)
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let bounds: Vec<f64> = means.windows(2).map(|w| (w[0] + w[1]) / 2.0).collect();
    let scores = pred_all
        .iter()
        .map(|&p| {
            -bounds
                .iter()
                .map(|b| (p - b).abs())
                .fold(f64::INFINITY, f64::min)
                / spread
        })
        .collect();
    (scores, "predicted return nearest a class boundary")
}

fn std_of(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}
