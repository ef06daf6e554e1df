//! Helpers shared by r4-train's integration tests (each test binary uses a
//! different subset).
#![allow(dead_code)]

use r4_train::data::Dataset;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A fresh temporary folder, removed when the value drops.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("r4-test-")
        .tempdir()
        .expect("temporary folder")
}

/// A deterministic value in [-1, 1) (a linear congruential generator).
pub fn lcg(s: &mut u64) -> f32 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Trajectories whose true reward is `w · [s, a]` (in the linear class) or a
/// fixed nonlinear function, rated into `classes` by return quantiles.
pub fn synthetic(n: usize, classes: usize, seed: u64, nonlinear: bool) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (od, ad) = (5, 2);
    let w = [0.8f32, -0.5, 0.3, 0.0, 1.0, -0.7, 0.2];
    let mut trajs = Vec::new();
    let mut returns = Vec::new();
    for i in 0..n {
        let len = 5 + (i % 11);
        let bias: f32 = rng.random_range(-1.0..1.0);
        let mut o = Vec::new();
        let mut a = Vec::new();
        let mut g = 0.0f64;
        for _ in 0..len {
            let s: Vec<f32> = (0..od)
                .map(|_| rng.random_range(-1.0f32..1.0) + bias)
                .collect();
            let u: Vec<f32> = (0..ad).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            let x: Vec<f32> = s.iter().chain(&u).copied().collect();
            let lin: f32 = x.iter().zip(&w).map(|(a, b)| a * b).sum();
            g += if nonlinear {
                (lin.abs() - 0.5 * x[0] * x[1]) as f64
            } else {
                lin as f64
            };
            o.extend(s);
            a.extend(u);
        }
        returns.push(g);
        trajs.push((o, a, 0, Some(g)));
    }
    let mut sorted = returns.clone();
    sorted.sort_by(f64::total_cmp);
    let th: Vec<f64> = (1..classes).map(|k| sorted[k * n / classes]).collect();
    for (t, g) in trajs.iter_mut().zip(&returns) {
        t.2 = th.iter().filter(|&&x| *g >= x).count() as i64;
    }
    Dataset::from_trajectories(std::path::Path::new("synthetic"), od, ad, trajs).unwrap()
}

/// The bytes of an `.npy` array with the given dtype, order and shape
/// (`data` already in that dtype and order).
pub fn npy_bytes(descr: &str, fortran: bool, shape: &[u64], data: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut dict = format!(
        "{{'descr': '{descr}', 'fortran_order': {}, 'shape': {shape}, }}",
        if fortran { "True" } else { "False" }
    );
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend_from_slice(data);
    out
}

/// `f32` values as little-endian bytes.
pub fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `i64` values as little-endian bytes.
pub fn i64_bytes(v: &[i64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes an archive of `name.npy` members (deflated when `deflate`).
pub fn write_zip(path: &std::path::Path, members: &[(&str, Vec<u8>)], deflate: bool) {
    use std::io::Write;
    let f = std::fs::File::create(path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    for (name, bytes) in members {
        z.start_file(
            format!("{name}.npy"),
            zip::write::FileOptions::default().compression_method(method),
        )
        .unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap();
}

/// `[n, h, d]` row-major values reordered into Fortran order.
pub fn to_fortran(v: &[f32], n: usize, h: usize, d: usize) -> Vec<f32> {
    let mut out = vec![0.0; v.len()];
    for i in 0..n {
        for t in 0..h {
            for k in 0..d {
                out[i + n * (t + h * k)] = v[(i * h + t) * d + k];
            }
        }
    }
    out
}

/// A rated dataset of `n` trajectories of horizon `h` (`od` observation and
/// `ad` action values) as NPZ members, in C or Fortran order.
pub fn rated_members(
    n: usize,
    h: usize,
    od: usize,
    ad: usize,
    fortran: bool,
) -> Vec<(&'static str, Vec<u8>)> {
    let mut s = 7u64;
    let obs: Vec<f32> = (0..n * h * od).map(|_| lcg(&mut s)).collect();
    let act: Vec<f32> = (0..n * h * ad).map(|_| lcg(&mut s)).collect();
    let lens: Vec<i64> = (0..n).map(|i| (1 + (i * 7) % h) as i64).collect();
    let ratings: Vec<i64> = (0..n).map(|i| (i % 4) as i64).collect();
    let ret: Vec<f64> = (0..n)
        .map(|i| (i % 4) as f64 + lcg(&mut s) as f64 * 0.4)
        .collect();
    let (o, a) = if fortran {
        (to_fortran(&obs, n, h, od), to_fortran(&act, n, h, ad))
    } else {
        (obs, act)
    };
    vec![
        (
            "obs",
            npy_bytes(
                "<f4",
                fortran,
                &[n as u64, h as u64, od as u64],
                &f32_bytes(&o),
            ),
        ),
        (
            "act",
            npy_bytes(
                "<f4",
                fortran,
                &[n as u64, h as u64, ad as u64],
                &f32_bytes(&a),
            ),
        ),
        (
            "len",
            npy_bytes("<i8", false, &[n as u64], &i64_bytes(&lens)),
        ),
        (
            "rating",
            npy_bytes("<i8", false, &[n as u64], &i64_bytes(&ratings)),
        ),
        (
            "true_return",
            npy_bytes(
                "<f8",
                false,
                &[n as u64],
                &ret.iter()
                    .flat_map(|x| x.to_le_bytes())
                    .collect::<Vec<u8>>(),
            ),
        ),
    ]
}
