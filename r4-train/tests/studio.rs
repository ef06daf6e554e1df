//! The rating studio's HTTP API, over real sockets: ratings, undo, export,
//! training, token and Host checks, body limits, paths outside the project,
//! concurrent raters, and journal recovery after a truncated write.
#![cfg(feature = "studio")]

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use r4_train::data::{Dataset, write_dataset_npz};
use r4_train::studio::{Running, Studio, StudioConfig};
use r4_train::train::TrainConfig;
use serde_json::{Value, json};

#[path = "common/studio.rs"]
mod studio_util;

use studio_util::{TOKEN, raw};

struct Live {
    addr: SocketAddr,
    running: Option<Running>,
}

impl Live {
    fn stop(mut self) {
        self.running.take().unwrap().stop().unwrap();
    }
}

fn data(dir: &Path, n: usize) -> (PathBuf, Dataset) {
    let (ds, th) = r4_train::sim::arm::generate(n, 3, 7);
    let p = dir.join("arm.npz");
    write_dataset_npz(&p, &ds, &th).unwrap();
    (p, ds)
}

fn config(data: &Path, project: &Path) -> StudioConfig {
    let mut cfg = StudioConfig::new(data, project);
    cfg.recipe.train = TrainConfig {
        steps: 40,
        hidden: vec![8],
        ensemble: 2,
        threads: 1,
        eval_every: 20,
        ..TrainConfig::default()
    };
    cfg
}

fn start(cfg: StudioConfig) -> Live {
    let (addr, running) = studio_util::start(cfg);
    Live {
        addr,
        running: Some(running),
    }
}

fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    host: Option<&str>,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, Vec<u8>) {
    let host = host.map_or_else(|| addr.to_string(), str::to_string);
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    let mut bytes = req.into_bytes();
    bytes.extend_from_slice(body);
    raw(addr, &bytes)
}

fn get(addr: SocketAddr, path: &str) -> (u16, Value) {
    let (s, b) = request(addr, "GET", path, None, &[("X-R4-Token", TOKEN)], b"");
    (s, serde_json::from_slice(&b).unwrap_or(Value::Null))
}

fn post(addr: SocketAddr, path: &str, body: Value) -> (u16, Value) {
    let b = body.to_string();
    let (s, b) = request(
        addr,
        "POST",
        path,
        None,
        &[("X-R4-Token", TOKEN), ("Content-Type", "application/json")],
        b.as_bytes(),
    );
    (s, serde_json::from_slice(&b).unwrap_or(Value::Null))
}

#[test]
fn without_a_token_each_studio_draws_its_own_and_serves_only_it() {
    // What `r4 studio` does unless `--token` is given: 24 random bytes, hex,
    // in the URL it prints; a second studio draws another.
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 12);
    let mut tokens = Vec::new();
    for k in 0..2 {
        let mut cfg = config(&p, &dir.path().join(format!("proj{k}")));
        cfg.port = 0;
        assert!(cfg.token.is_none());
        let server = Studio::open(cfg).unwrap().bind().unwrap();
        let (addr, token, url) = (server.addr(), server.token().to_string(), server.url());
        assert_eq!(token.len(), 48, "{token}");
        assert!(token.bytes().all(|b| b.is_ascii_hexdigit()), "{token}");
        assert!(url.ends_with(&format!("/?token={token}")), "{url}");
        let running = server.spawn().unwrap();
        let state = |t: &str| request(addr, "GET", "/api/state", None, &[("X-R4-Token", t)], b"").0;
        assert_eq!(state(&token), 200);
        // The fixed test token is not a back door.
        assert_eq!(state(TOKEN), 401);
        running.stop().unwrap();
        tokens.push(token);
    }
    assert_ne!(tokens[0], tokens[1]);
}

