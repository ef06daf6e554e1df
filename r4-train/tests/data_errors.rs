//! Every bad-input case of the loaders gives a clear error naming the file,
//! the trajectory and the step.

use std::path::Path;

use r4_train::data::Dataset;

mod common;

enum Arr {
    F(Vec<u64>, Vec<f32>),
    I(Vec<u64>, Vec<i64>),
}

fn write_npz(path: &Path, arrays: &[(&str, Arr)]) {
    let members: Vec<(&str, Vec<u8>)> = arrays
        .iter()
        .map(|(name, a)| match a {
            Arr::F(shape, v) => (
                *name,
                common::npy_bytes("<f4", false, shape, &common::f32_bytes(v)),
            ),
            Arr::I(shape, v) => (
                *name,
                common::npy_bytes("<i8", false, shape, &common::i64_bytes(v)),
            ),
        })
        .collect();
    common::write_zip(path, &members, true);
}

/// 4 trajectories, horizon 3, obs 2, act 1, ratings 0..3.
fn good() -> Vec<(&'static str, Arr)> {
    vec![
        (
            "obs",
            Arr::F(vec![4, 3, 2], (0..24).map(|i| i as f32 * 0.1).collect()),
        ),
        (
            "act",
            Arr::F(vec![4, 3, 1], (0..12).map(|i| i as f32 * 0.01).collect()),
        ),
        ("len", Arr::I(vec![4], vec![3, 2, 1, 3])),
        ("rating", Arr::I(vec![4], vec![0, 1, 2, 3])),
    ]
}

