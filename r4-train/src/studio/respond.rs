//! What every studio handler shares: the server's state, hardened error
//! answers, and running blocking work off the async threads.

use std::sync::Arc;

use axum::extract::Json;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde_json::json;

use super::{RequestError, Studio};

#[derive(Clone)]
pub(super) struct App {
    pub(super) studio: Arc<Studio>,
    pub(super) token: Arc<str>,
    pub(super) hosts: Arc<Vec<String>>,
    /// Bound to every interface (`0.0.0.0` / `::`): any IP-literal Host with
    /// the port is the bound address (a DNS-rebinding page has a name).
    pub(super) any_ip: Option<u16>,
}

/// A JSON error answer with the hardening headers.
pub(super) fn error(status: StatusCode, msg: impl Into<String>) -> Response {
    let mut r = (status, Json(json!({ "error": msg.into() }))).into_response();
    harden(r.headers_mut());
    r
}

/// The headers every answer carries.
pub(super) fn harden(h: &mut HeaderMap) {
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
}

/// The answer to a refused request.
pub(super) fn request_error(e: RequestError) -> Response {
    match e {
        RequestError::Bad(m) => error(StatusCode::BAD_REQUEST, m),
        RequestError::Busy(m) => error(StatusCode::CONFLICT, m),
        RequestError::Failed(e) => {
            error(StatusCode::INTERNAL_SERVER_ERROR, format!("not saved: {e}"))
        }
    }
}

/// Runs `f` on the blocking pool; its refusal as an answer.
pub(super) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, RequestError> + Send + 'static,
) -> Result<T, Response> {
    match tokio::task::spawn_blocking(f).await {
        Ok(r) => r.map_err(request_error),
        Err(e) => Err(error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())),
    }
}

/// Trajectory `i` of the data, or a 404.
pub(super) fn traj_index(app: &App, i: &str) -> Result<usize, Response> {
    let n = app.studio.pool().len();
    i.parse::<usize>().ok().filter(|&i| i < n).ok_or_else(|| {
        error(
            StatusCode::NOT_FOUND,
            format!("no trajectory {i:?} (the data holds {})", n),
        )
    })
}
