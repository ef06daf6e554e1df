//! The data layouts RL tools write (Minari, D4RL, Stable-Baselines3 buffers,
//! 1-based CSV, separate ratings files, every integer dtype) load into the
//! same dataset, and train the same model, as the equivalent padded NPZ;
//! unrated buffers relabel in their own layout.

#[cfg(feature = "cli")]
#[path = "common/cli.rs"]
mod cli_util;
mod common;

use std::path::Path;

use common::{f32_bytes, i64_bytes, npy_bytes, write_zip};
use r4_train::data::{Dataset, LoadOptions};
use r4_train::train::{TrainConfig, train};

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn bools(v: &[bool]) -> Vec<u8> {
    v.iter().map(|&b| b as u8).collect()
}

/// The reference data: 30 trajectories of 5..15 steps, 3 classes.
fn reference() -> Dataset {
    common::synthetic(30, 3, 7, false)
}

fn steps_of(ds: &Dataset, i: usize) -> (usize, usize) {
    (ds.offsets[i], ds.offsets[i + 1])
}

/// `ds` as a padded NPZ (`obs`, `act`, `len`, `rating`, `true_return`).
fn padded(ds: &Dataset, path: &Path, with_ratings: bool) {
    let (n, h, od, ad) = (ds.len(), ds.horizon, ds.obs_dim, ds.act_dim);
    let mut obs = vec![0.0f32; n * h * od];
    let mut act = vec![0.0f32; n * h * ad];
    for i in 0..n {
        let (a, b) = steps_of(ds, i);
        obs[i * h * od..(i * h + b - a) * od].copy_from_slice(&ds.obs[a * od..b * od]);
        act[i * h * ad..(i * h + b - a) * ad].copy_from_slice(&ds.act[a * ad..b * ad]);
    }
    let lens: Vec<i64> = (0..n).map(|i| ds.traj_len(i) as i64).collect();
    let r: Vec<i64> = ds.ratings.iter().map(|&r| r as i64).collect();
    let (n, h) = (n as u64, h as u64);
    let mut m = vec![
        (
            "obs",
            npy_bytes("<f4", false, &[n, h, od as u64], &f32_bytes(&obs)),
        ),
        (
            "act",
            npy_bytes("<f4", false, &[n, h, ad as u64], &f32_bytes(&act)),
        ),
        ("len", npy_bytes("<i8", false, &[n], &i64_bytes(&lens))),
        (
            "true_return",
            npy_bytes(
                "<f8",
                false,
                &[n],
                &f64_bytes(ds.true_return.as_ref().unwrap()),
            ),
        ),
    ];
    if with_ratings {
        m.push(("rating", npy_bytes("<i8", false, &[n], &i64_bytes(&r))));
    }
    write_zip(path, &m, true);
}

/// `ds` as Minari writes episodes, concatenated: one more observation than
/// actions per episode, terminations and truncations.
fn minari(ds: &Dataset, path: &Path) {
    let (od, ad) = (ds.obs_dim, ds.act_dim);
    let (mut obs, mut term, mut trunc) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..ds.len() {
        let (a, b) = steps_of(ds, i);
        obs.extend_from_slice(&ds.obs[a * od..b * od]);
        obs.extend(std::iter::repeat_n(99.0f32, od)); // the final observation
        for t in a..b {
            term.push(t + 1 == b && i % 2 == 0);
            trunc.push(t + 1 == b && i % 2 == 1);
        }
    }
    let (n, t) = (ds.len() as u64, ds.total_steps() as u64);
    let r: Vec<i64> = ds.ratings.iter().map(|&r| r as i64).collect();
    write_zip(
        path,
        &[
            (
                "observations",
                npy_bytes("<f4", false, &[t + n, od as u64], &f32_bytes(&obs)),
            ),
            (
                "actions",
                npy_bytes("<f4", false, &[t, ad as u64], &f32_bytes(&ds.act)),
            ),
            ("terminations", npy_bytes("|b1", false, &[t], &bools(&term))),
            ("truncations", npy_bytes("|b1", false, &[t], &bools(&trunc))),
            ("rating", npy_bytes("<i8", false, &[n], &i64_bytes(&r))),
            (
                "true_return",
                npy_bytes(
                    "<f8",
                    false,
                    &[n],
                    &f64_bytes(ds.true_return.as_ref().unwrap()),
                ),
            ),
        ],
        true,
    );
}

