//! The reward path through the C ABI allocates nothing, and the vectorised
//! batch path gives exactly the scalar path's bits.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use r4::*;

mod common;

fn model_bytes(members: u32) -> Vec<u8> {
    common::model_bytes(&[100, 100], members, 0.3, 0.1, 2.0)
}

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Allocations made by this thread: tests run concurrently, so only the
    // measuring thread's own allocations count.
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn count() {
    ALLOCS.fetch_add(1, Ordering::SeqCst);
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}

fn mine() -> usize {
    MINE.with(|c| c.get())
}

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn inputs(rows: usize) -> (Vec<f32>, Vec<f32>) {
    let mut s = 3u32;
    let mut next = || {
        s = s.wrapping_mul(1664525).wrapping_add(1013904223);
        (s >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
    };
    (
        (0..rows * 10).map(|_| next()).collect(),
        (0..rows * 2).map(|_| next()).collect(),
    )
}

#[test]
fn reward_calls_allocate_nothing() {
    let bytes = model_bytes(3);
    let mut m: *mut r4_model = std::ptr::null_mut();
    // SAFETY: valid bytes and out-pointer.
    assert_eq!(
        unsafe { r4_model_from_bytes(bytes.as_ptr(), bytes.len(), &mut m) },
        r4_status::R4_OK
    );
    let (obs, act) = inputs(64);
    let mut out = vec![0.0f32; 64];
    let (mut r, mut mean, mut sd, mut g) = (0.0f32, 0.0f32, 0.0f32, 0.0f64);
    // Warm up once (CPU feature detection caches its answer in a static).
    // SAFETY: all pointers valid with the stated sizes.
    unsafe { r4_reward_batch(m, obs.as_ptr(), act.as_ptr(), 64, out.as_mut_ptr()) };
    // The counter works: an allocation on this thread is seen.
    let probe = mine();
    drop(std::hint::black_box(vec![1u8; 10]));
    assert!(mine() > probe);
    let before = mine();
    for i in 0..64 {
        // SAFETY: all pointers valid with the stated sizes.
        unsafe {
            assert_eq!(
                r4_reward(
                    m,
                    obs[i * 10..].as_ptr(),
                    10,
                    act[i * 2..].as_ptr(),
                    2,
                    &mut r
                ),
                r4_status::R4_OK
            );
            assert_eq!(
                r4_reward_ensemble(
                    m,
                    obs[i * 10..].as_ptr(),
                    10,
                    act[i * 2..].as_ptr(),
                    2,
                    &mut mean,
                    &mut sd
                ),
                r4_status::R4_OK
            );
            // error paths too
            assert_eq!(
                r4_reward(m, obs.as_ptr(), 9, act.as_ptr(), 2, &mut r),
                r4_status::R4_LENGTH_MISMATCH
            );
        }
    }
    // SAFETY: all pointers valid with the stated sizes.
    unsafe {
        assert_eq!(
            r4_reward_batch(m, obs.as_ptr(), act.as_ptr(), 64, out.as_mut_ptr()),
            r4_status::R4_OK
        );
        assert_eq!(
            r4_return(m, obs.as_ptr(), act.as_ptr(), 64, &mut g),
            r4_status::R4_OK
        );
    }
    let after = mine();
    // The count can see an allocation on this thread (else the zero below
    // would prove nothing).
    let probe = mine();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert_eq!(
        mine(),
        probe + 1,
        "the counting allocator missed an allocation"
    );
    drop(v);
    assert_eq!(
        after - before,
        0,
        "reward calls allocated {} times",
        after - before
    );
    // SAFETY: model from r4_model_from_bytes.
    unsafe { r4_model_free(m) };
}

#[test]
fn vectorised_batch_equals_scalar_bit_for_bit() {
    for members in [1u32, 4] {
        let bytes = model_bytes(members);
        let owned = r4_infer::OwnedModel::from_bytes(&bytes).unwrap();
        let model = owned.model();
        let rows = 2000;
        let (obs, act) = inputs(rows);
        let mut base = vec![0.0f32; rows];
        r4::batch::rewards_with(r4::batch::Isa::Baseline, &model, &obs, &act, &mut base).unwrap();
        let mut fast = vec![0.0f32; rows];
        for isa in [
            r4::batch::Isa::Avx512,
            r4::batch::Isa::Avx2,
            r4::batch::Isa::best(),
        ] {
            r4::batch::rewards_with(isa, &model, &obs, &act, &mut fast).unwrap();
            let worst = fast
                .iter()
                .zip(&base)
                .map(|(a, b)| (a - b).abs() / b.abs().max(1e-30))
                .fold(0.0f32, f32::max);
            assert_eq!(
                worst,
                0.0,
                "{isa:?} build (available: {}) differs from baseline by {worst}",
                isa.available()
            );
        }
        for (r, &v) in fast.iter().enumerate() {
            let one = model
                .reward(&obs[r * 10..(r + 1) * 10], &act[r * 2..(r + 1) * 2])
                .unwrap();
            assert_eq!(one.to_bits(), v.to_bits());
        }
    }
}

#[test]
fn concurrent_rewards_on_one_model() {
    let bytes = model_bytes(2);
    let mut m: *mut r4_model = std::ptr::null_mut();
    // SAFETY: valid bytes and out-pointer.
    assert_eq!(
        unsafe { r4_model_from_bytes(bytes.as_ptr(), bytes.len(), &mut m) },
        r4_status::R4_OK
    );
    let (obs, act) = inputs(32);
    let addr = m as usize;
    let results: Vec<Vec<u32>> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..4)
            .map(|_| {
                let (obs, act) = (&obs, &act);
                s.spawn(move || {
                    (0..32)
                        .map(|i| {
                            let mut r = 0.0f32;
                            // SAFETY: the model is live for the whole scope; reward calls are thread-safe.
                            let st = unsafe {
                                r4_reward(
                                    addr as *const r4_model,
                                    obs[i * 10..].as_ptr(),
                                    10,
                                    act[i * 2..].as_ptr(),
                                    2,
                                    &mut r,
                                )
                            };
                            assert_eq!(st, r4_status::R4_OK);
                            r.to_bits()
                        })
                        .collect()
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(results.windows(2).all(|w| w[0] == w[1]));
    // SAFETY: model from r4_model_from_bytes.
    unsafe { r4_model_free(m) };
}

#[test]
fn threaded_batches_give_the_single_thread_bits_and_fast_stays_within_its_bound() {
    for members in [2u32] {
        let bytes = model_bytes(members);
        let mut m: *mut r4_model = std::ptr::null_mut();
        // SAFETY: valid bytes and out-pointer.
        assert_eq!(
            unsafe { r4_model_from_bytes(bytes.as_ptr(), bytes.len(), &mut m) },
            r4_status::R4_OK
        );
        // Enough rows for up to 4 threads of 4096 rows, and a ragged last part.
        let rows = 12_301;
        let (obs, act) = inputs(rows);
        let mut one = vec![0.0f32; rows];
        // SAFETY: live model, arrays of the stated sizes.
        let st = unsafe { r4_reward_batch(m, obs.as_ptr(), act.as_ptr(), rows, one.as_mut_ptr()) };
        assert_eq!(st, r4_status::R4_OK);
        for threads in [0usize, 1, 3, 7] {
            let mut out = vec![0.0f32; rows];
            // SAFETY: as above.
            let st = unsafe {
                r4_reward_batch_mt(
                    m,
                    obs.as_ptr(),
                    act.as_ptr(),
                    rows,
                    out.as_mut_ptr(),
                    threads,
                    0,
                )
            };
            assert_eq!(st, r4_status::R4_OK);
            assert!(
                out.iter()
                    .zip(&one)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{threads} threads"
            );
        }
        let mut fast = vec![0.0f32; rows];
        // SAFETY: as above.
        let st =
            unsafe { r4_reward_batch_fast(m, obs.as_ptr(), act.as_ptr(), rows, fast.as_mut_ptr()) };
        assert_eq!(st, r4_status::R4_OK);
        let worst = fast
            .iter()
            .zip(&one)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-5, "fast path deviates by {worst}");
        let mut fast_mt = vec![0.0f32; rows];
        // SAFETY: as above.
        let st = unsafe {
            r4_reward_batch_mt(
                m,
                obs.as_ptr(),
                act.as_ptr(),
                rows,
                fast_mt.as_mut_ptr(),
                2,
                1,
            )
        };
        assert_eq!(st, r4_status::R4_OK);
        assert!(
            fast_mt
                .iter()
                .zip(&fast)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
        // Refusals: NaN input leaves `out` alone; a null output is refused.
        let mut bad = obs.clone();
        bad[77] = f32::NAN;
        let mut out = vec![7.0f32; rows];
        // SAFETY: as above.
        let st = unsafe {
            r4_reward_batch_mt(m, bad.as_ptr(), act.as_ptr(), rows, out.as_mut_ptr(), 2, 1)
        };
        assert_eq!(st, r4_status::R4_NON_FINITE_INPUT);
        assert!(out.iter().all(|&v| v == 7.0));
        // SAFETY: a null output with rows > 0 must be refused, not written.
        let st = unsafe {
            r4_reward_batch_fast(m, obs.as_ptr(), act.as_ptr(), rows, std::ptr::null_mut())
        };
        assert_eq!(st, r4_status::R4_NULL_POINTER);
        // SAFETY: model from r4_model_from_bytes.
        unsafe { r4_model_free(m) };
    }
}
