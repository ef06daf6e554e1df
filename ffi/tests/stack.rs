//! Stack use of every reward entry point, measured: each runs at the bottom
//! of a recursion of 1 KiB frames on a thread with a fixed stack, and the
//! deepest recursion that still completes, against a no-op at the same
//! place, gives the entry point's stack in KiB (to within one frame). A
//! stack overflow kills the process, so each try runs in a child process
//! (this test binary again). Release build only (`--ignored` in
//! `scripts/test.sh`): debug frames are several times larger and are not
//! what ships.

use std::hint::black_box;
use std::process::Command;

use r4::*;

mod common;

/// Stack of the measuring thread.
const STACK: usize = 192 * 1024;
/// The bound `ffi/src/lib.rs` documents, in KiB.
const DOCUMENTED_KIB: usize = 10;

#[inline(never)]
fn burn(depth: usize, f: &dyn Fn()) {
    let mut pad = [0u8; 1024];
    black_box(&mut pad);
    if depth == 0 {
        f();
    } else {
        burn(depth - 1, f);
    }
    black_box(&pad);
}

/// In a child: runs entry `entry` below `depth` frames, exits 0 if it returns.
fn child(entry: &str, depth: usize, width: u32) {
    let bytes = common::model_bytes(&[width, width], 2, 0.05, 0.1, 1.0);
    let mut model: *mut r4_model = std::ptr::null_mut();
    // SAFETY: valid bytes and out-pointer.
    assert_eq!(
        unsafe { r4_model_from_bytes(bytes.as_ptr(), bytes.len(), &mut model) },
        r4_status::R4_OK
    );
    let addr = model as usize;
    let entry = entry.to_string();
    let t = std::thread::Builder::new()
        .stack_size(STACK)
        .spawn(move || {
            let m = addr as *const r4_model;
            let obs = [0.3f32; 64 * 10];
            let act = [-0.2f32; 64 * 2];
            let f = || {
                // The outputs live here for every entry (the no-op too), so
                // they cancel out of the difference.
                let mut out = [0.0f32; 64];
                let (mut mean, mut sd, mut ret) = (0.0f32, 0.0f32, 0.0f64);
                // SAFETY: a live model, and buffers of the sizes passed.
                let s = unsafe {
                    match entry.as_str() {
                        "none" => r4_status::R4_OK,
                        "r4_reward" => r4_reward(m, obs.as_ptr(), 10, act.as_ptr(), 2, &mut out[0]),
                        "r4_reward_ensemble" => r4_reward_ensemble(
                            m,
                            obs.as_ptr(),
                            10,
                            act.as_ptr(),
                            2,
                            &mut mean as *mut f32,
                            &mut sd as *mut f32,
                        ),
                        "r4_reward_batch" => {
                            r4_reward_batch(m, obs.as_ptr(), act.as_ptr(), 64, out.as_mut_ptr())
                        }
                        "r4_return" => {
                            r4_return(m, obs.as_ptr(), act.as_ptr(), 64, &mut ret as *mut f64)
                        }
                        other => panic!("unknown entry {other}"),
                    }
                };
                black_box((&out, mean, sd, ret));
                assert_eq!(s, r4_status::R4_OK);
            };
            burn(depth, &f);
        })
        .unwrap();
    t.join().unwrap();
    // SAFETY: the model from above, freed once.
    unsafe { r4_model_free(model) };
}

#[test]
#[ignore = "the child process of the stack test; runs only with R4_STACK_CHILD set"]
fn stack_child() {
    if let Ok(spec) = std::env::var("R4_STACK_CHILD") {
        let mut it = spec.split(':');
        let entry = it.next().unwrap();
        let depth: usize = it.next().unwrap().parse().unwrap();
        let width: u32 = it.next().unwrap().parse().unwrap();
        child(entry, depth, width);
        std::process::exit(0);
    }
}

/// The deepest recursion under which `entry` completes.
fn deepest(entry: &str, width: u32) -> usize {
    let runs = |depth: usize| {
        Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "stack_child",
                "--include-ignored",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env("R4_STACK_CHILD", format!("{entry}:{depth}:{width}"))
            .output()
            .unwrap()
            .status
            .success()
    };
    let (mut lo, mut hi) = (0usize, STACK / 1024);
    assert!(runs(lo), "{entry} fails even without recursion");
    while lo + 1 < hi {
        let mid = (lo + hi) / 2;
        if runs(mid) { lo = mid } else { hi = mid }
    }
    lo
}

#[test]
#[ignore = "release build: cargo test --release -p r4-ffi --test stack -- --ignored"]
fn every_reward_entry_point_stays_within_the_documented_stack() {
    let mut report = String::new();
    for width in [100u32, 1024] {
        let base = deepest("none", width);
        for entry in [
            "r4_reward",
            "r4_reward_ensemble",
            "r4_reward_batch",
            "r4_return",
        ] {
            let kib = base - deepest(entry, width);
            report += &format!("{entry} (10-{width}-{width}-1, 2 members): {kib} KiB\n");
            assert!(
                kib <= DOCUMENTED_KIB,
                "{entry} with hidden width {width} uses about {kib} KiB of stack, above the documented {DOCUMENTED_KIB} KiB"
            );
        }
    }
    println!("{report}");
}
