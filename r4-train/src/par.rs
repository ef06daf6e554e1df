//! Deterministic parallel loops over jobs (trainings, runs, members): every
//! result lands at its item's index, so the output never depends on which
//! thread ran what or in which order. Rows of a batch are split by
//! r4-infer's one row split instead ([`r4_infer::rows::split_rows`]).
//!
//! ```
//! let squares = r4_train::par::map(10, 3, |i| i * i);
//! assert_eq!(squares, (0..10).map(|i| i * i).collect::<Vec<_>>());
//!
//! let mut v = vec![1, 2, 3, 4];
//! r4_train::par::for_each_mut(&mut v, 2, |i, x| *x += i);
//! assert_eq!(v, [1, 3, 5, 7]);
//! ```

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `threads`, or every core the process may use when it is 0.
pub fn threads_or_all(threads: usize) -> usize {
    r4_infer::rows::threads_or_all(threads)
}

/// Calls `f(i, &mut items[i])` for every item on up to `threads` threads (0:
/// all cores). Threads take the next unclaimed item, so long and short items
/// mix well. With one thread (or one item) nothing is spawned. A panic in `f`
/// propagates to the caller once every thread has stopped.
pub fn for_each_mut<T: Send>(items: &mut [T], threads: usize, f: impl Fn(usize, &mut T) + Sync) {
    let threads = threads_or_all(threads).min(items.len());
    if threads <= 1 {
        for (i, item) in items.iter_mut().enumerate() {
            f(i, item);
        }
        return;
    }
    let slots: Vec<Mutex<&mut T>> = items.iter_mut().map(Mutex::new).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(slot) = slots.get(i) else { break };
                    // Each slot is claimed by exactly one thread: never contended.
                    let mut item = slot.lock().unwrap_or_else(|p| p.into_inner());
                    f(i, &mut item);
                }
            });
        }
    });
}

/// `[f(0), f(1), .., f(n - 1)]`, computed on up to `threads` threads (0: all
/// cores), in index order.
pub fn map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    for_each_mut(&mut out, threads, |i, slot| *slot = Some(f(i)));
    out.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_index_order_for_any_thread_count() {
        for threads in [0, 1, 2, 5, 64] {
            let v = map(37, threads, |i| i * 3);
            assert_eq!(v, (0..37).map(|i| i * 3).collect::<Vec<_>>());
        }
        assert!(map(0, 4, |i| i).is_empty());
    }

    #[test]
    fn every_item_is_visited_once() {
        let mut v = vec![0u32; 100];
        for_each_mut(&mut v, 4, |_, x| *x += 1);
        assert!(v.iter().all(|&x| x == 1));
    }
}
