//! The studio as raters and an attacker meet it: blind rating, each rater's
//! own count, names that could pass for another, requests that never end,
//! links out of the videos folder, a second tear of the journal, the
//! informative order after a restart, and what the model picture shows.
#![cfg(feature = "studio")]

use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use r4_train::data::write_dataset_npz;
use r4_train::fit::Recipe;
use r4_train::studio::{Studio, StudioConfig};
use r4_train::train::TrainConfig;
use serde_json::{Value, json};

#[path = "common/studio.rs"]
mod studio_util;

use studio_util::{TOKEN, json as http, raw as raw_bytes, start};

fn config(dir: &Path, n: usize) -> StudioConfig {
    let (ds, th) = r4_train::sim::arm::generate(n, 3, 7);
    let p = dir.join("arm.npz");
    if !p.exists() {
        write_dataset_npz(&p, &ds, &th).unwrap();
    }
    let mut cfg = StudioConfig::new(&p, dir.join("proj"));
    cfg.recipe = Recipe::fixed(TrainConfig {
        steps: 40,
        hidden: vec![8],
        ensemble: 2,
        threads: 1,
        eval_every: 20,
        ..TrainConfig::default()
    });
    cfg
}

/// [`raw_bytes`] with the body as text.
fn raw(addr: SocketAddr, bytes: &[u8]) -> (u16, String) {
    let (s, b) = raw_bytes(addr, bytes);
    (s, String::from_utf8_lossy(&b).into_owned())
}

fn rate(addr: SocketAddr, traj: usize, rating: u32, rater: &str) -> (u16, Value) {
    http(
        addr,
        "POST",
        "/api/rate",
        Some(json!({ "traj": traj, "rating": rating, "rater": rater })),
    )
}

#[test]
fn raters_rate_blind_and_see_their_own_count() {
    let dir = tempfile::tempdir().unwrap();
    let (a, running) = start(config(dir.path(), 12));
    assert_eq!(rate(a, 0, 2, "ann").1["mine"], 1);
    assert_eq!(rate(a, 1, 0, "ann").1["mine"], 2);
    // Bob's first rating: his count is his own, the total is everyone's.
    let (_, r) = rate(a, 5, 1, "bob");
    assert_eq!(
        (r["mine"].as_u64(), r["rated"].as_u64()),
        (Some(1), Some(3))
    );
    // Before rating trajectory 0, bob sees that someone rated it, not how.
    let (_, t) = http(a, "GET", "/api/traj/0?rater=bob", None);
    assert_eq!(
        (t["ratings"].as_array().unwrap().len(), t["hidden"].as_u64()),
        (0, Some(1)),
        "{t}"
    );
    // Ann sees her own.
    let (_, t) = http(a, "GET", "/api/traj/0?rater=ann", None);
    assert_eq!(
        (t["ratings"][0]["rater"].as_str(), t["hidden"].as_u64()),
        (Some("ann"), Some(0))
    );
    // Once bob has rated it, both ratings show.
    rate(a, 0, 1, "bob");
    let (_, t) = http(a, "GET", "/api/traj/0?rater=bob", None);
    assert_eq!(
        (t["ratings"].as_array().unwrap().len(), t["hidden"].as_u64()),
        (2, Some(0))
    );
    // Names that could pass for another are refused.
    for name in [" ann", "ann ", "   ", "an\u{200b}n", "\u{202e}nna", "a\tb"] {
        let (s, v) = rate(a, 3, 1, name);
        assert!(
            s == 400 && v["error"].as_str().unwrap().contains("rater name"),
            "{name:?}: {v}"
        );
    }
    // Undo answers with the rater's own count too.
    let (_, u) = http(a, "POST", "/api/undo", Some(json!({ "rater": "ann" })));
    assert_eq!(u["mine"], 1, "{u}");
    running.stop().unwrap();
    // --show-others shows every rating before one rates.
    let cfg = StudioConfig {
        show_others: true,
        ..config(dir.path(), 12)
    };
    let (a, running) = start(cfg);
    let (_, t) = http(a, "GET", "/api/traj/5?rater=carol", None);
    assert_eq!(
        (t["ratings"].as_array().unwrap().len(), t["hidden"].as_u64()),
        (1, Some(0))
    );
    running.stop().unwrap();
}

