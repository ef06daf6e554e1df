//! The ratings as the journal's records make them: each rater's current
//! rating of each trajectory, undo, and one combined rating per trajectory.
//!
//! A rater's current rating of a trajectory is their latest rating of it
//! that has not been undone; undo takes back the rater's latest rating that
//! still stands (the one before it, if any, stands again). With several
//! raters the combined rating is the lower median of their current ratings.
//!
//! ```
//! use r4_train::studio::journal::Record;
//! use r4_train::studio::ratings::Ratings;
//! let mut r = Ratings::new(10, 3);
//! r.apply(&Record::rate(0, 4, 2, "ann", 0)).unwrap();
//! r.apply(&Record::rate(1, 4, 0, "bob", 0)).unwrap();
//! r.apply(&Record::rate(2, 4, 1, "cy", 0)).unwrap();
//! assert_eq!(r.combined(4), Some(1));
//! assert_eq!(r.last_standing("cy"), Some(2));
//! ```

use std::collections::BTreeMap;

use super::journal::{Op, Record};

/// One rating as it stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Given {
    /// Class.
    pub rating: u32,
    /// The journal record that gave it.
    pub seq: u64,
    /// When, in milliseconds since the Unix epoch.
    pub time_ms: u64,
}

/// Why a record cannot be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// The trajectory index is past the data.
    #[error("trajectory {traj} does not exist (the data holds {n})")]
    NoTrajectory {
        /// The index given.
        traj: usize,
        /// Trajectories in the data.
        n: usize,
    },
    /// The rating is not a class.
    #[error("rating {rating} is not a class (classes are 0..{classes})")]
    NoClass {
        /// The rating given.
        rating: u32,
        /// Classes of the project.
        classes: u32,
    },
    /// An undo names a record that is not a rating.
    #[error("record {0} is not a rating")]
    NotARating(u64),
    /// An undo names a rating already undone.
    #[error("record {0} was already undone")]
    AlreadyUndone(u64),
    /// An undo names another rater's rating.
    #[error("record {0} is another rater's")]
    OtherRater(u64),
}

/// The longest gap between two ratings of one rater that still counts as
/// rating time (5 minutes); longer ones are breaks.
pub const BREAK_MS: u64 = 5 * 60 * 1000;

/// One rater's pace ([`Ratings::pace`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Pace {
    /// The rater.
    pub rater: String,
    /// Rating records they made (undone ones included: each took time).
    pub ratings: usize,
    /// Median seconds between two consecutive ratings, breaks left out.
    pub median_seconds: Option<f64>,
    /// Ratings per minute of rating time.
    pub per_minute: Option<f64>,
}

/// Every rating record, and what stands.
#[derive(Debug, Clone)]
pub struct Ratings {
    n: usize,
    classes: u32,
    /// Rating records: (seq, traj, rater, rating, time, undone).
    log: Vec<Entry>,
    by_seq: BTreeMap<u64, usize>,
    /// Indices into `log` of each trajectory's rating records, in log order
    /// (so one trajectory's ratings cost its own records, not the journal).
    by_traj: Vec<Vec<usize>>,
    raters: Vec<String>,
    /// (record number, trajectory) of every record applied, in order: what
    /// changed after a given record ([`Ratings::changed_after`]).
    events: Vec<(u64, usize)>,
}

#[derive(Debug, Clone)]
struct Entry {
    seq: u64,
    traj: usize,
    rater: usize,
    rating: u32,
    time_ms: u64,
    undone: bool,
}

impl Ratings {
    /// No ratings yet, for `n` trajectories and `classes` classes.
    pub fn new(n: usize, classes: u32) -> Self {
        Self {
            n,
            classes,
            log: Vec::new(),
            by_seq: BTreeMap::new(),
            by_traj: vec![Vec::new(); n],
            raters: Vec::new(),
            events: Vec::new(),
        }
    }

    /// Makes room for `n` trajectories (more arrived in a live studio);
    /// never fewer than there are.
    pub fn grow(&mut self, n: usize) {
        if n > self.n {
            self.n = n;
            self.by_traj.resize(n, Vec::new());
        }
    }

