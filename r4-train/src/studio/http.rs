//! The studio's HTTP server.
//!
//! * Every request must carry the token: the `X-R4-Token` header, or a
//!   `token` query parameter on GETs (the first page load, images, the event
//!   stream). It is compared in constant time.
//! * The `Host` header must name the bound address (`127.0.0.1:PORT`,
//!   `localhost:PORT`, or the `--bind` address; bound to every interface,
//!   any IP address with the port): a DNS-rebinding page, whose Host is a
//!   name that resolves to the machine, is refused.
//! * Requests that change anything are POSTs with a JSON body (at most
//!   [`MAX_BODY_BYTES`]) and the token in the header, never in the URL. No
//!   CORS headers are sent, so another origin cannot read any answer.
//! * Responses are `no-store`, `nosniff`, `no-referrer`, and the page runs
//!   under a content security policy allowing only its own scripts.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::Arc;

use axum::Router;
use axum::body::Body as HttpBody;
use axum::extract::{DefaultBodyLimit, Json, Path as UrlPath, Request, State};
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use serde_json::{Value, json};

use super::media::{frame, model_file, video};
use super::respond::{App, blocking, error, harden};
use super::{Studio, StudioError, training};
use super::{live_http, views};

/// Largest request body accepted.
pub const MAX_BODY_BYTES: usize = 64 * 1024;

const INDEX_HTML: &str = include_str!("assets/index.html");
const STUDIO_JS: &str = include_str!("assets/studio.js");
const STUDIO_CSS: &str = include_str!("assets/studio.css");
const UPLOT_JS: &str = include_str!("assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("assets/uPlot.min.css");

/// A bound studio server.
pub struct Server {
    listener: std::net::TcpListener,
    app: App,
    addr: SocketAddr,
}

fn random_token() -> Result<String, StudioError> {
    let mut b = [0u8; 24];
    getrandom::fill(&mut b).map_err(|e| {
        StudioError::Config(format!("no operating-system randomness for the token: {e}"))
    })?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// Equal in constant time (for equal lengths; the length is not secret).
fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Server {
    pub(crate) fn bind(studio: Arc<Studio>) -> Result<Self, StudioError> {
        let cfg = &studio.cfg;
        let want = SocketAddr::new(cfg.bind, cfg.port);
        let listener = std::net::TcpListener::bind(want).map_err(|e| StudioError::Bind {
            addr: want.to_string(),
            source: e,
        })?;
        let addr = listener.local_addr().map_err(|e| StudioError::Bind {
            addr: want.to_string(),
            source: e,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|e| StudioError::Bind {
                addr: addr.to_string(),
                source: e,
            })?;
        let token: Arc<str> = match &cfg.token {
            Some(t) => t.as_str().into(),
            None => random_token()?.into(),
        };
        let port = addr.port();
        let mut hosts = vec![format!("{}", SocketAddr::new(cfg.bind, port))];
        if cfg.bind.is_loopback() || cfg.bind.is_unspecified() {
            hosts.push(format!("127.0.0.1:{port}"));
            hosts.push(format!("localhost:{port}"));
            hosts.push(format!("[::1]:{port}"));
        }
        let any_ip = cfg.bind.is_unspecified().then_some(port);
        Ok(Self {
            listener,
            app: App {
                studio,
                token,
                hosts: Arc::new(hosts),
                any_ip,
            },
            addr,
        })
    }

    /// The address served.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL to open, with the token.
    pub fn url(&self) -> String {
        format!("http://{}/?token={}", self.addr, self.app.token)
    }

    /// The access token.
    pub fn token(&self) -> &str {
        &self.app.token
    }

    /// Serves until the process ends.
    pub fn run(self) -> Result<(), StudioError> {
        self.run_until(std::future::pending())
    }

    /// Serves on a thread of its own until [`Running::stop`].
    pub fn spawn(self) -> Result<Running, StudioError> {
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::Builder::new()
            .name("r4-studio".into())
            .spawn(move || {
                self.run_until(async {
                    rx.await.ok();
                })
            })
            .map_err(|e| StudioError::Config(format!("cannot start the server thread: {e}")))?;
        Ok(Running {
            stop: Some(tx),
            thread: Some(thread),
        })
    }

    fn run_until(
        self,
        stop: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> Result<(), StudioError> {
        let addr = self.addr.to_string();
        let bind_err = |e: std::io::Error| StudioError::Bind {
            addr: addr.clone(),
            source: e,
        };
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_io()
            .enable_time()
            .thread_name("r4-studio-http")
            .build()
            .map_err(bind_err)?;
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(self.listener).map_err(bind_err)?;
            axum::serve(listener, router(self.app))
                .with_graceful_shutdown(stop)
                .await
                .map_err(bind_err)
        })
    }
}

/// A server running on its own thread (see [`Server::spawn`]).
pub struct Running {
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<(), StudioError>>>,
}

impl Running {
    /// Stops accepting connections, lets open requests finish, and waits for
    /// the server thread.
    pub fn stop(mut self) -> Result<(), StudioError> {
        if let Some(tx) = self.stop.take() {
            tx.send(()).ok();
        }
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(StudioError::Config("the server thread panicked".into())),
            None => Ok(()),
        }
    }
}

fn router(app: App) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/favicon.ico", get(favicon))
        .route("/assets/{name}", get(asset))
        .route("/api/state", get(views::state))
        .route("/api/traj/{i}", get(views::trajectory))
        .route("/api/traj/{i}/frame/{t}", get(frame))
        .route("/api/traj/{i}/video", get(video))
        .route("/api/next", get(views::next))
        .route("/api/rate", post(rate))
        .route("/api/undo", post(undo))
        .route("/api/train", post(train))
        .route("/api/train/cancel", post(cancel))
        .route("/api/train/status", get(train_status))
        .route("/api/events", get(events))
        .route("/api/models/{file}", get(model_file))
        .route("/api/agreement", get(agreement))
        .route("/api/export", post(export))
        .route("/api/export/{file}", get(export_file))
        .route("/api/live/ratings", get(live_http::ratings))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        // A batch may hold frames: up to the data's own input limit.
        .route(
            "/api/live/submit",
            post(live_http::submit).layer(DefaultBodyLimit::max(
                usize::try_from(app.studio.cfg.load.max_input_bytes).unwrap_or(usize::MAX),
            )),
        )
        .layer(middleware::from_fn_with_state(app.clone(), guard))
        .with_state(app)
}

