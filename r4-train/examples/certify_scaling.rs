//! Time and peak memory of the certificate LP on synthetic realizable data.
//!
//! ```text
//! cargo run --release -p r4-train --example certify_scaling -- N D [CLASSES] [NOISE] [direct]
//! ```
//!
//! `NOISE` is the fraction of ratings moved to a neighbouring class (0 keeps
//! the data realizable); `direct` solves the whole LP at once (no constraint
//! generation), the baseline. Prints one CSV line: n, d, classes, noise, feasible,
//! margin, rounds, working rows, total rows, iterations, seconds, peak RSS MiB.
//! Run one configuration per process: the peak RSS is the process's.

use r4_train::certify::{CertifyConfig, Features, certify, realizable};

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.into());
    let n: usize = arg(0, "10000").parse().expect("N");
    let d: usize = arg(1, "12").parse().expect("D");
    let k: u32 = arg(2, "3").parse().expect("CLASSES");
    let noise: f64 = arg(3, "0").parse().expect("NOISE");
    let (f, _) = realizable(n, d, k, 0.0, 1);
    let f = if noise > 0.0 {
        // Move every ⌈1/noise⌉-th rating up or down one class.
        let step = (1.0 / noise).round().max(1.0) as usize;
        let mut classes = f.classes.clone();
        for (i, c) in classes
            .iter_mut()
            .enumerate()
            .filter(|(i, _)| i % step == 0)
        {
            *c = if *c == 0 || (i / step) % 2 == 0 && *c + 1 < k {
                *c + 1
            } else {
                *c - 1
            };
        }
        Features::from_rows(f.phi.clone(), d, classes).expect("features")
    } else {
        f
    };
    let mut cfg = CertifyConfig::default();
    if arg(4, "") == "direct" {
        cfg.direct_rows = usize::MAX;
    }
    let c = certify(&f, &cfg).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    println!(
        "{n},{d},{k},{noise},{},{:e},{},{},{},{},{:.3},{:.0}",
        c.feasible,
        c.margin,
        c.stats.rounds,
        c.stats.working_rows,
        c.stats.total_rows,
        c.stats.iterations,
        c.stats.seconds,
        peak_rss_mib()
    );
}
