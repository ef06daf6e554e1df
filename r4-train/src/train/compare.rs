//! How a search compares its candidates' validation scores: the best
//! (output, λ), the runner-up it beat, and the paired advantage of one
//! candidate over another across splits.

use r4_infer::OutputActivation;

use super::validation::best_of;

/// The mean paired advantage of `a` over `b` across splits and its standard
/// error, or `None` with fewer than two splits.
///
/// ```
/// use r4_train::train::paired_margin;
/// assert_eq!(paired_margin(&[0.9], &[0.8]), None);
/// let (adv, se) = paired_margin(&[0.9, 0.8, 0.7], &[0.8, 0.8, 0.8]).unwrap();
/// assert!((adv - 0.0).abs() < 1e-12 && (se - 0.1 / 3f64.sqrt()).abs() < 1e-12);
/// ```
pub fn paired_margin(a: &[f64], b: &[f64]) -> Option<(f64, f64)> {
    let k = a.len().min(b.len());
    if k < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean = d.iter().sum::<f64>() / k as f64;
    let var = d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
    Some((mean, (var / k as f64).sqrt()))
}

/// One candidate output and its (λ, mean validation accuracy) over the grid.
pub(crate) type OutputScores = (Option<OutputActivation>, Vec<(f64, f64)>);

/// The best (output, λ) of `rows`: (row, λ, accuracy), the earlier output,
/// then the earlier λ, of equals; `None` when no row scored a candidate.
/// `r4 train`'s search and the experiments' `-joint` methods both choose
/// with it.
pub(crate) fn best_pair(rows: &[OutputScores]) -> Option<(usize, f64, f64)> {
    let mut best: Option<(usize, f64, f64)> = None;
    for (row, (_, scores)) in rows.iter().enumerate() {
        if let Some((l2, acc)) = best_of(scores)
            && best.is_none_or(|(_, _, b)| acc > b)
        {
            best = Some((row, l2, acc));
        }
    }
    best
}

/// The best candidate of `rows` other than the chosen (`row`, `l2`):
/// (row, λ, mean accuracy), the earlier of equals, never an unscored (NaN)
/// one; `None` with one candidate. The chosen one's lead over it is how decisive the search was.
pub(crate) fn runner_up(rows: &[OutputScores], row: usize, l2: f64) -> Option<(usize, f64, f64)> {
    let mut next: Option<(usize, f64, f64)> = None;
    for (r, (_, scores)) in rows.iter().enumerate() {
        for &(x, acc) in scores {
            if (r, x) != (row, l2) && !acc.is_nan() && next.is_none_or(|(_, _, b)| acc > b) {
                next = Some((r, x, acc));
            }
        }
    }
    next
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_runner_up_is_the_best_of_the_others_the_earlier_of_equals() {
        let rows: Vec<OutputScores> = vec![
            (
                Some(OutputActivation::Linear),
                vec![(0.01, 0.9), (0.1, 0.95)],
            ),
            (
                Some(OutputActivation::Softplus),
                vec![(0.01, 0.9), (0.1, 0.8)],
            ),
        ];
        assert_eq!(best_pair(&rows), Some((0, 0.1, 0.95)));
        assert_eq!(runner_up(&rows, 0, 0.1), Some((0, 0.01, 0.9)));
        assert_eq!(runner_up(&rows, 0, 0.01), Some((0, 0.1, 0.95)));
        let one: Vec<OutputScores> = vec![(None, vec![(0.01, 0.9)])];
        assert_eq!(runner_up(&one, 0, 0.01), None);
    }
}
