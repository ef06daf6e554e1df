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

#[test]
fn a_killed_save_leaves_no_temporary_file_behind_the_next_save() {
    let tmp = common::tempdir();
    let path = tmp.path().join("model.r4");
    // A temporary file of a process that no longer exists (pid 2^31 - 2 is
    // never a live process on Linux), and one of this process.
    let stale = tmp.path().join(".model.r4.tmp-2147483646-0");
    let ours = tmp
        .path()
        .join(format!(".model.r4.tmp-{}-999", std::process::id()));
    let unrelated = tmp.path().join(".other.r4.tmp-2147483646-0");
    for p in [&stale, &ours, &unrelated] {
        std::fs::write(p, b"partial").unwrap();
    }
    let m = common::random_model(1, 3, 1, true, &[4], 1);
    save(&path, &m.parts()).unwrap();
    if std::path::Path::new("/proc/self").exists() {
        assert!(!stale.exists(), "stale temporary file kept");
    }
    assert!(ours.exists() && unrelated.exists());
}

#[test]
fn model_reads_are_bounded_by_what_the_format_holds() {
    let tmp = common::tempdir();
    // Not a model: refused after the magic, whatever its size.
    let p = tmp.path().join("data.npz");
    std::fs::write(&p, vec![7u8; 1 << 20]).unwrap();
    assert!(matches!(
        r4_infer::read_model_file(&p),
        Err(r4_infer::LoadError::Decode(
            _,
            r4_infer::InferError::BadMagic
        ))
    ));
    #[cfg(unix)]
    {
        let link = tmp.path().join("zero.r4");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        assert!(load(&link).is_err());
    }
    assert!(load(tmp.path()).is_err());
    const { assert!(r4_infer::MAX_FILE_BYTES > 4 << 30) };
}
