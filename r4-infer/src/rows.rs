//! The one way rows are split over threads (with `std`): contiguous parts,
//! one per thread, so every row's result is the one a single thread gives
//! and nothing depends on the thread count. The C ABI's `r4_reward_batch_mt`,
//! Python's `Model.reward` and the trainer's evaluation all split through
//! [`split_rows`].
//!
//! ```
//! let mut out = vec![0usize; 10];
//! r4_infer::rows::split_rows(&mut out, 3, 1, || "panicked", |first, part| {
//!     for (i, x) in part.iter_mut().enumerate() {
//!         *x = first + i;
//!     }
//!     Ok::<(), &str>(())
//! })
//! .unwrap();
//! assert_eq!(out, (0..10).collect::<Vec<_>>());
//! ```

use std::vec::Vec;

use crate::error::InferError;
use crate::model::Model;

/// `threads`, or every core the process may use when it is 0.
pub fn threads_or_all(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

/// Rows of a reward batch per thread below which one thread does it all.
pub const ROWS_PER_THREAD: usize = 4096;

/// Calls `f(first_row, part)` on contiguous parts of `out` (one slot per
/// row), on up to `threads` threads (0: every core) with at least
/// `min_rows` rows each; one part runs on the caller's thread and starts
/// nothing. The first error in row order is returned; a panicking part
/// gives `panicked()`.
pub fn split_rows<T: Send, E: Send>(
    out: &mut [T],
    threads: usize,
    min_rows: usize,
    panicked: impl Fn() -> E,
    f: impl Fn(usize, &mut [T]) -> Result<(), E> + Sync,
) -> Result<(), E> {
    let rows = out.len();
    let threads = threads_or_all(threads).clamp(1, rows.div_ceil(min_rows.max(1)).max(1));
    if threads == 1 {
        return f(0, out);
    }
    let chunk = rows.div_ceil(threads);
    let f = &f;
    let results: Vec<Result<(), E>> = std::thread::scope(|s| {
        let handles: Vec<_> = out
            .chunks_mut(chunk)
            .enumerate()
            .map(|(i, part)| s.spawn(move || f(i * chunk, part)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err(panicked())))
            .collect()
    });
    results.into_iter().collect()
}

impl Model<'_> {
    /// Rewards of `out.len()` rows (row-major `obs` `[rows, obs_dim]`, `act`
    /// `[rows, act_dim]`) on `threads` threads (0: every core), split by
    /// [`split_rows`] into parts of at least [`ROWS_PER_THREAD`] rows: the
    /// exact path ([`Model::reward_batch`], the bits of [`Model::reward`]
    /// for any thread count) or, when `fast`, [`Model::reward_batch_fast`].
    /// Inputs are checked before anything is written.
    ///
    /// ```
    /// let bytes = include_bytes!("../tests/data/golden.r4");
    /// let model = r4_infer::OwnedModel::from_bytes(bytes).unwrap();
    /// let m = model.model();
    /// let rows = 9000;
    /// let obs: Vec<f32> = (0..rows * m.obs_dim()).map(|i| (i % 7) as f32 * 0.1).collect();
    /// let act = vec![0.2f32; rows * m.act_dim()];
    /// let (mut one, mut four) = (vec![0.0; rows], vec![0.0; rows]);
    /// m.reward_rows(&obs, &act, &mut one, 1, false).unwrap();
    /// m.reward_rows(&obs, &act, &mut four, 4, false).unwrap();
    /// assert_eq!(one, four);
    /// assert!(m.reward_rows(&obs[1..], &act, &mut one, 2, false).is_err());
    /// ```
    pub fn reward_rows(
        &self,
        obs: &[f32],
        act: &[f32],
        out: &mut [f32],
        threads: usize,
        fast: bool,
    ) -> Result<(), InferError> {
        let rows = out.len();
        let (od, ad) = (self.obs_dim(), self.act_dim());
        for (what, expected, found) in [
            ("observation", rows * od, obs.len()),
            ("action", rows * ad, act.len()),
        ] {
            if expected != found {
                return Err(InferError::InputLength {
                    what,
                    expected,
                    found,
                });
            }
        }
        split_rows(
            out,
            threads,
            ROWS_PER_THREAD,
            || InferError::Malformed("worker panicked"),
            |r0, part| {
                let n = part.len();
                let (o, a) = (&obs[r0 * od..(r0 + n) * od], &act[r0 * ad..(r0 + n) * ad]);
                if fast {
                    self.reward_batch_fast(o, a, part)
                } else {
                    self.reward_batch(o, a, part)
                }
            },
        )
    }
}
