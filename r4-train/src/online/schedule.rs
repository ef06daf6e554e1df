//! When to ask for labels and how many.

use super::OnlineError;
use crate::train::check;

/// When to ask for labels and how many: at step 0, then after each gap of
/// `gaps` (the last repeats), `per_round` at a time, `budget` in all.
///
/// ```
/// use r4_train::online::FeedbackSchedule;
/// let mut s = FeedbackSchedule::new(vec![2, 5], 3, 8).unwrap();
/// let asked: Vec<usize> = (0..20).map(|t| s.due(t)).collect();
/// // Rounds at steps 0, 2, 7 (then 12, ...), until 8 labels.
/// assert_eq!(&asked[..8], &[3, 0, 3, 0, 0, 0, 0, 2]);
/// assert_eq!(s.used(), 8);
/// assert_eq!(s.due(100), 0);
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FeedbackSchedule {
    gaps: Vec<usize>,
    per_round: usize,
    budget: usize,
    next_at: usize,
    round: usize,
    used: usize,
}

impl FeedbackSchedule {
    /// A schedule; every gap and `per_round` must be positive.
    pub fn new(gaps: Vec<usize>, per_round: usize, budget: usize) -> Result<Self, OnlineError> {
        check(
            !gaps.is_empty() && !gaps.contains(&0),
            "gaps",
            gaps.iter().copied().min().unwrap_or(0) as f64,
            "a non-empty list of positive step counts",
        )?;
        check(per_round >= 1, "per_round", per_round as f64, "at least 1")?;
        Ok(Self {
            gaps,
            per_round,
            budget,
            next_at: 0,
            round: 0,
            used: 0,
        })
    }

    /// Labels to ask for at `step` (0 when no round is due or the budget is
    /// spent). Steps must not decrease; a round missed by skipping steps is
    /// asked at the next call.
    pub fn due(&mut self, step: usize) -> usize {
        if self.used >= self.budget || step < self.next_at {
            return 0;
        }
        let n = self.per_round.min(self.budget - self.used);
        self.used += n;
        let gap = self.gaps[self.round.min(self.gaps.len() - 1)];
        self.round += 1;
        self.next_at = step + gap;
        n
    }

    /// Labels handed out so far.
    pub fn used(&self) -> usize {
        self.used
    }

    /// Labels left in the budget.
    pub fn remaining(&self) -> usize {
        self.budget - self.used
    }
}