    /// The trajectories whose ratings changed in records numbered `cursor`
    /// or later (rated, or a rating undone), each once, in the order of
    /// their latest change; and the cursor to ask with next (one past the
    /// latest record, or `cursor` when there is none after it). Records are
    /// numbered from 0, so cursor 0 asks for everything.
    ///
    /// ```
    /// use r4_train::studio::journal::Record;
    /// use r4_train::studio::ratings::Ratings;
    /// let mut r = Ratings::new(3, 3);
    /// r.apply(&Record::rate(0, 0, 2, "ann", 0)).unwrap();
    /// r.apply(&Record::rate(1, 1, 0, "ann", 0)).unwrap();
    /// r.apply(&Record::undo(2, 0, "ann", 0)).unwrap();
    /// assert_eq!(r.changed_since(0), (vec![1, 0], 3));
    /// assert_eq!(r.changed_since(2), (vec![0], 3));
    /// assert_eq!(r.changed_since(3), (vec![], 3));
    /// ```
    pub fn changed_since(&self, cursor: u64) -> (Vec<usize>, u64) {
        let start = self.events.partition_point(|&(s, _)| s < cursor);
        let mut seen = vec![false; self.n];
        let mut out = Vec::new();
        for &(_, t) in self.events[start..].iter().rev() {
            if !seen[t] {
                seen[t] = true;
                out.push(t);
            }
        }
        out.reverse();
        let next = self.events.last().map_or(cursor, |e| (e.0 + 1).max(cursor));
        (out, next)
    }

    /// Each rater's pace: (name, ratings given, median seconds between
    /// consecutive ratings, ratings per minute of rating time). Gaps longer
    /// than [`BREAK_MS`] are breaks: they count in neither figure.
    ///
    /// ```
    /// use r4_train::studio::journal::Record;
    /// use r4_train::studio::ratings::Ratings;
    /// let mut r = Ratings::new(4, 3);
    /// for (k, ms) in [0u64, 2_000, 6_000, 3_600_000].into_iter().enumerate() {
    ///     r.apply(&Record::rate(k as u64 + 1, k, 1, "ann", ms)).unwrap();
    /// }
    /// let p = &r.pace()[0];
    /// assert_eq!((p.rater.as_str(), p.ratings), ("ann", 4));
    /// assert_eq!(p.median_seconds, Some(3.0));
    /// // Two gaps of rating time (2 s and 4 s): 2 ratings in 6 s.
    /// assert_eq!(p.per_minute, Some(20.0));
    /// ```
    pub fn pace(&self) -> Vec<Pace> {
        (0..self.raters.len())
            .map(|id| {
                let mut times: Vec<u64> = self
                    .log
                    .iter()
                    .filter(|e| e.rater == id)
                    .map(|e| e.time_ms)
                    .collect();
                times.sort_unstable();
                let mut gaps: Vec<u64> = times
                    .windows(2)
                    .map(|w| w[1] - w[0])
                    .filter(|&g| g <= BREAK_MS)
                    .collect();
                gaps.sort_unstable();
                let median_seconds = (!gaps.is_empty()).then(|| {
                    let m = gaps.len() / 2;
                    let ms = if gaps.len() % 2 == 1 {
                        gaps[m] as f64
                    } else {
                        (gaps[m - 1] + gaps[m]) as f64 / 2.0
                    };
                    ms / 1000.0
                });
                let busy: u64 = gaps.iter().sum();
                let per_minute = (busy > 0).then(|| gaps.len() as f64 * 60_000.0 / busy as f64);
                Pace {
                    rater: self.raters[id].clone(),
                    ratings: times.len(),
                    median_seconds,
                    per_minute,
                }
            })
            .collect()
    }

    fn rater_id(&mut self, name: &str) -> usize {
        match self.raters.iter().position(|r| r == name) {
            Some(k) => k,
            None => {
                self.raters.push(name.to_string());
                self.raters.len() - 1
            }
        }
    }

    /// Checks that `rec` can be applied, without applying it.
    pub fn check(&self, rec: &Record) -> Result<(), RecordError> {
        match rec.op {
            Op::Rate { traj, rating } => {
                if traj >= self.n {
                    return Err(RecordError::NoTrajectory { traj, n: self.n });
                }
                if rating >= self.classes {
                    return Err(RecordError::NoClass {
                        rating,
                        classes: self.classes,
                    });
                }
            }
            Op::Undo { undoes } => {
                let Some(&k) = self.by_seq.get(&undoes) else {
                    return Err(RecordError::NotARating(undoes));
                };
                let e = &self.log[k];
                if e.undone {
                    return Err(RecordError::AlreadyUndone(undoes));
                }
                if self.raters[e.rater] != rec.rater {
                    return Err(RecordError::OtherRater(undoes));
                }
            }
        }
        Ok(())
    }