#[test]
fn every_request_needs_the_token_and_the_right_host() {
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 12);
    let live = start(config(&p, &dir.path().join("proj")));
    let a = live.addr;
    let port = a.port();
    // No token, a wrong token, a token of the wrong length.
    for h in [
        vec![],
        vec![("X-R4-Token", "0123456789abcdef0123456789abcdeX")],
        vec![("X-R4-Token", "x")],
    ] {
        let (s, b) = request(a, "GET", "/api/state", None, &h, b"");
        assert_eq!(s, 401, "{}", String::from_utf8_lossy(&b));
    }
    // The page and its assets need it too.
    assert_eq!(request(a, "GET", "/", None, &[], b"").0, 401);
    assert_eq!(
        request(a, "GET", "/assets/studio.js", None, &[], b"").0,
        401
    );
    let (s, page) = request(a, "GET", &format!("/?token={TOKEN}"), None, &[], b"");
    assert_eq!(s, 200);
    assert!(String::from_utf8_lossy(&page).contains("r4 studio"));
    // The query token is for GETs only: a POST needs the header.
    let (s, _) = request(
        a,
        "POST",
        &format!("/api/rate?token={TOKEN}"),
        None,
        &[("Content-Type", "application/json")],
        br#"{"traj":0,"rating":0,"rater":"a"}"#,
    );
    assert_eq!(s, 401);
    // DNS rebinding: a foreign Host is refused even with the token.
    for host in [
        "evil.example:80",
        "attacker.test",
        &format!("127.0.0.2:{port}"),
    ] {
        let (s, _) = request(
            a,
            "GET",
            "/api/state",
            Some(host),
            &[("X-R4-Token", TOKEN)],
            b"",
        );
        assert_eq!(s, 403, "{host}");
    }
    let (s, _) = request(
        a,
        "GET",
        "/api/state",
        Some(&format!("localhost:{port}")),
        &[("X-R4-Token", TOKEN)],
        b"",
    );
    assert_eq!(s, 200);
    // POSTs must be JSON (a cross-site form cannot send that without CORS).
    let (s, _) = request(
        a,
        "POST",
        "/api/rate",
        None,
        &[("X-R4-Token", TOKEN), ("Content-Type", "text/plain")],
        br#"{"traj":0,"rating":0,"rater":"a"}"#,
    );
    assert_eq!(s, 415);
    // State-changing routes do not answer GETs.
    assert_eq!(get(a, "/api/rate").0, 405);
    // No CORS headers, ever.
    let (_, head) = raw(
        a,
        format!(
            "OPTIONS /api/rate HTTP/1.1\r\nHost: {a}\r\nOrigin: http://evil.example\r\nX-R4-Token: {TOKEN}\r\nConnection: close\r\n\r\n"
        )
        .as_bytes(),
    );
    assert!(
        !String::from_utf8_lossy(&head)
            .to_ascii_lowercase()
            .contains("access-control")
    );
    // Oversized bodies are refused before they are read.
    let big = format!(
        r#"{{"rater":"{}"}}"#,
        "a".repeat(r4_train::studio::MAX_BODY_BYTES)
    );
    let (s, b) = request(
        a,
        "POST",
        "/api/undo",
        None,
        &[("X-R4-Token", TOKEN), ("Content-Type", "application/json")],
        big.as_bytes(),
    );
    assert_eq!(s, 413);
    assert!(serde_json::from_slice::<Value>(&b).unwrap()["error"].is_string());
    // Nothing outside the fixed names is served.
    for path in [
        "/api/models/..%2Fproject.json",
        "/api/models/model-0001.txt",
        "/api/export/..%2Fjournal.r4j",
        "/api/export/project.json",
        "/assets/..%2F..%2FCargo.toml",
        "/api/traj/99/frame/0",
        "/api/traj/-1",
    ] {
        assert_eq!(get(a, path).0, 404, "{path}");
    }
    live.stop();
}

#[test]
fn bound_to_every_interface_any_ip_host_passes_and_names_do_not() {
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 6);
    let mut cfg = config(&p, &dir.path().join("proj"));
    cfg.bind = "0.0.0.0".parse().unwrap();
    let live = start(cfg);
    let port = live.addr.port();
    let a: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    for (host, want) in [
        (format!("10.1.2.3:{port}"), 200),
        (format!("localhost:{port}"), 200),
        (format!("10.1.2.3:{}", port.wrapping_add(1)), 403),
        (format!("rebind.example:{port}"), 403),
    ] {
        let (s, _) = request(
            a,
            "GET",
            "/api/state",
            Some(&host),
            &[("X-R4-Token", TOKEN)],
            b"",
        );
        assert_eq!(s, want, "{host}");
    }
    live.stop();
}

