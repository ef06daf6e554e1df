//! Saving is atomic: a failure part-way leaves the previous file intact.

mod common;

use std::io::Write;

use r4_infer::{load, save, write_atomic};

#[test]
fn failed_write_leaves_previous_file_intact() {
    let tmp = common::tempdir();
    let dir = tmp.path();
    let path = dir.join("model.r4");
    let first = common::random_model(1, 3, 1, true, &[4], 1);
    save(&path, &first.parts()).unwrap();
    let before = std::fs::read(&path).unwrap();
    let err = write_atomic(&path, |f| {
        f.write_all(&before[..before.len() / 2])?;
        Err(std::io::Error::other("disk full (simulated)"))
    })
    .unwrap_err();
    assert_eq!(err.to_string(), "disk full (simulated)");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        leftovers.len(),
        1,
        "temporary file left behind: {leftovers:?}"
    );
    // A successful save replaces it, and loads back.
    let second = common::random_model(2, 3, 1, true, &[4], 1);
    save(&path, &second.parts()).unwrap();
    let loaded = load(&path).unwrap();
    assert_eq!(loaded.floats()[8..], second.params[..]); // after 4 means and 4 inverse stds
}

#[test]
fn load_errors_name_the_file() {
    let tmp = common::tempdir();
    let dir = tmp.path();
    let missing = dir.join("missing.r4");
    let e = load(&missing).unwrap_err().to_string();
    assert!(e.contains("missing.r4"), "{e}");
    let junk = dir.join("junk.r4");
    std::fs::write(&junk, b"hello").unwrap();
    let e = load(&junk).unwrap_err().to_string();
    assert!(e.contains("junk.r4") && e.contains("bad magic"), "{e}");
    assert!(
        save(
            dir.join("no/such/dir/m.r4"),
            &common::random_model(1, 3, 1, true, &[], 1).parts()
        )
        .is_err()
    );
}