    /// Applies one journal record (checked first).
    pub fn apply(&mut self, rec: &Record) -> Result<(), RecordError> {
        self.check(rec)?;
        match rec.op {
            Op::Rate { traj, rating } => {
                let rater = self.rater_id(&rec.rater);
                self.by_seq.insert(rec.seq, self.log.len());
                self.by_traj[traj].push(self.log.len());
                self.log.push(Entry {
                    seq: rec.seq,
                    traj,
                    rater,
                    rating,
                    time_ms: rec.time_ms,
                    undone: false,
                });
            }
            Op::Undo { undoes } => {
                let k = self.by_seq[&undoes];
                self.log[k].undone = true;
            }
        }
        let traj = match rec.op {
            Op::Rate { traj, .. } => traj,
            Op::Undo { undoes } => self.log[self.by_seq[&undoes]].traj,
        };
        self.events.push((rec.seq, traj));
        Ok(())
    }

    /// The record number of `rater`'s latest rating that still stands.
    pub fn last_standing(&self, rater: &str) -> Option<u64> {
        let id = self.raters.iter().position(|r| r == rater)?;
        self.log
            .iter()
            .rev()
            .find(|e| e.rater == id && !e.undone)
            .map(|e| e.seq)
    }

    /// The trajectory and class of rating record `seq`.
    pub fn record(&self, seq: u64) -> Option<(usize, u32)> {
        self.by_seq
            .get(&seq)
            .map(|&k| (self.log[k].traj, self.log[k].rating))
    }

    /// Every rater's current rating of each trajectory: `[traj][rater]`.
    pub fn current(&self) -> Vec<Vec<Option<Given>>> {
        let mut cur = vec![vec![None; self.raters.len()]; self.n];
        for e in self.log.iter().filter(|e| !e.undone) {
            cur[e.traj][e.rater] = Some(Given {
                rating: e.rating,
                seq: e.seq,
                time_ms: e.time_ms,
            });
        }
        cur
    }

    /// The current ratings of trajectory `traj`, by rater name.
    pub fn of(&self, traj: usize) -> Vec<(String, Given)> {
        let mut by: Vec<Option<Given>> = vec![None; self.raters.len()];
        let records = self.by_traj.get(traj).map_or(&[][..], Vec::as_slice);
        for e in records.iter().map(|&k| &self.log[k]).filter(|e| !e.undone) {
            by[e.rater] = Some(Given {
                rating: e.rating,
                seq: e.seq,
                time_ms: e.time_ms,
            });
        }
        by.into_iter()
            .enumerate()
            .filter_map(|(k, g)| g.map(|g| (self.raters[k].clone(), g)))
            .collect()
    }

    /// The combined rating of `traj`: the lower median of the raters'
    /// current ratings, `None` when nobody rated it.
    pub fn combined(&self, traj: usize) -> Option<u32> {
        lower_median(self.of(traj).into_iter().map(|(_, g)| g.rating).collect())
    }

    /// The combined rating of every trajectory.
    pub fn combined_all(&self) -> Vec<Option<u32>> {
        self.current()
            .into_iter()
            .map(|row| lower_median(row.into_iter().flatten().map(|g| g.rating).collect()))
            .collect()
    }

    /// Whether `rater` has a current rating of `traj`.
    pub fn rated_by(&self, traj: usize, rater: &str) -> bool {
        self.of(traj).iter().any(|(r, _)| r == rater)
    }

    /// The set of trajectories `rater` has rated (current ratings).
    pub fn rated_set(&self, rater: &str) -> Vec<bool> {
        let Some(id) = self.raters.iter().position(|r| r == rater) else {
            return vec![false; self.n];
        };
        self.current().iter().map(|row| row[id].is_some()).collect()
    }

    /// Rater names, in order of first rating.
    pub fn raters(&self) -> &[String] {
        &self.raters
    }

    /// Number of trajectories.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the data holds no trajectories.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Classes.
    pub fn classes(&self) -> u32 {
        self.classes
    }

    /// Trajectories per combined class, and how many are rated.
    pub fn counts(&self) -> (Vec<usize>, usize) {
        let mut c = vec![0usize; self.classes as usize];
        let mut rated = 0;
        for r in self.combined_all().into_iter().flatten() {
            c[r as usize] += 1;
            rated += 1;
        }
        (c, rated)
    }

