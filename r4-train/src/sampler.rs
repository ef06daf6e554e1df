//! Class-stratified sampling of training groups.
//!
//! A group holds `per_class` trajectories of every class, in class order, so
//! its target ranks are known: with `m = per_class`, the trajectories of class
//! `k` occupy ranks `k m .. k m + m - 1` and each gets the mid-rank
//! `k m + (m - 1) / 2`. Trajectories are drawn uniformly from their class with
//! replacement, so small classes are reused.

use rand::{Rng, RngExt};

/// Trajectory indices per class.
#[derive(Debug, Clone)]
pub struct Sampler {
    by_class: Vec<Vec<usize>>,
    per_class: usize,
}

impl Sampler {
    /// A sampler over `ratings` (trajectory `i` has class `ratings[i]`); every
    /// class in `0..num_classes` must be non-empty (datasets guarantee it).
    pub fn new(ratings: &[u32], num_classes: usize, per_class: usize) -> Self {
        let mut by_class = vec![Vec::new(); num_classes];
        for (i, &r) in ratings.iter().enumerate() {
            by_class[r as usize].push(i);
        }
        Self {
            by_class,
            per_class: per_class.max(1),
        }
    }

    /// Trajectories in one group.
    pub fn group_size(&self) -> usize {
        self.by_class.len() * self.per_class
    }

    /// Target rank of each position of a group.
    pub fn targets(&self) -> Vec<f64> {
        let m = self.per_class;
        (0..self.by_class.len())
            .flat_map(|k| std::iter::repeat_n((k * m) as f64 + (m as f64 - 1.0) / 2.0, m))
            .collect()
    }

    /// Fills `out` with `groups` groups, group after group.
    pub fn sample(&self, rng: &mut impl Rng, groups: usize, out: &mut Vec<usize>) {
        out.clear();
        for _ in 0..groups {
            for members in &self.by_class {
                for _ in 0..self.per_class {
                    out.push(members[rng.random_range(0..members.len())]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn groups_hold_every_class_in_order() {
        let ratings = [0u32, 1, 1, 2, 0, 2, 2, 1];
        let s = Sampler::new(&ratings, 3, 2);
        assert_eq!(s.group_size(), 6);
        assert_eq!(s.targets(), vec![0.5, 0.5, 2.5, 2.5, 4.5, 4.5]);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut out = Vec::new();
        s.sample(&mut rng, 50, &mut out);
        assert_eq!(out.len(), 300);
        for g in out.chunks(6) {
            for (pos, &t) in g.iter().enumerate() {
                assert_eq!(ratings[t] as usize, pos / 2);
            }
        }
        // Every member of a class is eventually drawn.
        for i in 0..ratings.len() {
            assert!(out.contains(&i));
        }
    }
}