#[test]
fn ratings_undo_and_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 12);
    let proj = dir.path().join("proj");
    let live = start(config(&p, &proj));
    let a = live.addr;
    for (t, r) in [(0, 0), (1, 2), (2, 1), (1, 1)] {
        let (s, v) = post(
            a,
            "/api/rate",
            json!({ "traj": t, "rating": r, "rater": "ann" }),
        );
        assert_eq!(s, 200, "{v}");
        assert_eq!(v["saved"], true);
    }
    let (_, st) = get(a, "/api/state");
    assert_eq!(st["rated"], 3);
    assert_eq!(st["counts"], json!([1, 2, 0]));
    // Undo takes back ann's latest (trajectory 1 → 1); her earlier 2 stands again.
    let (_, u) = post(a, "/api/undo", json!({ "rater": "ann" }));
    assert_eq!(u["undone"], json!({ "traj": 1, "rating": 1 }));
    let (_, t1) = get(a, "/api/traj/1");
    assert_eq!(t1["ratings"][0]["rating"], 2);
    assert_eq!(
        post(a, "/api/undo", json!({ "rater": "nobody" })).1["undone"],
        Value::Null
    );
    // Bad ratings are refused with a reason.
    for body in [
        json!({ "traj": 12, "rating": 0, "rater": "ann" }),
        json!({ "traj": 0, "rating": 3, "rater": "ann" }),
        json!({ "traj": 0, "rating": 0, "rater": "" }),
        json!({ "traj": 0, "rating": 0, "rater": "x".repeat(65) }),
    ] {
        let (s, v) = post(a, "/api/rate", body.clone());
        assert_eq!(s, 400, "{body}: {v}");
        assert!(v["error"].is_string());
    }
    let (s, _) = post(
        a,
        "/api/rate",
        json!({ "traj": 0, "rating": 0, "rater": "a", "x": 1 }),
    );
    assert_eq!(s, 422);
    let (s, _) = request(
        a,
        "POST",
        "/api/rate",
        None,
        &[("X-R4-Token", TOKEN), ("Content-Type", "application/json")],
        b"{not json",
    );
    assert_eq!(s, 400);
    // Next in order skips what ann rated.
    assert_eq!(get(a, "/api/next?strategy=order&rater=ann").1["traj"], 3);
    assert_eq!(get(a, "/api/next?strategy=order&rater=bob").1["traj"], 0);
    let r1 = get(a, "/api/next?strategy=random&rater=ann").1["traj"].clone();
    assert_eq!(get(a, "/api/next?strategy=random&rater=ann").1["traj"], r1);
    live.stop();

    // A restart finds every acknowledged rating; while it runs, a second
    // studio on the project is refused.
    let live = start(config(&p, &proj));
    let err = Studio::open(config(&p, &proj)).err().unwrap().to_string();
    assert!(err.contains("open in another r4 studio"), "{err}");
    let (_, st) = get(live.addr, "/api/state");
    assert_eq!(st["rated"], 3);
    assert_eq!(st["recovery"], Value::Null);
    assert_eq!(get(live.addr, "/api/traj/1").1["ratings"][0]["rating"], 2);
    live.stop();

    // The project refuses other data and other classes.
    let (other, _) = {
        let d2 = dir.path().join("other");
        std::fs::create_dir(&d2).unwrap();
        data(&d2, 13)
    };
    let err = Studio::open(config(&other, &proj))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("rates other data"), "{err}");
    let mut four = config(&p, &proj);
    four.classes = Some(4);
    let err = Studio::open(four).err().unwrap().to_string();
    assert!(err.contains("has 3 classes"), "{err}");
}

