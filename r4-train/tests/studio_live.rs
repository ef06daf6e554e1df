//! The live studio over real sockets: a job submits batches while people
//! rate, waits on the ratings, and neither a restarted studio nor a
//! restarted job loses a rating or asks anything twice.
#![cfg(feature = "studio")]

use std::io::Write;
use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use r4_train::data::write_dataset_npz;
use r4_train::studio::{Studio, StudioConfig};
use serde_json::Value;

#[path = "common/studio.rs"]
mod studio_util;

use studio_util::{send as http, start};

fn config(project: &Path) -> StudioConfig {
    StudioConfig::live(project)
}

/// A batch of `n` arm rollouts (seed `seed`) as the bytes of an `.npz`.
fn batch(dir: &Path, n: usize, seed: u64) -> Vec<u8> {
    let (ds, th) = r4_train::sim::arm::generate(n, 3, seed);
    let p = dir.join(format!("batch-{seed}.npz"));
    write_dataset_npz(&p, &ds, &th).unwrap();
    std::fs::read(p).unwrap()
}

fn submit(addr: SocketAddr, name: &str, bytes: &[u8], priority: &str) -> (u16, Value) {
    let path = format!("/api/live/submit?batch={name}&priority={priority}");
    http(addr, "POST", &path, "application/octet-stream", bytes)
}

