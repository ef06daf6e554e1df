//! Which trajectories a member trains on: class-stratified held-out splits
//! and bootstrap resamples.

use rand::seq::SliceRandom;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::data::Dataset;

/// Indices of the trajectories of each class, in order.
fn by_class(ds: &Dataset) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); ds.num_classes];
    for (i, &r) in ds.ratings.iter().enumerate() {
        out[r as usize].push(i);
    }
    out
}

/// A class-stratified split: `frac` of each class (at least one trajectory
/// stays in training) goes to the held-out set. Returns (train, held out),
/// each sorted.
///
/// ```
/// let (ds, _) = r4_train::sim::arm::generate(40, 4, 0);
/// let (train, val) = r4_train::train::stratified_split(&ds, 0.2, 1);
/// assert_eq!((train.len(), val.len()), (32, 8));
/// ```
pub fn stratified_split(ds: &Dataset, frac: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5b17_u64);
    let (mut train, mut val) = (Vec::new(), Vec::new());
    for mut members in by_class(ds) {
        members.shuffle(&mut rng);
        let n_val =
            ((members.len() as f64 * frac).round() as usize).min(members.len().saturating_sub(1));
        val.extend_from_slice(&members[..n_val]);
        train.extend_from_slice(&members[n_val..]);
    }
    train.sort_unstable();
    val.sort_unstable();
    (train, val)
}

/// Class-stratified bootstrap: each class resampled to its own size; sorted.
pub fn bootstrap(ds: &Dataset, rng: &mut impl Rng) -> Vec<usize> {
    let mut out = Vec::with_capacity(ds.len());
    for members in by_class(ds) {
        for _ in 0..members.len() {
            out.push(members[rng.random_range(0..members.len())]);
        }
    }
    out.sort_unstable();
    out
}
