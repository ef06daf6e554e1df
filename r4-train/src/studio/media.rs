//! The studio's media answers: frames, videos (with byte ranges, only
//! regular files inside the videos folder) and saved model files.

use axum::body::Body as HttpBody;
use axum::extract::{Path as UrlPath, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};

use super::respond::{App, error, traj_index};

pub(super) async fn frame(
    State(app): State<App>,
    UrlPath((i, t)): UrlPath<(String, usize)>,
) -> Response {
    let i = match traj_index(&app, &i) {
        Ok(i) => i,
        Err(r) => return r,
    };
    let pool = app.studio.pool();
    if !pool.has_frames() {
        return error(StatusCode::NOT_FOUND, "the data has no frames");
    }
    let Some((rgb, width, height)) = pool.frame(i, t) else {
        return error(StatusCode::NOT_FOUND, "no such frame");
    };
    let mut png = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let res = enc.write_header().and_then(|mut w| w.write_image_data(rgb));
        if let Err(e) = res {
            return error(StatusCode::INTERNAL_SERVER_ERROR, e.to_string());
        }
    }
    ([(header::CONTENT_TYPE, "image/png")], png).into_response()
}

/// The bytes `start..=end` a `Range: bytes=…` header asks of `len` bytes
/// (one range; `None` for none or one that cannot be served).
fn byte_range(h: &HeaderMap, len: u64) -> Option<(u64, u64)> {
    let spec = h
        .get(header::RANGE)?
        .to_str()
        .ok()?
        .strip_prefix("bytes=")?;
    let (a, b) = spec.split_once('-')?;
    let (start, end) = if a.is_empty() {
        let n: u64 = b.parse().ok()?;
        (len.checked_sub(n.min(len))?, len.checked_sub(1)?)
    } else {
        let start: u64 = a.parse().ok()?;
        let end = if b.is_empty() {
            len.checked_sub(1)?
        } else {
            b.parse::<u64>().ok()?.min(len.checked_sub(1)?)
        };
        (start, end)
    };
    (start <= end && end < len).then_some((start, end))
}

pub(super) async fn video(
    State(app): State<App>,
    UrlPath(i): UrlPath<String>,
    headers: HeaderMap,
) -> Response {
    let i = match traj_index(&app, &i) {
        Ok(i) => i,
        Err(r) => return r,
    };
    let Some(dir) = app.studio.cfg.videos.clone() else {
        return error(StatusCode::NOT_FOUND, "no --videos folder was given");
    };
    // Only `<index>.mp4` / `<index>.webm` inside the folder given.
    for (ext, kind) in [("mp4", "video/mp4"), ("webm", "video/webm")] {
        let p = dir.join(format!("{i}.{ext}"));
        // A link (to anywhere) is not a video of the folder: only regular
        // files are served.
        match tokio::fs::symlink_metadata(&p).await {
            Ok(m) if m.file_type().is_file() => {}
            _ => continue,
        }
        let Ok(file) = tokio::fs::File::open(&p).await else {
            continue;
        };
        let Ok(meta) = file.metadata().await else {
            continue;
        };
        if !meta.is_file() {
            continue;
        }
        let len = meta.len();
        // Ranges, so that the browser can seek; the bytes stream from the
        // file, so a long video is never held in memory whole.
        let (status, start, end) = if headers.contains_key(header::RANGE) {
            let Some((a, b)) = byte_range(&headers, len) else {
                let mut r = error(StatusCode::RANGE_NOT_SATISFIABLE, "bad range");
                if let Ok(v) = HeaderValue::from_str(&format!("bytes */{len}")) {
                    r.headers_mut().insert(header::CONTENT_RANGE, v);
                }
                return r;
            };
            (StatusCode::PARTIAL_CONTENT, a, b + 1)
        } else {
            (StatusCode::OK, 0, len)
        };
        let body = match file_part(file, start, end - start).await {
            Ok(b) => b,
            Err(e) => {
                return error(
                    StatusCode::INTERNAL_SERVER_ERROR,
                    format!("cannot read video {i}.{ext}: {e}"),
                );
            }
        };
        let mut r = (status, [(header::CONTENT_TYPE, kind)], body).into_response();
        let h = r.headers_mut();
        h.insert(header::ACCEPT_RANGES, HeaderValue::from_static("bytes"));
        if let Ok(v) = HeaderValue::from_str(&(end - start).to_string()) {
            h.insert(header::CONTENT_LENGTH, v);
        }
        if status == StatusCode::PARTIAL_CONTENT
            && let Ok(v) = HeaderValue::from_str(&format!("bytes {start}-{}/{len}", end - 1))
        {
            h.insert(header::CONTENT_RANGE, v);
        }
        return r;
    }
    error(
        StatusCode::NOT_FOUND,
        format!("no video {i}.mp4 or {i}.webm in the --videos folder"),
    )
}

/// How many bytes of a video one read hands to the connection.
const VIDEO_CHUNK: usize = 64 * 1024;

/// A body of the `count` bytes of `file` from `start`, read in
/// [`VIDEO_CHUNK`]s as the connection takes them. A file that ends early
/// (shortened while served) ends the body with an error, so the client sees
/// a broken transfer rather than a short video.
async fn file_part(mut file: tokio::fs::File, start: u64, count: u64) -> std::io::Result<HttpBody> {
    use tokio::io::{AsyncReadExt, AsyncSeekExt};
    file.seek(std::io::SeekFrom::Start(start)).await?;
    let stream = futures_util::stream::unfold((file, count), |(mut file, left)| async move {
        if left == 0 {
            return None;
        }
        let mut buf = vec![0u8; VIDEO_CHUNK.min(usize::try_from(left).unwrap_or(VIDEO_CHUNK))];
        match file.read(&mut buf).await {
            Ok(0) => Some((
                Err(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    "the video file ended early",
                )),
                (file, 0),
            )),
            Ok(n) => {
                buf.truncate(n);
                Some((Ok(axum::body::Bytes::from(buf)), (file, left - n as u64)))
            }
            Err(e) => Some((Err(e), (file, 0))),
        }
    });
    Ok(HttpBody::from_stream(stream))
}

fn model_name_ok(name: &str) -> Option<&'static str> {
    let rest = name.strip_prefix("model-")?;
    let (num, ext) = rest.split_once('.')?;
    if num.len() != 4 || !num.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    match ext {
        "r4" => Some("application/octet-stream"),
        "json" => Some("application/json"),
        "svg" => Some("image/svg+xml"),
        _ => None,
    }
}

pub(super) async fn model_file(State(app): State<App>, UrlPath(file): UrlPath<String>) -> Response {
    let Some(kind) = model_name_ok(&file) else {
        return error(StatusCode::NOT_FOUND, "no such model file");
    };
    let p = app.studio.project.models_dir().join(&file);
    match tokio::fs::read(&p).await {
        Ok(b) => {
            let mut r = ([(header::CONTENT_TYPE, kind)], b).into_response();
            if kind == "image/svg+xml" {
                // An SVG opened on its own must not run anything.
                r.headers_mut().insert(
                    header::CONTENT_SECURITY_POLICY,
                    HeaderValue::from_static("default-src 'none'; style-src 'unsafe-inline'"),
                );
            }
            r
        }
        Err(_) => error(StatusCode::NOT_FOUND, "no such model file"),
    }
}