/// The token of a request: the header, or (GET only) the query parameter.
fn request_token(req: &Request) -> Option<&str> {
    if let Some(v) = req.headers().get("x-r4-token") {
        return v.to_str().ok();
    }
    if req.method() != Method::GET {
        return None;
    }
    req.uri()
        .query()?
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
}

/// The page has no icon: an empty answer, so the browser's own request for
/// one is not an error in its console.
async fn favicon() -> Response {
    StatusCode::NO_CONTENT.into_response()
}

async fn guard(State(app): State<App>, req: Request, next: Next) -> Response {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .map(|h| h.to_ascii_lowercase());
    let allowed = |h: &String| {
        app.hosts.contains(h)
            || app
                .any_ip
                .is_some_and(|port| h.parse::<SocketAddr>().is_ok_and(|a| a.port() == port))
    };
    if !host.is_some_and(|h| allowed(&h)) {
        return error(
            StatusCode::FORBIDDEN,
            "this Host is not the address r4 studio serves on",
        );
    }
    if req.uri().path() == "/favicon.ico" && req.method() == Method::GET {
        return next.run(req).await;
    }
    let ok = request_token(&req).is_some_and(|t| same(t.as_bytes(), app.token.as_bytes()));
    if !ok {
        let why = if req.method() == Method::GET {
            "missing or wrong token: open the URL r4 studio printed"
        } else {
            "missing or wrong token: requests that change anything need the X-R4-Token header"
        };
        return error(StatusCode::UNAUTHORIZED, why);
    }
    if req.method() == Method::POST {
        // A batch of trajectories is an .npz; everything else is JSON.
        let want = if req.uri().path() == "/api/live/submit" {
            "application/octet-stream"
        } else {
            "application/json"
        };
        let fits = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| v.starts_with(want));
        if !fits {
            return error(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                format!("this POST body must be {want}"),
            );
        }
    }
    // A body that never arrives (a declared length with no bytes behind it)
    // must not hold the request open: POSTs end within their time.
    let mut resp = if req.method() == Method::POST {
        let limit = app.studio.cfg.post_timeout
            * if req.uri().path() == "/api/live/submit" {
                LIVE_FACTOR
            } else {
                1
            };
        match tokio::time::timeout(limit, next.run(req)).await {
            Ok(r) => r,
            Err(_) => error(
                StatusCode::REQUEST_TIMEOUT,
                format!(
                    "the request did not complete within {} s",
                    limit.as_secs_f64()
                ),
            ),
        }
    } else {
        next.run(req).await
    };
    harden(resp.headers_mut());
    resp
}

/// A live batch's POST may take this many times as long as another (its
/// frames may be large).
const LIVE_FACTOR: u32 = 5;

/// A JSON body whose rejections (too large, malformed, wrong fields) are
/// answered as JSON errors like every other error.
struct Body<T>(T);

impl<T, S> axum::extract::FromRequest<S> for Body<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = Response;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match Json::<T>::from_request(req, state).await {
            Ok(Json(v)) => Ok(Body(v)),
            Err(e) => Err(error(e.status(), e.body_text())),
        }
    }
}

async fn index(State(app): State<App>) -> Response {
    let html = INDEX_HTML.replace("{{TOKEN}}", &app.token);
    let mut r = ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response();
    r.headers_mut().insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; media-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
        ),
    );
    r
}

