//! Input crafted by an attacker or a careless user: every case is refused
//! up front with a message that names the problem, or read correctly.

use r4_train::data::{Dataset, LoadOptions};

mod common;
use common::{f32_bytes, npy_bytes, rated_members, write_zip};

#[test]
fn fortran_and_c_order_load_to_the_same_dataset() {
    let tmp = common::tempdir();
    let (c, f) = (tmp.path().join("c.npz"), tmp.path().join("f.npz"));
    write_zip(&c, &rated_members(24, 9, 3, 2, false), true);
    write_zip(&f, &rated_members(24, 9, 3, 2, true), false);
    let (a, b) = (Dataset::load(&c).unwrap(), Dataset::load(&f).unwrap());
    assert_eq!(a, b);
    assert_eq!(a.len(), 24);
    assert_eq!(a.horizon, 9);
}

#[test]
fn a_corrupted_byte_inside_a_member_is_refused() {
    let tmp = common::tempdir();
    let p = tmp.path().join("c.npz");
    // Stored (not deflated) members: flip one byte of obs's data in place.
    write_zip(&p, &rated_members(8, 4, 2, 1, false), false);
    let mut bytes = std::fs::read(&p).unwrap();
    let at = bytes.windows(6).position(|w| w == b"\x93NUMPY").unwrap() + 200;
    bytes[at] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("corrupt") || e.contains("checksum"), "{e}");
}

#[test]
fn shapes_are_checked_before_anything_is_decompressed() {
    let tmp = common::tempdir();
    let mut m = rated_members(8, 4, 2, 1, false);
    // A shape whose element count overflows 64 bits.
    m[0].1 = npy_bytes("<f4", false, &[1 << 40, 1 << 40, 2], &f32_bytes(&[0.0; 4]));
    let p = tmp.path().join("overflow.npz");
    write_zip(&p, &m, true);
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("64 bits"), "{e}");
    // A shape that does not match the member's size (a zip bomb declares a
    // small array and holds gigabytes, or the reverse).
    m[0].1 = npy_bytes("<f4", false, &[8, 4, 2], &vec![0u8; 1 << 20]);
    let p = tmp.path().join("bomb.npz");
    write_zip(&p, &m, true);
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("declares") && e.contains("needs"), "{e}");
    // Honest shapes above the input limit.
    let p = tmp.path().join("big.npz");
    write_zip(&p, &rated_members(64, 50, 10, 2, false), true);
    let small = LoadOptions {
        max_input_bytes: 10_000,
        ..LoadOptions::default()
    };
    let e = Dataset::load_with(&p, &small).unwrap_err().to_string();
    assert!(
        e.contains("input limit") && e.contains("--max-input-bytes"),
        "{e}"
    );
    assert!(Dataset::load(&p).is_ok());
}

#[test]
fn oversized_and_hostile_headers_are_refused_and_not_echoed() {
    let tmp = common::tempdir();
    let mut m = rated_members(8, 4, 2, 1, false);
    // npy v2 claiming a 4 GiB header.
    let mut v2 = b"\x93NUMPY\x02\x00".to_vec();
    v2.extend_from_slice(&u32::MAX.to_le_bytes());
    v2.extend_from_slice(&[b' '; 64]);
    m[0].1 = v2;
    let p = tmp.path().join("v2.npz");
    write_zip(&p, &m, true);
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("exceeds"), "{e}");
    // A deeply nested 9 KB header is refused with a short message.
    let nested = format!(
        "{{'descr': {}'<f4'{}, }}",
        "[".repeat(4500),
        "]".repeat(4500)
    );
    let mut bad = b"\x93NUMPY\x01\x00".to_vec();
    bad.extend_from_slice(&(nested.len() as u16).to_le_bytes());
    bad.extend_from_slice(nested.as_bytes());
    m[0].1 = bad;
    let p = tmp.path().join("nested.npz");
    write_zip(&p, &m, true);
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.len() < 400, "message of {} bytes", e.len());
    // Pickled objects are never read.
    m[0].1 = npy_bytes("|O", false, &[8, 4, 2], &[0u8; 64]);
    let p = tmp.path().join("pickle.npz");
    write_zip(&p, &m, true);
    let e = Dataset::load(&p).unwrap_err().to_string();
    assert!(e.contains("not supported"), "{e}");
}

