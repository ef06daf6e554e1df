//! The live studio's answers: a job submits batches of trajectories and
//! waits for their ratings.
//!
//! * `POST /api/live/submit?batch=NAME[&priority=P0,P1,…]`, body an `.npz`
//!   (`application/octet-stream`, at most the data's input limit): answers
//!   `{first, count, existed}` once the batch is on disk.
//! * `GET /api/live/ratings?cursor=C[&wait=SECONDS]`: answers as soon as a
//!   rating record numbered `C` or later is on disk (or after `wait`, at
//!   most [`MAX_WAIT_SECONDS`]): `{cursor, ratings: [{traj, batch, row,
//!   rating, raters}], pending}`, each trajectory whose combined rating
//!   changed in those records with that rating (`null`: no longer rated),
//!   the cursor to ask with next, and how many submitted trajectories
//!   nobody has rated. Cursor 0 (the default) asks for everything.

use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::{Value, json};

use super::respond::{App, blocking, error};

/// The longest a ratings request waits for a new record.
pub const MAX_WAIT_SECONDS: f64 = 60.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SubmitQuery {
    batch: String,
    priority: Option<String>,
}

pub(super) async fn submit(
    State(app): State<App>,
    Query(q): Query<SubmitQuery>,
    body: Bytes,
) -> Response {
    let priority: Result<Vec<f64>, _> = match q.priority.as_deref() {
        None | Some("") => Ok(Vec::new()),
        Some(p) => p.split(',').map(str::parse::<f64>).collect(),
    };
    let Ok(priority) = priority else {
        return error(
            StatusCode::BAD_REQUEST,
            "priority must be numbers separated by commas",
        );
    };
    let studio = Arc::clone(&app.studio);
    match blocking(move || studio.submit(&q.batch, &body, &priority)).await {
        Ok(l) => axum::Json(json!(l)).into_response(),
        Err(e) => e,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RatingsQuery {
    cursor: Option<u64>,
    wait: Option<f64>,
}

pub(super) async fn ratings(State(app): State<App>, Query(q): Query<RatingsQuery>) -> Response {
    let cursor = q.cursor.unwrap_or(0);
    let wait = q.wait.unwrap_or(0.0);
    if !(0.0..=MAX_WAIT_SECONDS).contains(&wait) {
        return error(
            StatusCode::BAD_REQUEST,
            format!("wait must be 0 to {MAX_WAIT_SECONDS} seconds"),
        );
    }
    let mut rx = app.studio.seq_watch();
    if *rx.borrow_and_update() <= cursor {
        // Woken by the next record on disk, or the wait runs out.
        let _ = tokio::time::timeout(Duration::from_secs_f64(wait), rx.changed()).await;
    }
    Json(changes(&app, cursor)).into_response()
}

use axum::Json;

/// The combined ratings that changed in records `cursor` on, with where
/// each trajectory came from.
fn changes(app: &App, cursor: u64) -> Value {
    let s = &app.studio;
    let (changed, next, combined, all) = {
        let b = s.lock();
        let (changed, next) = b.ratings.changed_since(cursor);
        let combined: Vec<(Option<u32>, usize)> = changed
            .iter()
            .map(|&t| (b.ratings.combined(t), b.ratings.of(t).len()))
            .collect();
        (changed, next, combined, b.ratings.combined_all())
    };
    let pool = s.pool();
    let origin = |t: usize| pool.origin.get(t).cloned().flatten();
    let ratings: Vec<Value> = changed
        .iter()
        .zip(&combined)
        .map(|(&t, &(rating, raters))| {
            let o = origin(t);
            json!({
                "traj": t,
                "batch": o.as_ref().map(|o| o.0.to_string()),
                "row": o.as_ref().map(|o| o.1),
                "rating": rating,
                "raters": raters,
            })
        })
        .collect();
    let pending = (0..pool.len())
        .filter(|&t| pool.origin[t].is_some() && all.get(t).copied().flatten().is_none())
        .count();
    json!({ "cursor": next, "ratings": ratings, "pending": pending })
}