#[test]
fn a_truncated_journal_write_is_recovered_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 12);
    let proj = dir.path().join("proj");
    let live = start(config(&p, &proj));
    for t in 0..6 {
        assert_eq!(
            post(
                live.addr,
                "/api/rate",
                json!({ "traj": t, "rating": t % 3, "rater": "ann" })
            )
            .0,
            200
        );
    }
    live.stop();
    // A crash in the middle of writing the last record.
    let j = proj.join("journal.r4j");
    let bytes = std::fs::read(&j).unwrap();
    std::fs::write(&j, &bytes[..bytes.len() - 9]).unwrap();
    let live = start(config(&p, &proj));
    let (_, st) = get(live.addr, "/api/state");
    assert_eq!(st["rated"], 5);
    let note = st["recovery"].as_str().unwrap();
    assert!(
        note.contains("unfinished record") && note.contains("5 records"),
        "{note}"
    );
    // The cut bytes are kept beside the journal.
    let saved: Vec<_> = std::fs::read_dir(&proj)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("journal.corrupt-")
        })
        .collect();
    assert_eq!(saved.len(), 1);
    // Rating goes on after the recovered records.
    assert_eq!(
        post(
            live.addr,
            "/api/rate",
            json!({ "traj": 5, "rating": 2, "rater": "ann" })
        )
        .0,
        200
    );
    live.stop();
    // A damaged record in the middle is refused, not skipped.
    let mut bytes = std::fs::read(&j).unwrap();
    bytes[30] ^= 0x04;
    std::fs::write(&j, &bytes).unwrap();
    let err = Studio::open(config(&p, &proj)).err().unwrap().to_string();
    assert!(err.contains("damaged and valid records follow"), "{err}");
}