fn load_with(
    name: &str,
    edit: impl FnOnce(&mut Vec<(&'static str, Arr)>),
) -> Result<Dataset, String> {
    let mut arrays = good();
    edit(&mut arrays);
    let tmp = common::tempdir();
    let p = tmp.path().join(name);
    write_npz(&p, &arrays);
    Dataset::load(&p).map_err(|e| e.to_string())
}

fn set(arrays: &mut [(&'static str, Arr)], name: &str, a: Arr) {
    if let Some((_, v)) = arrays.iter_mut().find(|(n, _)| *n == name) {
        *v = a;
    }
}

#[test]
fn a_good_npz_loads_without_padding() {
    let ds = load_with("good.npz", |_| {}).unwrap();
    assert_eq!(
        (ds.len(), ds.obs_dim, ds.act_dim, ds.num_classes, ds.horizon),
        (4, 2, 1, 4, 3)
    );
    assert_eq!(ds.offsets, vec![0, 3, 5, 6, 9]);
    // Trajectory 1 holds rows 0..2 of its padded block.
    assert_eq!(&ds.obs[6..10], &[0.6, 0.7, 0.8, 0.90000004]);
}

#[test]
fn npz_errors_name_file_trajectory_and_step() {
    let e = load_with("nan.npz", |a| {
        let mut obs: Vec<f32> = (0..24).map(|i| i as f32).collect();
        obs[(2 * 3) * 2 + 1] = f32::NAN; // (trajectory 2 · H + step 0) · obs_dim + 1
        set(a, "obs", Arr::F(vec![4, 3, 2], obs));
    })
    .unwrap_err();
    assert!(
        e.contains("nan.npz") && e.contains("trajectory 2, step 0") && e.contains("obs[1] is NaN"),
        "{e}"
    );
    // NaN in padding is ignored.
    load_with("nan-pad.npz", |a| {
        let mut obs: Vec<f32> = (0..24).map(|i| i as f32).collect();
        obs[(2 * 3 + 2) * 2] = f32::NAN; // trajectory 2 has length 1: step 2 is padding
        set(a, "obs", Arr::F(vec![4, 3, 2], obs));
    })
    .unwrap();
    let e = load_with("inf-act.npz", |a| {
        let mut act: Vec<f32> = vec![0.0; 12];
        act[3 + 1] = f32::INFINITY;
        set(a, "act", Arr::F(vec![4, 3, 1], act));
    })
    .unwrap_err();
    assert!(
        e.contains("trajectory 1, step 1") && e.contains("act[0] is inf"),
        "{e}"
    );
    let e = load_with("ragged.npz", |a| {
        set(a, "act", Arr::F(vec![4, 2, 1], vec![0.0; 8]))
    })
    .unwrap_err();
    assert!(e.contains("act must be [N, H, act_dim]"), "{e}");
    let e = load_with("len0.npz", |a| {
        set(a, "len", Arr::I(vec![4], vec![3, 0, 1, 3]))
    })
    .unwrap_err();
    assert!(
        e.contains("trajectory 1") && e.contains("length 0 out of range 1..=3"),
        "{e}"
    );
    let e = load_with("len9.npz", |a| {
        set(a, "len", Arr::I(vec![4], vec![3, 9, 1, 3]))
    })
    .unwrap_err();
    assert!(e.contains("length 9 out of range"), "{e}");
    let e = load_with("neg.npz", |a| {
        set(a, "rating", Arr::I(vec![4], vec![0, -1, 2, 3]))
    })
    .unwrap_err();
    assert!(e.contains("trajectory 1") && e.contains("rating -1"), "{e}");
    // An unused level is re-indexed (with a warning, see `rating_scales`).
    let ds = load_with("gap.npz", |a| {
        set(a, "rating", Arr::I(vec![4], vec![0, 1, 3, 3]))
    })
    .unwrap();
    assert_eq!((ds.ratings, ds.num_classes), (vec![0, 1, 2, 2], 3));
    let e = load_with("one.npz", |a| {
        set(a, "rating", Arr::I(vec![4], vec![0, 0, 0, 0]))
    })
    .unwrap_err();
    assert!(e.contains("at least 2 classes"), "{e}");
    let e = load_with("empty.npz", |a| {
        set(a, "obs", Arr::F(vec![0, 3, 2], vec![]));
        set(a, "act", Arr::F(vec![0, 3, 1], vec![]));
        set(a, "len", Arr::I(vec![0], vec![]));
        set(a, "rating", Arr::I(vec![0], vec![]));
    })
    .unwrap_err();
    assert!(e.contains("no trajectories"), "{e}");
    let e = load_with("norating.npz", |a| a.retain(|(n, _)| *n != "rating")).unwrap_err();
    assert!(e.contains("no ratings"), "{e}");
    let tmp = common::tempdir();
    let p = tmp.path().join("junk.npz");
    std::fs::write(&p, b"not a zip").unwrap();
    assert!(
        Dataset::load(&p)
            .unwrap_err()
            .to_string()
            .contains("junk.npz")
    );
    assert!(
        Dataset::load(tmp.path().join("data.parquet"))
            .unwrap_err()
            .to_string()
            .contains("unknown data format")
    );
}

fn csv(name: &str, text: &str) -> Result<Dataset, String> {
    let tmp = common::tempdir();
    let p = tmp.path().join(name);
    std::fs::write(&p, text).unwrap();
    Dataset::load(&p).map_err(|e| e.to_string())
}

#[test]
fn the_documented_csv_example_loads() {
    let ds = Dataset::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/example.csv"
    ))
    .unwrap();
    assert_eq!(
        (ds.len(), ds.obs_dim, ds.act_dim, ds.num_classes),
        (3, 2, 1, 3)
    );
    assert_eq!(ds.offsets, vec![0, 2, 5, 6]);
    assert_eq!(ds.ratings, vec![2, 0, 1]);
    assert_eq!(ds.true_return, Some(vec![1.5, -2.0, 0.1]));
}

#[test]
fn csv_errors_name_file_trajectory_and_step() {
    let head = "trajectory,rating,obs_0,act_0\n";
    let e = csv("nan.csv", &format!("{head}a,0,1,1\na,0,NaN,1\nb,1,0,0\n")).unwrap_err();
    assert!(
        e.contains("nan.csv") && e.contains("trajectory 0, step 1") && e.contains("obs[0] is NaN"),
        "{e}"
    );
    let e = csv("text.csv", &format!("{head}a,0,1,x\nb,1,0,0\n")).unwrap_err();
    assert!(
        e.contains("line 2") && e.contains("act \"x\" is not a number"),
        "{e}"
    );
    let e = csv("mixed.csv", &format!("{head}a,0,1,1\na,1,1,1\nb,1,0,0\n")).unwrap_err();
    assert!(
        e.contains("trajectory 0, step 1") && e.contains("differs"),
        "{e}"
    );
    let e = csv("short.csv", &format!("{head}a,0,1\n")).unwrap_err();
    assert!(e.contains("short.csv"), "{e}");
    let ds = csv("gap.csv", &format!("{head}a,0,1,1\nb,2,0,0\n")).unwrap();
    assert_eq!(ds.ratings, vec![0, 1]);
    let e = csv("single.csv", &format!("{head}a,0,1,1\n")).unwrap_err();
    assert!(e.contains("at least 2 classes"), "{e}");
    let e = csv("empty.csv", head).unwrap_err();
    assert!(e.contains("no rows"), "{e}");
    let e = csv("noid.csv", "rating,obs_0\n0,1\n").unwrap_err();
    assert!(e.contains("no trajectory column"), "{e}");
    let e = csv("skip.csv", "trajectory,rating,obs_0,obs_2\na,0,1,1\n").unwrap_err();
    assert!(e.contains("obs_1 is missing"), "{e}");
    let e = csv("frac.csv", &format!("{head}a,0.5,1,1\n")).unwrap_err();
    assert!(e.contains("not an integer"), "{e}");
}

#[test]
fn csv_with_two_rating_or_trajectory_columns_is_refused() {
    for (name, head) in [
        ("two_ratings.csv", "trajectory,rating,obs_0,rating"),
        ("rating_and_class.csv", "trajectory,rating,obs_0,class"),
        ("two_ids.csv", "trajectory,episode,rating,obs_0"),
    ] {
        let e = csv(name, &format!("{head}\na,0,1,1\nb,1,0,0\n")).unwrap_err();
        assert!(
            e.contains(name) && e.contains("both give the") && e.contains("keep one"),
            "{e}"
        );
    }
    // A ratings file likewise.
    let tmp = common::tempdir();
    let ratings = tmp.path().join("ratings.csv");
    std::fs::write(&ratings, "trajectory,rating,class\n0,1,1\n1,0,0\n").unwrap();
    let data = tmp.path().join("data.csv");
    std::fs::write(&data, "trajectory,obs_0\na,1\nb,0\n").unwrap();
    let opts = r4_train::data::LoadOptions {
        ratings: Some(ratings),
        ..Default::default()
    };
    let e = Dataset::load_with(&data, &opts).unwrap_err().to_string();
    assert!(e.contains("both give the rating"), "{e}");
}