#[test]
fn a_huge_rating_is_reindexed_without_allocating_for_its_classes() {
    let tmp = common::tempdir();
    let mut m = rated_members(8, 4, 2, 1, false);
    let r: Vec<i64> = vec![0, 1, 2, 3, 0, 1, 2, 4_294_967_295];
    m[3].1 = npy_bytes("<i8", false, &[8], &common::i64_bytes(&r));
    let p = tmp.path().join("r.npz");
    write_zip(&p, &m, true);
    let (ds, w) = Dataset::load_with_warnings(&p, &LoadOptions::default()).unwrap();
    assert_eq!(ds.num_classes, 5);
    assert_eq!(ds.ratings[7], 4);
    assert!(w.len() == 1 && w[0].contains("4294967295→4"), "{w:?}");
    let strict = LoadOptions {
        strict: true,
        ..LoadOptions::default()
    };
    let e = Dataset::load_with(&p, &strict).unwrap_err().to_string();
    assert!(e.contains("4294967283 more") && e.contains("strict"), "{e}");
    let csv = tmp.path().join("r.csv");
    std::fs::write(&csv, "trajectory,rating,obs_0\na,0,1\nb,4294967295,2\n").unwrap();
    let e = Dataset::load_with(&csv, &strict).unwrap_err().to_string();
    assert!(e.contains("level"), "{e}");
    assert_eq!(Dataset::load(&csv).unwrap().ratings, vec![0, 1]);
}

#[test]
fn devices_and_folders_are_not_read_without_bound() {
    let tmp = common::tempdir();
    let e = Dataset::load(tmp.path().join("x.npz"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot open"), "{e}");
    std::fs::create_dir(tmp.path().join("d.csv")).unwrap();
    let e = Dataset::load(tmp.path().join("d.csv"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("folder"), "{e}");
    #[cfg(unix)]
    {
        let link = tmp.path().join("zero.csv");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let opts = LoadOptions {
            max_input_bytes: 1 << 20,
            ..LoadOptions::default()
        };
        // /dev/zero is one endless header line: the reader stops at the limit,
        // and at the longest line a CSV may hold even with the default limit.
        assert!(Dataset::load_with(&link, &opts).is_err());
        let e = Dataset::load(&link).unwrap_err().to_string();
        assert!(e.contains("line longer than"), "{e}");
        let link = tmp.path().join("zero.npz");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        assert!(Dataset::load_with(&link, &opts).is_err());
    }
}

#[test]
fn csv_structure_errors_name_the_line_and_column() {
    let tmp = common::tempdir();
    let load = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        Dataset::load(&p).unwrap_err().to_string()
    };
    let e = load("re.csv", "trajectory,rating,obs_0\na,0,1\nb,1,2\na,0,3\n");
    assert!(
        e.contains("line 4") && e.contains("reappears") && e.contains("trajectory"),
        "{e}"
    );
    let e = load(
        "tr.csv",
        "trajectory,rating,obs_0,true_return\na,0,1,5\na,0,1,6\nb,1,2,7\n",
    );
    assert!(
        e.contains("line 3") && e.contains("true_return") && e.contains("constant"),
        "{e}"
    );
    let e = load(
        "dup.csv",
        "trajectory,rating,obs_0,obs_0\na,0,1,1\nb,1,2,2\n",
    );
    assert!(e.contains("columns 3 and 4 are both named obs_0"), "{e}");
    let e = load("big.csv", "trajectory,rating,obs_0\na,0,1\nb,1e300,2\n");
    assert!(
        e.contains("line 3") && e.contains("1e300") && !e.contains("922337"),
        "{e}"
    );
}