#[test]
fn concurrent_raters_lose_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 40);
    let proj = dir.path().join("proj");
    let live = start(config(&p, &proj));
    let a = live.addr;
    let threads: Vec<_> = (0..4)
        .map(|k| {
            std::thread::spawn(move || {
                for t in 0..10 {
                    let traj = k * 10 + t;
                    let (s, v) = post(
                        a,
                        "/api/rate",
                        json!({ "traj": traj, "rating": traj % 3, "rater": format!("tab{k}") }),
                    );
                    assert_eq!(s, 200, "{v}");
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    assert_eq!(get(a, "/api/state").1["rated"], 40);
    live.stop();
    let live = start(config(&p, &proj));
    let (_, st) = get(live.addr, "/api/state");
    assert_eq!(st["rated"], 40);
    assert_eq!(st["raters"].as_array().unwrap().len(), 4);
    live.stop();
}

/// A studio on `cfg` with the first 30 trajectories rated by their data's
/// ratings, after one run of the Train button to the end.
fn rate_and_train(cfg: StudioConfig, ds: &Dataset) -> (Live, Value) {
    let live = start(cfg);
    let a = live.addr;
    for t in 0..30 {
        let rating = json!({ "traj": t, "rating": ds.ratings[t], "rater": "ann" });
        assert_eq!(post(a, "/api/rate", rating).0, 200);
    }
    assert_eq!(post(a, "/api/train", json!({})).0, 202);
    let done = wait_training(a);
    assert_eq!(done["state"], "done", "{done}");
    (live, done)
}

#[test]
fn a_fixed_l2_trains_without_a_search() {
    let dir = tempfile::tempdir().unwrap();
    let (p, ds) = data(dir.path(), 36);
    let mut cfg = config(&p, &dir.path().join("proj"));
    cfg.recipe.search = None;
    cfg.recipe.train.l2 = 0.05;
    let (live, done) = rate_and_train(cfg, &ds);
    assert_eq!(done["total"], 2 * 40, "{done}");
    let r = &done["result"];
    assert_eq!(
        (r["l2"].as_f64(), r["l2_choice"].is_null()),
        (Some(0.05), true),
        "{r}"
    );
    assert!(r["search_seconds"].is_null(), "{r}");
    // A search with a bad grid is refused when the studio opens.
    let mut bad = config(&p, &dir.path().join("proj2"));
    bad.recipe.search = Some(r4_train::train::Search {
        grid: vec![f64::NAN],
        ..Default::default()
    });
    assert!(Studio::open(bad).is_err());
    let mut twice = config(&p, &dir.path().join("proj3"));
    twice.recipe.search = Some(r4_train::train::Search {
        outputs: vec![r4_infer::OutputActivation::Linear; 2],
        ..Default::default()
    });
    assert!(Studio::open(twice).is_err());
    live.stop();
}

#[test]
fn the_train_button_can_choose_the_output_with_l2() {
    let dir = tempfile::tempdir().unwrap();
    let (p, ds) = data(dir.path(), 36);
    let mut cfg = config(&p, &dir.path().join("proj"));
    cfg.recipe.search = Some(r4_train::train::Search {
        splits: std::num::NonZeroUsize::MIN,
        outputs: r4_train::train::OUTPUT_CHOICES.to_vec(),
        // As `r4 studio --output-choose linear,softplus`: scored although
        // the arm's rollouts all have one length.
        outputs_on_equal_lengths: true,
        ..Default::default()
    });
    let (live, done) = rate_and_train(cfg, &ds);
    // 2 outputs × 2 λ on one split (a quarter of the steps each, the best 2
    // on to half), then the 2 members.
    assert_eq!(done["total"], 4 * 10 + 2 * 10 + 2 * 40, "{done}");
    let r = &done["result"];
    let c = &r["l2_choice"];
    assert_eq!(c["outputs"], json!(["linear", "softplus"]), "{r}");
    assert_eq!(r["output_activation"], c["chosen_output"], "{r}");
    assert_eq!(r["l2"], c["chosen"], "{r}");
    let bytes = std::fs::read(dir.path().join("proj/models/model-0001.r4")).unwrap();
    let m = r4_infer::OwnedModel::from_bytes(&bytes).unwrap();
    assert_eq!(
        Some(m.spec().output_activation.name()),
        c["chosen_output"].as_str()
    );
    live.stop();
}

fn wait_training(a: SocketAddr) -> Value {
    let t0 = Instant::now();
    loop {
        let (_, s) = get(a, "/api/train/status");
        if s["state"] != "running" {
            return s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "training did not finish"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn training_agreement_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let (p, ds) = data(dir.path(), 36);
    let proj = dir.path().join("proj");
    let live = start(config(&p, &proj));
    let a = live.addr;
    // Nothing to train on yet.
    assert_eq!(post(a, "/api/train", json!({})).0, 400);
    assert_eq!(post(a, "/api/export", json!({})).0, 400);
    for t in 0..30 {
        let r = ds.ratings[t];
        assert_eq!(
            post(
                a,
                "/api/rate",
                json!({ "traj": t, "rating": r, "rater": "ann" })
            )
            .0,
            200
        );
    }
    // Bob rates six, two of them differently.
    for t in 0..6 {
        let r = if t < 2 {
            (ds.ratings[t] + 1) % 3
        } else {
            ds.ratings[t]
        };
        assert_eq!(
            post(
                a,
                "/api/rate",
                json!({ "traj": t, "rating": r, "rater": "bob" })
            )
            .0,
            200
        );
    }
    assert_eq!(post(a, "/api/train", json!({ "steps": 0 })).0, 400);
    // The event stream sends the status at once.
    let mut s = TcpStream::connect(a).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET /api/events?token={TOKEN} HTTP/1.1\r\nHost: {a}\r\n\r\n"
    )
    .unwrap();
    let mut lines = BufReader::new(s).lines();
    assert!(
        lines
            .by_ref()
            .map_while(Result::ok)
            .any(|l| l == "event: training")
    );
    // (An open stream would hold up the server's graceful stop.)
    drop(lines);

    let (st, v) = post(a, "/api/train", json!({ "steps": 40 }));
    assert_eq!(st, 202, "{v}");
    let done = wait_training(a);
    assert_eq!(done["state"], "done", "{done}");
    let r = &done["result"];
    assert_eq!(r["version"], 1);
    assert_eq!(r["model"], "models/model-0001.r4");
    // λ chosen first, as `r4 train` does by default (a linear output: the
    // arm's rollouts all have one length): its 4 single-member trainings of
    // half the steps count in the progress before the 2 members.
    assert_eq!(done["total"], 4 * 20 + 2 * 40, "{done}");
    assert_eq!(
        r["l2_choice"]["outputs_dropped"]["outputs"],
        json!(["softplus"]),
        "{r}"
    );
    assert_eq!(
        r["output_activation"], r["l2_choice"]["chosen_output"],
        "{r}"
    );
    assert_eq!(r["l2_choice"]["splits"], 2, "{r}");
    assert!(r["l2_choice"]["skipped"].is_null(), "{r}");
    assert_eq!(r["l2"], r["l2_choice"]["chosen"], "{r}");
    assert!(r["l2"] == 0.01 || r["l2"] == 0.1, "{r}");
    assert!(r["search_seconds"].as_f64().unwrap() > 0.0, "{r}");
    assert!(r["held_out"].as_u64().unwrap() >= 3);
    assert!(r["held_out_pairwise_accuracy"].is_number());
    // TAC and true returns are the owner's evaluation view, not the raters'.
    assert!(r["tac_all"].is_null() && r["held_out_tac"].is_null(), "{r}");
    assert!(r["certificate"]["verdict"].is_string(), "{r}");
    let (s, svg) = request(
        a,
        "GET",
        "/api/models/model-0001.svg",
        None,
        &[("X-R4-Token", TOKEN)],
        b"",
    );
    assert_eq!(s, 200);
    assert!(String::from_utf8_lossy(&svg).contains("<svg"));
    let model = std::fs::read(proj.join("models/model-0001.r4")).unwrap();
    assert!(r4_infer::OwnedModel::from_bytes(&model).is_ok());
    assert_eq!(
        get(a, "/api/next?strategy=informative&rater=ann").1["reason"],
        "largest ensemble disagreement"
    );
    // A second run gets the next version; a run while one is going is refused.
    assert_eq!(post(a, "/api/train", json!({ "steps": 100000 })).0, 202);
    assert_eq!(post(a, "/api/train", json!({})).0, 409);
    // Rating goes on while training runs.
    assert_eq!(
        post(
            a,
            "/api/rate",
            json!({ "traj": 30, "rating": 1, "rater": "ann" })
        )
        .0,
        200
    );
    assert_eq!(
        post(a, "/api/train/cancel", json!({})).1["cancelling"],
        true
    );
    assert_eq!(wait_training(a)["state"], "cancelled");
    assert_eq!(post(a, "/api/train", json!({ "steps": 20 })).0, 202);
    let done = wait_training(a);
    assert_eq!(done["result"]["version"], 2, "{done}");

    let (_, ag) = get(a, "/api/agreement");
    assert_eq!(ag["pairs"][0]["common"], 6);
    assert_eq!(ag["multiply_rated"], 6);
    assert!(ag["alpha"].is_number());
    let dis: Vec<u64> = ag["disagreements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["traj"].as_u64().unwrap())
        .collect();
    assert_eq!(dis, vec![0, 1]);

    let (s, e) = post(a, "/api/export", json!({}));
    assert_eq!(s, 200, "{e}");
    assert_eq!(e["trajectories"], 31);
    let out = proj.join("export");
    let exported = Dataset::load(out.join("ratings.npz")).unwrap();
    assert_eq!(exported.len(), 31);
    let from_csv = Dataset::load(out.join("ratings.csv")).unwrap();
    assert_eq!(from_csv.len(), 31);
    assert_eq!(from_csv.obs, exported.obs);
    // Combined ratings: lower median of ann's and bob's (equal to ann's
    // except where bob rated lower).
    for t in 0..30 {
        let ann = ds.ratings[t];
        let want = if t < 2 { ann.min((ann + 1) % 3) } else { ann };
        assert_eq!(exported.ratings[t], want, "trajectory {t}");
    }
    let labels = std::fs::read_to_string(out.join("labels.csv")).unwrap();
    assert!(labels.starts_with("trajectory,rating\n0,"));
    let raters = std::fs::read_to_string(out.join("raters.csv")).unwrap();
    assert_eq!(raters.lines().count(), 1 + 31 + 6);
    let (s, b) = request(
        a,
        "GET",
        "/api/export/labels.csv",
        None,
        &[("X-R4-Token", TOKEN)],
        b"",
    );
    assert_eq!((s, b), (200, labels.into_bytes()));
    live.stop();
}

/// The `.npy` bytes of a uint8 array.
fn npy_u8(shape: &[usize], v: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let mut header = format!(
        "{{'descr': '|u1', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(v);
    out
}

/// Adds `frames` to the NPZ at `p`.
fn add_frames(p: &Path, shape: &[usize]) {
    let n: usize = shape.iter().product();
    let rgb: Vec<u8> = (0..n).map(|k| (k % 251) as u8).collect();
    let f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(p)
        .unwrap();
    let mut z = zip::ZipWriter::new_append(f).unwrap();
    z.start_file("frames.npy", zip::write::FileOptions::default())
        .unwrap();
    z.write_all(&npy_u8(shape, &rgb)).unwrap();
    z.finish().unwrap();
}

#[test]
fn frames_and_videos_are_served() {
    let dir = tempfile::tempdir().unwrap();
    let (p, ds) = data(dir.path(), 6);
    add_frames(&p, &[6, ds.horizon, 8, 10, 3]);
    let videos = dir.path().join("videos");
    std::fs::create_dir(&videos).unwrap();
    std::fs::write(videos.join("2.webm"), b"not really a video").unwrap();
    // Longer than the chunks the server streams a video in (64 KiB).
    let long: Vec<u8> = (0..200_003u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
        .collect();
    std::fs::write(videos.join("4.mp4"), &long).unwrap();
    let mut cfg = config(&p, &dir.path().join("proj"));
    cfg.videos = Some(videos);
    let live = start(cfg);
    let a = live.addr;
    let (_, st) = get(a, "/api/state");
    assert_eq!(st["view"]["frames"], true);
    assert_eq!(st["view"]["arm"], true);
    let (s, png) = request(
        a,
        "GET",
        &format!("/api/traj/1/frame/3?token={TOKEN}"),
        None,
        &[],
        b"",
    );
    assert_eq!(s, 200);
    assert!(png.starts_with(b"\x89PNG"));
    assert_eq!(get(a, &format!("/api/traj/1/frame/{}", ds.horizon)).0, 404);
    let (s, v) = request(
        a,
        "GET",
        "/api/traj/2/video",
        None,
        &[("X-R4-Token", TOKEN)],
        b"",
    );
    assert_eq!((s, v), (200, b"not really a video".to_vec()));
    assert_eq!(get(a, "/api/traj/3/video").0, 404);
    // Ranges, for seeking.
    let video_range = |traj: usize, r: &str| {
        request(
            a,
            "GET",
            &format!("/api/traj/{traj}/video"),
            None,
            &[("X-R4-Token", TOKEN), ("Range", r)],
            b"",
        )
    };
    let range = |r: &str| video_range(2, r);
    assert_eq!(range("bytes=4-9"), (206, b"really".to_vec()));
    assert_eq!(range("bytes=-5"), (206, b"video".to_vec()));
    assert_eq!(range("bytes=13-"), (206, b"video".to_vec()));
    assert_eq!(range("bytes=40-50").0, 416);
    // A long video, whole and in ranges across chunk boundaries.
    let long_range = |r: &str| video_range(4, r);
    let (s, whole) = request(
        a,
        "GET",
        "/api/traj/4/video",
        None,
        &[("X-R4-Token", TOKEN)],
        b"",
    );
    assert!(s == 200 && whole == long, "{s}, {} bytes", whole.len());
    assert_eq!(
        long_range("bytes=65530-131080"),
        (206, long[65530..=131080].to_vec())
    );
    assert_eq!(
        long_range("bytes=-7"),
        (206, long[long.len() - 7..].to_vec())
    );
    assert_eq!(long_range("bytes=131072-"), (206, long[131072..].to_vec()));
    assert_eq!(long_range("bytes=200003-").0, 416);
    live.stop();

    // Frames that do not fit the data are refused when the studio opens.
    let dir = tempfile::tempdir().unwrap();
    let (p, ds) = data(dir.path(), 6);
    add_frames(&p, &[5, ds.horizon, 4, 4, 3]);
    let err = Studio::open(config(&p, &dir.path().join("proj")))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("frames has 5 trajectories"), "{err}");
}

#[test]
fn a_studio_that_loses_the_lock_writes_no_project_file() {
    // The window of two studios started at once on a new folder: the first
    // holds the lock, and project.json is not (yet) there.
    let dir = tempfile::tempdir().unwrap();
    let (p, _) = data(dir.path(), 12);
    let proj = dir.path().join("proj");
    let first = Studio::open(config(&p, &proj)).unwrap();
    let meta = proj.join("project.json");
    let kept = std::fs::read(&meta).unwrap();
    std::fs::remove_file(&meta).unwrap();
    // The second, on other data, is refused by the lock before it writes.
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    let (q, _) = data(&other, 15);
    let err = Studio::open(config(&q, &proj)).err().unwrap().to_string();
    assert!(err.contains("open in another r4 studio"), "{err}");
    assert!(!meta.exists(), "the loser wrote project.json");
    std::fs::write(&meta, &kept).unwrap();
    drop(first);
    // Reopened with the other data, the project refuses it: the first's
    // fingerprint is the one kept.
    let err = Studio::open(config(&q, &proj)).err().unwrap().to_string();
    assert!(err.contains("rates other data"), "{err}");
    assert!(Studio::open(config(&p, &proj)).is_ok());
}