fn rate(addr: SocketAddr, traj: usize, rating: u32, rater: &str) {
    let body = format!(r#"{{"traj":{traj},"rating":{rating},"rater":"{rater}"}}"#);
    let (s, v) = http(
        addr,
        "POST",
        "/api/rate",
        "application/json",
        body.as_bytes(),
    );
    assert_eq!(s, 200, "{v}");
}

fn next(addr: SocketAddr, rater: &str) -> Value {
    let path = format!("/api/next?strategy=queue&rater={rater}");
    http(addr, "GET", &path, "application/json", b"").1["traj"].clone()
}

#[test]
fn a_job_submits_raters_rate_and_the_job_hears_each_rating() {
    let dir = tempfile::tempdir().unwrap();
    let project = dir.path().join("project");
    let (addr, running) = start(config(&project));
    // Nothing yet: the queue is empty, the ratings call answers at once.
    assert_eq!(next(addr, "ann"), Value::Null);
    let (s, v) = http(addr, "GET", "/api/live/ratings?cursor=0", "", b"");
    assert_eq!(
        (
            s,
            v["ratings"].as_array().unwrap().len(),
            v["pending"].as_u64()
        ),
        (200, 0, Some(0))
    );

    // Two batches; the second's first trajectory has the highest priority.
    let (s, v) = submit(addr, "round-0", &batch(dir.path(), 3, 1), "0.1,0.5,0.2");
    assert_eq!(
        (
            s,
            v["first"].as_u64(),
            v["count"].as_u64(),
            v["existed"].as_bool()
        ),
        (200, Some(0), Some(3), Some(false)),
        "{v}"
    );
    let (s, v) = submit(addr, "round-1", &batch(dir.path(), 2, 2), "0.9,0.0");
    assert_eq!((s, v["first"].as_u64()), (200, Some(3)), "{v}");
    // The same name again adds nothing.
    let (s, v) = submit(addr, "round-0", &batch(dir.path(), 3, 1), "");
    assert_eq!(
        (s, v["first"].as_u64(), v["existed"].as_bool()),
        (200, Some(0), Some(true))
    );
    let (_, st) = http(addr, "GET", "/api/state", "", b"");
    assert_eq!(
        (st["trajectories"].as_u64(), st["live"].as_bool()),
        (Some(5), Some(true))
    );

    // The queue: highest priority first, then the next.
    assert_eq!(next(addr, "ann").as_u64(), Some(3));
    rate(addr, 3, 2, "ann");
    assert_eq!(next(addr, "ann").as_u64(), Some(1));
    // Another rater is sent to what nobody has rated before 3.
    assert_eq!(next(addr, "bob").as_u64(), Some(1));

    // A waiting job is woken by the next rating, well before its wait ends.
    let waiter = std::thread::spawn(move || {
        let t0 = Instant::now();
        let (_, v) = http(addr, "GET", "/api/live/ratings?cursor=1&wait=30", "", b"");
        (v, t0.elapsed())
    });
    std::thread::sleep(Duration::from_millis(300));
    rate(addr, 1, 0, "ann");
    let (v, waited) = waiter.join().unwrap();
    assert!(waited < Duration::from_secs(10), "{waited:?}");
    let r = &v["ratings"][0];
    assert_eq!(
        (
            r["traj"].as_u64(),
            r["batch"].as_str(),
            r["row"].as_u64(),
            r["rating"].as_u64()
        ),
        (Some(1), Some("round-0"), Some(1), Some(0)),
        "{v}"
    );
    assert_eq!(
        (v["cursor"].as_u64(), v["pending"].as_u64()),
        (Some(2), Some(3))
    );
    // Everything from the start, for a job that starts over.
    let (_, all) = http(addr, "GET", "/api/live/ratings?cursor=0", "", b"");
    assert_eq!(all["ratings"].as_array().unwrap().len(), 2);

    // Refused, and nothing kept: other sizes, a bad name, bad priorities,
    // a JSON body, and not an npz at all.
    let (bad_dims, _) = {
        let mut ds = r4_train::sim::arm::generate(2, 3, 3).0;
        ds.obs_dim = 5;
        ds.obs.truncate(ds.total_steps() * 5);
        let p = dir.path().join("five.npz");
        write_dataset_npz(&p, &ds, &[0.0, 1.0]).unwrap();
        (std::fs::read(p).unwrap(), ())
    };
    let (s, v) = submit(addr, "five", &bad_dims, "");
    assert!(
        s == 400 && v["error"].as_str().unwrap().contains("observation"),
        "{s} {v}"
    );
    let (s, _) = submit(addr, "a%20b", &batch(dir.path(), 2, 4), "");
    assert_eq!(s, 400);
    let (s, v) = submit(addr, "few", &batch(dir.path(), 2, 4), "1");
    assert!(
        s == 400 && v["error"].as_str().unwrap().contains("priorities"),
        "{v}"
    );
    let (s, _) = http(
        addr,
        "POST",
        "/api/live/submit?batch=j",
        "application/json",
        b"{}",
    );
    assert_eq!(s, 415);
    let (s, _) = submit(addr, "junk", b"not a zip", "");
    assert_eq!(s, 400);
    let (s, _) = http(addr, "GET", "/api/live/ratings?wait=600", "", b"");
    assert_eq!(s, 400);
    let (_, st) = http(addr, "GET", "/api/state", "", b"");
    assert_eq!(st["trajectories"].as_u64(), Some(5));
    running.stop().unwrap();

    // A restarted studio has every batch and rating, in the same places.
    let (addr, running) = start(config(&project));
    let (_, st) = http(addr, "GET", "/api/state", "", b"");
    assert_eq!(
        (st["trajectories"].as_u64(), st["rated"].as_u64()),
        (Some(5), Some(2))
    );
    let (_, all) = http(addr, "GET", "/api/live/ratings?cursor=0", "", b"");
    assert_eq!(all["ratings"].as_array().unwrap().len(), 2);
    let (s, v) = submit(addr, "round-1", &batch(dir.path(), 2, 2), "");
    assert_eq!(
        (s, v["first"].as_u64(), v["existed"].as_bool()),
        (200, Some(3), Some(true))
    );
    running.stop().unwrap();

    // A torn last index line (a crash while it was written) is dropped;
    // the batches before it stay.
    let index = project.join("live/index.jsonl");
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&index)
        .unwrap();
    f.write_all(br#"{"batch":"round-2","fi"#).unwrap();
    drop(f);
    let studio = Studio::open(config(&project)).unwrap();
    assert_eq!(studio.ratings().len(), 5);
    drop(studio);
    assert!(std::fs::read_to_string(&index).unwrap().ends_with('\n'));
}

#[test]
fn a_studio_without_live_takes_no_batches() {
    let dir = tempfile::tempdir().unwrap();
    let (ds, th) = r4_train::sim::arm::generate(4, 3, 0);
    let data = dir.path().join("d.npz");
    write_dataset_npz(&data, &ds, &th).unwrap();
    let (addr, running) = start(StudioConfig::new(&data, dir.path().join("p")));
    let (s, v) = submit(addr, "x", &batch(dir.path(), 2, 1), "");
    assert!(
        s == 400 && v["error"].as_str().unwrap().contains("--live"),
        "{v}"
    );
    running.stop().unwrap();
    // Without data and without --live there is nothing to show.
    let cfg = StudioConfig {
        live: false,
        ..StudioConfig::live(dir.path().join("q"))
    };
    assert!(Studio::open(cfg).is_err());
}