/// `ds` as a Stable-Baselines3 replay buffer of one environment
/// (`[T, 1, d]`, `dones` float32, `timeouts`), with per-step rewards whose
/// episode sums are the true returns; ratings optional.
fn sb3(ds: &Dataset, path: &Path, with_ratings: bool) {
    let (od, ad, t) = (ds.obs_dim as u64, ds.act_dim as u64, ds.total_steps());
    let mut dones = vec![0.0f32; t];
    let mut timeouts = vec![0.0f32; t];
    let mut rewards = vec![0.0f32; t];
    for i in 0..ds.len() {
        let (a, b) = steps_of(ds, i);
        if i % 3 == 0 {
            timeouts[b - 1] = 1.0;
        } else {
            dones[b - 1] = 1.0;
        }
        // A return that is exact in float32 steps: all on the first step.
        rewards[a] = ds.true_return.as_ref().unwrap()[i] as f32;
    }
    let t = t as u64;
    let mut m = vec![
        (
            "observations",
            npy_bytes("<f4", false, &[t, 1, od], &f32_bytes(&ds.obs)),
        ),
        (
            "actions",
            npy_bytes("<f4", false, &[t, 1, ad], &f32_bytes(&ds.act)),
        ),
        (
            "dones",
            npy_bytes("<f4", false, &[t, 1], &f32_bytes(&dones)),
        ),
        (
            "timeouts",
            npy_bytes("<f4", false, &[t, 1], &f32_bytes(&timeouts)),
        ),
        (
            "rewards",
            npy_bytes("<f4", false, &[t, 1], &f32_bytes(&rewards)),
        ),
    ];
    if with_ratings {
        let r: Vec<i64> = ds.ratings.iter().map(|&r| r as i64).collect();
        m.push((
            "rating",
            npy_bytes("<i8", false, &[ds.len() as u64], &i64_bytes(&r)),
        ));
    }
    write_zip(path, &m, false);
}

/// `ds` as a step CSV with ratings 1..=n.
fn csv_one_based(ds: &Dataset, path: &Path) {
    let mut s = String::from("trajectory,rating,true_return");
    for k in 0..ds.obs_dim {
        s += &format!(",obs_{k}");
    }
    for k in 0..ds.act_dim {
        s += &format!(",act_{k}");
    }
    s.push('\n');
    for i in 0..ds.len() {
        let (a, b) = steps_of(ds, i);
        for t in a..b {
            s += &format!(
                "ep{i},{},{:?}",
                ds.ratings[i] + 1,
                ds.true_return.as_ref().unwrap()[i]
            );
            for x in &ds.obs[t * ds.obs_dim..(t + 1) * ds.obs_dim] {
                s += &format!(",{x:?}");
            }
            for x in &ds.act[t * ds.act_dim..(t + 1) * ds.act_dim] {
                s += &format!(",{x:?}");
            }
            s.push('\n');
        }
    }
    std::fs::write(path, s).unwrap();
}

fn same_trajectories(a: &Dataset, b: &Dataset) {
    assert_eq!((a.obs_dim, a.act_dim), (b.obs_dim, b.act_dim));
    assert_eq!(a.offsets, b.offsets);
    assert_eq!(a.obs, b.obs);
    assert_eq!(a.act, b.act);
    assert_eq!(a.ratings, b.ratings);
    assert_eq!(a.num_classes, b.num_classes);
}

fn model_bytes(ds: &Dataset) -> Vec<u8> {
    let cfg = TrainConfig {
        steps: 20,
        hidden: vec![8],
        ensemble: 2,
        threads: 2,
        ..TrainConfig::default()
    };
    r4_infer::encode(&train(&cfg, ds, None, &|_, _, _| {}).unwrap().parts()).unwrap()
}