    /// Every rating that stands, in journal order: (traj, rater, given).
    pub fn standing(&self) -> Vec<(usize, &str, Given)> {
        let cur = self.current();
        let mut out = Vec::new();
        for (t, row) in cur.iter().enumerate() {
            for (k, g) in row.iter().enumerate() {
                if let Some(g) = g {
                    out.push((t, self.raters[k].as_str(), *g));
                }
            }
        }
        out.sort_by_key(|x| x.2.seq);
        out
    }

    /// How many of `rater`'s ratings stand (one per trajectory they rated,
    /// undone ones left out), without building [`Ratings::standing`].
    pub fn standing_count(&self, rater: &str) -> usize {
        let Some(id) = self.raters.iter().position(|r| r == rater) else {
            return 0;
        };
        let mut seen = vec![false; self.n];
        for e in self.log.iter().filter(|e| e.rater == id && !e.undone) {
            seen[e.traj] = true;
        }
        seen.iter().filter(|&&x| x).count()
    }
}

fn lower_median(mut v: Vec<u32>) -> Option<u32> {
    v.sort_unstable();
    (!v.is_empty()).then(|| v[(v.len() - 1) / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undo_restores_the_earlier_rating() {
        let mut r = Ratings::new(5, 3);
        r.apply(&Record::rate(0, 1, 0, "a", 0)).unwrap();
        r.apply(&Record::rate(1, 1, 2, "a", 0)).unwrap();
        assert_eq!(r.combined(1), Some(2));
        r.apply(&Record::undo(2, 1, "a", 0)).unwrap();
        assert_eq!(r.combined(1), Some(0));
        assert_eq!(r.last_standing("a"), Some(0));
        r.apply(&Record::undo(3, 0, "a", 0)).unwrap();
        assert_eq!(r.combined(1), None);
        assert_eq!(r.last_standing("a"), None);
        assert!(r.apply(&Record::undo(4, 0, "a", 0)).is_err());
    }

    #[test]
    fn one_trajectorys_ratings_agree_with_the_full_table() {
        // A long mixed journal: three raters, re-ratings and undos of the
        // latest standing rating, over 7 trajectories.
        let mut r = Ratings::new(7, 4);
        let names = ["ann", "bob", "cy"];
        let mut state = 12345u64;
        for seq in 0..400u64 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = (state >> 33) as usize;
            let who = names[x % 3];
            let rec = match r.last_standing(who) {
                Some(last) if x % 5 == 0 => Record::undo(seq, last, who, seq),
                _ => Record::rate(seq, (x / 3) % 7, ((x / 21) % 4) as u32, who, seq),
            };
            r.apply(&rec).unwrap();
        }
        let table = r.current();
        for (t, row) in table.iter().enumerate() {
            let want: Vec<(String, Given)> = row
                .iter()
                .enumerate()
                .filter_map(|(k, g)| g.map(|g| (r.raters()[k].clone(), g)))
                .collect();
            assert_eq!(r.of(t), want, "trajectory {t}");
            let all: Vec<u32> = want.iter().map(|(_, g)| g.rating).collect();
            assert_eq!(r.combined(t), lower_median(all));
        }
        assert_eq!(r.of(99), Vec::new());
    }

    #[test]
    fn bad_records_are_refused() {
        let mut r = Ratings::new(5, 3);
        assert!(r.apply(&Record::rate(0, 5, 0, "a", 0)).is_err());
        assert!(r.apply(&Record::rate(0, 0, 3, "a", 0)).is_err());
        r.apply(&Record::rate(0, 0, 1, "a", 0)).unwrap();
        assert!(r.apply(&Record::undo(1, 0, "b", 0)).is_err());
    }

    #[test]
    fn counts_use_the_combined_rating() {
        let mut r = Ratings::new(3, 2);
        r.apply(&Record::rate(0, 0, 1, "a", 0)).unwrap();
        r.apply(&Record::rate(1, 0, 0, "b", 0)).unwrap();
        r.apply(&Record::rate(2, 2, 1, "b", 0)).unwrap();
        assert_eq!(r.counts(), (vec![1, 1], 2));
        assert!(r.rated_by(2, "b") && !r.rated_by(2, "a"));
    }
}