async fn asset(UrlPath(name): UrlPath<String>) -> Response {
    let (body, kind) = match name.as_str() {
        "studio.js" => (STUDIO_JS, "text/javascript; charset=utf-8"),
        "studio.css" => (STUDIO_CSS, "text/css; charset=utf-8"),
        "uPlot.iife.min.js" => (UPLOT_JS, "text/javascript; charset=utf-8"),
        "uPlot.min.css" => (UPLOT_CSS, "text/css; charset=utf-8"),
        _ => return error(StatusCode::NOT_FOUND, "no such asset"),
    };
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RateBody {
    traj: usize,
    rating: u32,
    rater: String,
}

async fn rate(State(app): State<App>, Body(body): Body<RateBody>) -> Response {
    let studio = Arc::clone(&app.studio);
    let r = blocking(move || {
        let seq = studio.rate(body.traj, body.rating, &body.rater)?;
        let b = studio.lock();
        let (counts, rated) = b.ratings.counts();
        let mine = b.ratings.standing_count(&body.rater);
        Ok(json!({ "saved": true, "seq": seq, "counts": counts, "rated": rated, "mine": mine }))
    })
    .await;
    match r {
        Ok(v) => Json(v).into_response(),
        Err(e) => e,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct UndoBody {
    rater: String,
}

async fn undo(State(app): State<App>, Body(body): Body<UndoBody>) -> Response {
    let studio = Arc::clone(&app.studio);
    let r = blocking(move || {
        let undone = studio.undo(&body.rater)?;
        let b = studio.lock();
        let (counts, rated) = b.ratings.counts();
        let mine = b.ratings.standing_count(&body.rater);
        Ok(json!({
            "undone": undone.map(|(t, r)| json!({ "traj": t, "rating": r })),
            "counts": counts,
            "rated": rated,
            "mine": mine,
        }))
    })
    .await;
    match r {
        Ok(v) => Json(v).into_response(),
        Err(e) => e,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainBody {
    steps: Option<usize>,
}

async fn train(State(app): State<App>, Body(body): Body<TrainBody>) -> Response {
    let studio = Arc::clone(&app.studio);
    match blocking(move || training::start(&studio, body.steps)).await {
        Ok(()) => (StatusCode::ACCEPTED, Json(json!({ "started": true }))).into_response(),
        Err(e) => e,
    }
}

async fn cancel(State(app): State<App>, Body(_): Body<Value>) -> Response {
    Json(json!({ "cancelling": app.studio.jobs.cancel() })).into_response()
}

async fn train_status(State(app): State<App>) -> Response {
    Json(app.studio.jobs.status.borrow().clone()).into_response()
}

async fn events(State(app): State<App>) -> Response {
    let rx = app.studio.jobs.status.subscribe();
    let stream = futures_util::stream::unfold((rx, true), |(mut rx, first)| async move {
        if !first && rx.changed().await.is_err() {
            return None;
        }
        let s = rx.borrow_and_update().clone();
        let ev = Event::default()
            .event("training")
            .json_data(&s)
            .unwrap_or_default();
        Some((Ok::<_, Infallible>(ev), (rx, false)))
    });
    Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response()
}

/// `model-NNNN.{r4,json,svg}` only.
async fn agreement(State(app): State<App>) -> Response {
    let s = &app.studio;
    let (raters, cur) = {
        let b = s.lock();
        let cur: Vec<Vec<Option<u32>>> = b
            .ratings
            .current()
            .into_iter()
            .map(|row| row.into_iter().map(|g| g.map(|g| g.rating)).collect())
            .collect();
        (b.ratings.raters().to_vec(), cur)
    };
    let a = super::agreement::agreement(&raters, &cur, s.project.classes as usize, 20);
    Json(a).into_response()
}

/// The files an export writes, and their types.
const EXPORT_FILES: [(&str, &str); 5] = [
    ("ratings.npz", "application/octet-stream"),
    ("labels.csv", "text/csv; charset=utf-8"),
    ("ratings.csv", "text/csv; charset=utf-8"),
    ("raters.csv", "text/csv; charset=utf-8"),
    ("pace.csv", "text/csv; charset=utf-8"),
];

async fn export(State(app): State<App>, Body(_): Body<Value>) -> Response {
    let studio = Arc::clone(&app.studio);
    match blocking(move || super::export::write(&studio)).await {
        Ok(v) => Json(v).into_response(),
        Err(e) => e,
    }
}

async fn export_file(State(app): State<App>, UrlPath(file): UrlPath<String>) -> Response {
    let Some(&(name, kind)) = EXPORT_FILES.iter().find(|(n, _)| *n == file) else {
        return error(StatusCode::NOT_FOUND, "no such export file");
    };
    let p = app.studio.project.export_dir().join(name);
    match tokio::fs::read(&p).await {
        Ok(b) => {
            let disposition = format!("attachment; filename=\"{name}\"");
            let mut r = ([(header::CONTENT_TYPE, kind)], HttpBody::from(b)).into_response();
            if let Ok(v) = HeaderValue::from_str(&disposition) {
                r.headers_mut().insert(header::CONTENT_DISPOSITION, v);
            }
            r
        }
        Err(_) => error(
            StatusCode::NOT_FOUND,
            "not exported yet: press Export first",
        ),
    }
}