#[test]
fn minari_sb3_and_one_based_csv_train_the_padded_model() {
    let tmp = common::tempdir();
    let d = |n: &str| tmp.path().join(n);
    let reference = reference();
    padded(&reference, &d("padded.npz"), true);
    minari(&reference, &d("minari.npz"));
    sb3(&reference, &d("sb3.npz"), true);
    csv_one_based(&reference, &d("one.csv"));
    let base = Dataset::load(d("padded.npz")).unwrap();
    same_trajectories(&base, &reference);
    let want = model_bytes(&base);
    let one_based = LoadOptions {
        rating_base: 1,
        strict: true,
        ..LoadOptions::default()
    };
    for (name, opts) in [
        ("minari.npz", LoadOptions::default()),
        ("sb3.npz", LoadOptions::default()),
        ("one.csv", one_based),
    ] {
        let (ds, warnings) = Dataset::load_with_warnings(d(name), &opts).unwrap();
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
        same_trajectories(&ds, &base);
        let tr = ds.true_return.as_ref().expect("true returns");
        for (x, y) in tr.iter().zip(base.true_return.as_ref().unwrap()) {
            // SB3's come from float32 rewards.
            assert!(
                (x - y).abs() <= 1e-6 * y.abs().max(1.0),
                "{name}: {x} vs {y}"
            );
        }
        assert_eq!(model_bytes(&ds), want, "{name}");
    }
    // The 1-based CSV read as 0-based: a warning that points at the setting.
    let (ds, w) = Dataset::load_with_warnings(d("one.csv"), &LoadOptions::default()).unwrap();
    assert_eq!(ds.ratings, base.ratings);
    assert!(w.len() == 1 && w[0].contains("rating_base"), "{w:?}");
}

#[test]
fn every_integer_dtype_and_bool_reads_as_ratings() {
    let tmp = common::tempdir();
    let reference = reference();
    let p = tmp.path().join("ref.npz");
    padded(&reference, &p, false);
    let src = std::fs::read(&p).unwrap();
    let members = {
        let mut z = zip::ZipArchive::new(std::io::Cursor::new(src)).unwrap();
        let mut m: Vec<(String, Vec<u8>)> = Vec::new();
        for i in 0..z.len() {
            let mut f = z.by_index(i).unwrap();
            let mut b = Vec::new();
            std::io::Read::read_to_end(&mut f, &mut b).unwrap();
            m.push((f.name().trim_end_matches(".npy").to_string(), b));
        }
        m
    };
    let n = reference.len() as u64;
    let r = &reference.ratings;
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("|i1", r.iter().map(|&x| x as i8 as u8).collect()),
        (
            "<i2",
            r.iter().flat_map(|&x| (x as i16).to_le_bytes()).collect(),
        ),
        (
            ">i2",
            r.iter().flat_map(|&x| (x as i16).to_be_bytes()).collect(),
        ),
        (
            "<i4",
            r.iter().flat_map(|&x| (x as i32).to_le_bytes()).collect(),
        ),
        (
            "<i8",
            r.iter().flat_map(|&x| (x as i64).to_le_bytes()).collect(),
        ),
        ("|u1", r.iter().map(|&x| x as u8).collect()),
        (
            "<u2",
            r.iter().flat_map(|&x| (x as u16).to_le_bytes()).collect(),
        ),
        ("<u4", r.iter().flat_map(|&x| x.to_le_bytes()).collect()),
        (
            ">u8",
            r.iter().flat_map(|&x| (x as u64).to_be_bytes()).collect(),
        ),
    ];
    let write = |descr: &str, bytes: &[u8], name: &str| {
        let mut m: Vec<(&str, Vec<u8>)> = members
            .iter()
            .map(|(k, v)| (k.as_str(), v.clone()))
            .collect();
        m.push(("rating", npy_bytes(descr, false, &[n], bytes)));
        let p = tmp.path().join(name);
        write_zip(&p, &m, true);
        p
    };
    for (i, (descr, bytes)) in cases.iter().enumerate() {
        let p = write(descr, bytes, &format!("r{i}.npz"));
        let ds = Dataset::load(&p).unwrap_or_else(|e| panic!("{descr}: {e}"));
        assert_eq!(&ds.ratings, r, "{descr}");
    }
    // bool: two classes.
    let two: Vec<bool> = r.iter().map(|&x| x == 2).collect();
    let p = write("|b1", &bools(&two), "bool.npz");
    let ds = Dataset::load(&p).unwrap();
    assert_eq!(ds.num_classes, 2);
    assert_eq!(
        ds.ratings,
        two.iter().map(|&b| b as u32).collect::<Vec<_>>()
    );
}

