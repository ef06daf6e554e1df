//! Which trajectory to show a rater next.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::Studio;

/// How the next trajectory is chosen among those the rater has not rated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// The next index after the current one.
    #[default]
    Order,
    /// A fixed random order (seeded, the same after a restart).
    Random,
    /// The most informative under the latest model: the largest ensemble
    /// disagreement (spread of the members' returns, relative to the spread
    /// of returns over the data), or for a single-member model the predicted
    /// return nearest a class boundary (midpoints between the mean predicted
    /// returns of adjacent rated classes). Random before any model exists.
    Informative,
    /// A live studio's queue: what nobody has rated before what others
    /// have, then the highest query priority the job gave, then the
    /// earliest to arrive; trajectories without a priority come last, in
    /// order.
    Queue,
}

impl Studio {
    /// The next trajectory for `rater` after `after` (`None`: from the
    /// start), and why it was chosen; `None` when the rater has rated all.
    pub fn next_for(
        &self,
        strategy: Strategy,
        rater: &str,
        after: Option<usize>,
        skip: &[usize],
    ) -> Option<(usize, &'static str)> {
        let rated = self.lock().ratings.rated_set(rater);
        let n = rated.len();
        let open = |i: usize| !rated[i] && !skip.contains(&i);
        let order = |start: usize| (0..n).map(move |k| (start + k) % n);
        match strategy {
            Strategy::Order => {
                let start = after.map_or(0, |a| a + 1);
                order(start).find(|&i| open(i)).map(|i| (i, "in order"))
            }
            Strategy::Random => self.random_pick(&rated, skip),
            Strategy::Queue => {
                let nobody: Vec<bool> = {
                    let b = self.lock();
                    (0..n).map(|i| b.ratings.combined(i).is_none()).collect()
                };
                let pool = self.pool();
                let key = |i: usize| {
                    let p = pool.priority.get(i).copied().flatten();
                    (nobody[i], p.is_some(), p.unwrap_or(0.0))
                };
                (0..n)
                    .filter(|&i| open(i))
                    .max_by(|&a, &b| {
                        let (x, y) = (key(a), key(b));
                        x.0.cmp(&y.0)
                            .then(x.1.cmp(&y.1))
                            .then(x.2.total_cmp(&y.2))
                            .then(b.cmp(&a))
                    })
                    .map(|i| (i, "queue"))
            }
            Strategy::Informative => match self.jobs.scores() {
                // Trajectories that arrived after the model have no score:
                // they come after every scored one.
                Some((scores, why)) => (0..n)
                    .filter(|&i| open(i))
                    .max_by(|&a, &b| {
                        let s = |i: usize| scores.get(i).copied().unwrap_or(f64::NEG_INFINITY);
                        s(a).total_cmp(&s(b)).then(b.cmp(&a))
                    })
                    .map(|i| (i, why)),
                None => self
                    .random_pick(&rated, skip)
                    .map(|(i, _)| (i, "random (no model trained yet)")),
            },
        }
    }

    fn random_pick(&self, rated: &[bool], skip: &[usize]) -> Option<(usize, &'static str)> {
        let mut perm: Vec<usize> = (0..rated.len()).collect();
        perm.shuffle(&mut ChaCha8Rng::seed_from_u64(self.cfg.seed ^ 0x0057_ad10));
        perm.into_iter()
            .find(|&i| !rated[i] && !skip.contains(&i))
            .map(|i| (i, "random"))
    }
}