#[test]
fn a_body_that_never_arrives_is_answered_and_the_icon_needs_no_token() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = StudioConfig {
        post_timeout: Duration::from_secs(1),
        ..config(dir.path(), 6)
    };
    let (a, running) = start(cfg);
    let t0 = Instant::now();
    let (s, body) = raw(
        a,
        format!(
            "POST /api/rate HTTP/1.1\r\nHost: {a}\r\nX-R4-Token: {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{{}}"
        )
        .as_bytes(),
    );
    assert_eq!(s, 408, "{body}");
    assert!(t0.elapsed() < Duration::from_secs(20));
    let (s, _) = raw(
        a,
        format!("GET /favicon.ico HTTP/1.1\r\nHost: {a}\r\nConnection: close\r\n\r\n").as_bytes(),
    );
    assert_eq!(s, 204);
    running.stop().unwrap();
}

#[test]
fn a_second_tear_at_the_same_offset_keeps_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), 6);
    let proj = cfg.project.clone();
    let (a, running) = start(cfg);
    for t in 0..3 {
        assert_eq!(rate(a, t, 1, "ann").0, 200);
    }
    running.stop().unwrap();
    let j = proj.join("journal.r4j");
    let whole = std::fs::read(&j).unwrap();
    let torn = &whole[..whole.len() - 5];
    for _ in 0..2 {
        std::fs::write(&j, torn).unwrap();
        let s = Studio::open(config(dir.path(), 6)).unwrap();
        assert!(s.recovery().is_some());
    }
    let kept: Vec<_> = std::fs::read_dir(&proj)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("journal.corrupt-")
        })
        .collect();
    assert_eq!(kept.len(), 2);
}

#[cfg(unix)]
#[test]
fn a_link_in_the_videos_folder_is_not_served() {
    let dir = tempfile::tempdir().unwrap();
    let videos = dir.path().join("videos");
    std::fs::create_dir(&videos).unwrap();
    let secret = dir.path().join("secret.txt");
    std::fs::write(&secret, "not for raters").unwrap();
    std::os::unix::fs::symlink(&secret, videos.join("1.mp4")).unwrap();
    std::fs::write(videos.join("2.mp4"), "a video").unwrap();
    let cfg = StudioConfig {
        videos: Some(videos),
        ..config(dir.path(), 6)
    };
    let (a, running) = start(cfg);
    assert_eq!(http(a, "GET", "/api/traj/1/video", None).0, 404);
    let (s, _) = raw(
        a,
        format!("GET /api/traj/2/video HTTP/1.1\r\nHost: {a}\r\nConnection: close\r\nX-R4-Token: {TOKEN}\r\n\r\n").as_bytes(),
    );
    assert_eq!(s, 200);
    running.stop().unwrap();
}

#[test]
fn the_informative_order_survives_a_restart_and_the_picture_shows_labels_not_returns() {
    let dir = tempfile::tempdir().unwrap();
    let (ds, _) = r4_train::sim::arm::generate(24, 3, 7);
    let (a, running) = start(config(dir.path(), 24));
    for t in 0..15 {
        assert_eq!(rate(a, t, ds.ratings[t], "ann").0, 200);
    }
    assert_eq!(http(a, "POST", "/api/train", Some(json!({}))).0, 202);
    let t0 = Instant::now();
    loop {
        let (_, s) = http(a, "GET", "/api/train/status", None);
        if s["state"] == "done" {
            break;
        }
        assert!(
            s["state"] != "failed" && t0.elapsed() < Duration::from_secs(120),
            "{s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let why =
        |a| http(a, "GET", "/api/next?strategy=informative&rater=ann", None).1["reason"].clone();
    assert_eq!(why(a), "largest ensemble disagreement");
    let (s, svg) = raw(
        a,
        format!("GET /api/models/model-0001.svg HTTP/1.1\r\nHost: {a}\r\nConnection: close\r\nX-R4-Token: {TOKEN}\r\n\r\n").as_bytes(),
    );
    assert_eq!(s, 200);
    assert!(
        svg.contains("good") && svg.contains("bad"),
        "the labels name the classes"
    );
    assert!(
        !svg.contains("true return") && !svg.contains("TAC"),
        "raters see no true returns"
    );
    running.stop().unwrap();
    let (a, running) = start(config(dir.path(), 24));
    assert_eq!(why(a), "largest ensemble disagreement");
    running.stop().unwrap();
}