#[test]
fn a_separate_ratings_file_rates_named_trajectories() {
    let tmp = common::tempdir();
    let d = |n: &str| tmp.path().join(n);
    let reference = reference();
    padded(&reference, &d("unrated.npz"), false);
    padded(&reference, &d("rated.npz"), true);
    let mut text = String::from("trajectory,rating\n");
    for (i, r) in reference.ratings.iter().enumerate().rev() {
        text += &format!("{i},{}\n", r + 1);
    }
    std::fs::write(d("all.csv"), &text).unwrap();
    let opts = |file: &str, strict: bool| LoadOptions {
        ratings: Some(d(file)),
        rating_base: 1,
        strict,
        ..LoadOptions::default()
    };
    let rated = Dataset::load(d("rated.npz")).unwrap();
    let ds = Dataset::load_with(d("unrated.npz"), &opts("all.csv", true)).unwrap();
    same_trajectories(&ds, &rated);
    // Without ratings the data is refused for training, not misread.
    let e = Dataset::load(d("unrated.npz")).unwrap_err().to_string();
    assert!(e.contains("no ratings"), "{e}");
    // The file's own ratings are replaced, with a warning.
    let (_, w) = Dataset::load_with_warnings(d("rated.npz"), &opts("all.csv", true)).unwrap();
    assert!(w.iter().any(|w| w.contains("replaced")), "{w:?}");
    // Trajectories the file leaves out: left out with a warning, or refused.
    let partial: String = text
        .lines()
        .filter(|l| !l.starts_with("4,"))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d("partial.csv"), partial).unwrap();
    let (ds, w) =
        Dataset::load_with_warnings(d("unrated.npz"), &opts("partial.csv", false)).unwrap();
    assert_eq!(ds.len(), reference.len() - 1);
    assert!(
        w.iter()
            .any(|w| w.contains("1 of the 30") && w.contains("\"4\"")),
        "{w:?}"
    );
    let e = Dataset::load_with(d("unrated.npz"), &opts("partial.csv", true)).unwrap_err();
    assert!(e.to_string().contains("strict"), "{e}");
    // Names the data does not hold, repeats and non-integers are errors.
    for (name, body, needle) in [
        ("extra.csv", format!("{text}30,1\n"), "\"30\""),
        ("twice.csv", format!("{text}0,1\n"), "rated twice"),
        (
            "frac.csv",
            "trajectory,rating\n0,1.5\n".to_string(),
            "not an integer",
        ),
        ("cols.csv", "id,score\n0,1\n".to_string(), "columns"),
    ] {
        std::fs::write(d(name), body).unwrap();
        let e = Dataset::load_with(d("unrated.npz"), &opts(name, false)).unwrap_err();
        assert!(e.to_string().contains(needle), "{name}: {e}");
    }
}

#[test]
fn flat_layouts_are_checked() {
    let tmp = common::tempdir();
    let p = tmp.path().join("f.npz");
    let obs = f32_bytes(&[0.0; 12]);
    // Flat observations without episode ends.
    write_zip(
        &p,
        &[("observations", npy_bytes("<f4", false, &[6, 2], &obs))],
        true,
    );
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("no episode ends"), "{e}");
    // Markers of the wrong length.
    write_zip(
        &p,
        &[
            ("observations", npy_bytes("<f4", false, &[6, 2], &obs)),
            ("terminals", npy_bytes("|b1", false, &[5], &[0, 0, 1, 0, 0])),
        ],
        true,
    );
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("terminals") && e.contains("[6]"), "{e}");
    // Lengths that do not add up.
    write_zip(
        &p,
        &[
            ("observations", npy_bytes("<f4", false, &[6, 2], &obs)),
            ("len", npy_bytes("<i8", false, &[2], &i64_bytes(&[2, 3]))),
        ],
        true,
    );
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("add up to 5"), "{e}");
    // Ratings of the wrong count for the episodes found.
    write_zip(
        &p,
        &[
            ("observations", npy_bytes("<f4", false, &[6, 2], &obs)),
            (
                "terminals",
                npy_bytes("|b1", false, &[6], &[0, 0, 1, 0, 0, 1]),
            ),
            (
                "rating",
                npy_bytes("<i8", false, &[3], &i64_bytes(&[0, 1, 1])),
            ),
        ],
        true,
    );
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("[2]") && e.contains("episode"), "{e}");
}

