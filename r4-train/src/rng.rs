//! Seeded shuffling shared by the splits, the noise model and query draws.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Fisher–Yates, last element first.
pub(crate) fn shuffle<T>(v: &mut [T], rng: &mut ChaCha8Rng) {
    for i in (1..v.len()).rev() {
        v.swap(i, rng.random_range(0..=i));
    }
}
