//! The studio's read-only answers: its state, one trajectory (blind to
//! other raters' ratings until one has rated it), and the next trajectory
//! to rate.

use std::sync::Arc;

use axum::extract::{Json, Path as UrlPath, Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::{Value, json};

use super::next::Strategy;
use super::respond::{App, error, traj_index};

pub(super) async fn state(State(app): State<App>) -> Response {
    let s = &app.studio;
    let data = s.data();
    let (counts, rated, raters, per_rater, pace) = {
        let b = s.lock();
        let pace = b.ratings.pace();
        let (counts, rated) = b.ratings.counts();
        let raters = b.ratings.raters().to_vec();
        let per: Vec<(String, usize)> = raters
            .iter()
            .map(|r| (r.clone(), b.ratings.standing_count(r)))
            .collect();
        (counts, rated, raters, per, pace)
    };
    Json(json!({
        "data": s.cfg.data.as_ref().and_then(|d| d.file_name()).map(|n| n.to_string_lossy().into_owned()),
        "live": s.cfg.live,
        "project": s.project.dir.display().to_string(),
        "trajectories": data.len(),
        "classes": s.project.classes,
        "labels": s.project.labels,
        "counts": counts,
        "rated": rated,
        "raters": raters,
        "per_rater": per_rater,
        "pace": pace,
        "rater": s.cfg.rater,
        "recovery": s.recovery.as_ref().map(|r| r.to_string()),
        "warnings": s.warnings,
        "view": s.view(),
        "training": *s.jobs.status.borrow(),
        "versions": s.project.versions(),
        "default_steps": s.cfg.recipe.train.steps,
        "has_true_return": data.true_return.is_some(),
        "evaluation": s.cfg.evaluation,
    }))
    .into_response()
}

#[derive(Deserialize)]
pub(super) struct TrajQuery {
    /// The rater asking: others' ratings are shown only once they have
    /// rated it themselves (unless the studio shows them: `--show-others`;
    /// without a rater, all are shown).
    rater: Option<String>,
}

pub(super) async fn trajectory(
    State(app): State<App>,
    UrlPath(i): UrlPath<String>,
    Query(q): Query<TrajQuery>,
) -> Response {
    let i = match traj_index(&app, &i) {
        Ok(i) => i,
        Err(r) => return r,
    };
    let ds = app.studio.data();
    let (a, b) = (ds.offsets[i], ds.offsets[i + 1]);
    let chan = |v: &[f32], d: usize| -> Vec<Vec<f32>> {
        (0..d)
            .map(|k| (a..b).map(|t| v[t * d + k]).collect())
            .collect()
    };
    let all = app.studio.lock().ratings.of(i);
    // Blind rating: a rater does not see how others rated a trajectory
    // before rating it.
    let asker = q.rater.as_deref();
    // A request that names no rater (a script of the project's owner) sees
    // them all; the page always names its rater.
    let seen =
        app.studio.cfg.show_others || asker.is_none_or(|me| all.iter().any(|(r, _)| r == me));
    let (shown, hidden): (Vec<_>, Vec<_>) = all
        .into_iter()
        .partition(|(r, _)| seen || Some(r.as_str()) == asker);
    let ratings: Vec<Value> = shown
        .into_iter()
        .map(|(r, g)| json!({ "rater": r, "rating": g.rating, "time_ms": g.time_ms, "seq": g.seq }))
        .collect();
    Json(json!({
        "traj": i,
        "len": b - a,
        "obs": chan(&ds.obs, ds.obs_dim),
        "act": chan(&ds.act, ds.act_dim),
        "ratings": ratings,
        "hidden": hidden.len(),
    }))
    .into_response()
}

#[derive(Deserialize)]
pub(super) struct NextQuery {
    strategy: Option<Strategy>,
    rater: Option<String>,
    after: Option<usize>,
    skip: Option<String>,
}

pub(super) async fn next(State(app): State<App>, Query(q): Query<NextQuery>) -> Response {
    let rater = q.rater.unwrap_or_else(|| app.studio.cfg.rater.clone());
    let skip: Vec<usize> = q
        .skip
        .as_deref()
        .unwrap_or("")
        .split(',')
        .filter_map(|s| s.parse().ok())
        .take(10_000)
        .collect();
    let studio = Arc::clone(&app.studio);
    let strategy = q.strategy.unwrap_or_default();
    let after = q.after;
    match tokio::task::spawn_blocking(move || studio.next_for(strategy, &rater, after, &skip)).await
    {
        Ok(Some((i, why))) => Json(json!({ "traj": i, "reason": why })).into_response(),
        Ok(None) => {
            Json(json!({ "traj": null, "reason": "every trajectory is rated" })).into_response()
        }
        Err(e) => error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
    }
}