#[cfg(feature = "cli")]
#[test]
fn an_unrated_buffer_relabels_in_its_own_layout() {
    use cli_util::{r4, r4_argv};
    let tmp = common::tempdir();
    let d = |n: &str| tmp.path().join(n).display().to_string();
    let reference = reference();
    padded(&reference, tmp.path().join("train.npz").as_path(), true);
    let (ok, _, err) = r4_argv(
        "train --data {} --out {} --steps 10 --hidden 8 --quiet",
        &[&d("train.npz"), &d("m.r4")],
    );
    assert!(ok, "{err}");
    // Two environments, 20 steps each, episodes ending at different steps.
    let (t, envs, od, ad) = (20usize, 2usize, reference.obs_dim, reference.act_dim);
    let rows = t * envs;
    let obs: Vec<f32> = reference.obs[..rows * od].to_vec();
    let act: Vec<f32> = reference.act[..rows * ad].to_vec();
    let mut dones = vec![0u8; rows];
    for (step, env) in [(4, 0), (9, 1), (15, 0)] {
        dones[step * envs + env] = 1;
    }
    write_zip(
        tmp.path().join("buffer.npz").as_path(),
        &[
            (
                "observations",
                npy_bytes("<f4", false, &[t as u64, 2, od as u64], &f32_bytes(&obs)),
            ),
            (
                "actions",
                npy_bytes("<f4", false, &[t as u64, 2, ad as u64], &f32_bytes(&act)),
            ),
            ("dones", npy_bytes("|b1", false, &[t as u64, 2], &dones)),
        ],
        true,
    );
    let (ok, out, err) = r4_argv(
        "relabel --model {} --data {} --out {} --threads 2",
        &[&d("m.r4"), &d("buffer.npz"), &d("r.npy")],
    );
    assert!(ok, "{err}");
    assert!(out.contains("20 × 2"), "{out}");
    let bytes = std::fs::read(d("r.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[20, 2]);
    let got: Vec<f32> = npy.into_vec().unwrap();
    let model = r4_infer::load(d("m.r4")).unwrap();
    let m = model.model();
    for r in 0..rows {
        let want = m
            .reward(&obs[r * od..(r + 1) * od], &act[r * ad..(r + 1) * ad])
            .unwrap();
        assert_eq!(got[r].to_bits(), want.to_bits(), "row {r}");
    }
    // Evaluation without ratings: returns, no pairwise accuracy.
    let (ok, out, err) = r4_argv(
        "eval --model {} --data {} --json --no-plot",
        &[&d("m.r4"), &d("buffer.npz")],
    );
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["trajectories"], 5);
    assert!(j["pairwise_accuracy"].is_null(), "{j}");
    // Training refuses it, naming why.
    let (ok, _, err) = r4(&["train", "--data", &d("buffer.npz"), "--out", &d("x.r4")]);
    assert!(!ok && err.contains("no ratings"), "{err}");
}

#[test]
fn unrated_data_saves_and_loads_back_unrated() {
    let tmp = common::tempdir();
    let d = |n: &str| tmp.path().join(n);
    let reference = reference();
    padded(&reference, &d("unrated.npz"), false);
    let unrated = LoadOptions {
        require_ratings: false,
        ..LoadOptions::default()
    };
    let ds = Dataset::load_with(d("unrated.npz"), &unrated).unwrap();
    assert!(!ds.is_rated());
    r4_train::data::write_dataset_npz(&d("saved.npz"), &ds, &[]).unwrap();
    let back = Dataset::load_with(d("saved.npz"), &unrated).unwrap();
    assert!(
        !back.is_rated(),
        "saved unrated data must not come back as one class"
    );
    assert_eq!(back.obs, ds.obs);
    assert_eq!(back.act, ds.act);
    assert_eq!(back.offsets, ds.offsets);
    // And training on it is refused as unrated, as the original is.
    assert!(Dataset::load(d("saved.npz")).is_err());
    // Rated data keeps its ratings.
    r4_train::data::write_dataset_npz(&d("rated.npz"), &reference, &[]).unwrap();
    assert_eq!(
        Dataset::load(d("rated.npz")).unwrap().ratings,
        reference.ratings
    );
}
