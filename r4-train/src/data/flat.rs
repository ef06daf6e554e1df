//! Flat step arrays cut into episodes, as RL tools save them: D4RL-style
//! NPZ (`observations`, `actions`, `terminals`, `timeouts`), Minari
//! (`terminations`, `truncations`, one more observation than actions per
//! episode), Stable-Baselines3 buffers (`dones`, `timeouts`, or
//! `episode_starts`, with an environment axis `[T, envs, d]`).
//!
//! A step with any end marker set closes its episode; a step with
//! `episode_starts` set opens a new one; steps after the last end form a
//! final (possibly unfinished) episode. With several environments each
//! column is its own stream, and episodes are numbered environment by
//! environment, in step order within each.

/// What a marker array says about a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Marker {
    /// The step is the last of its episode.
    End,
    /// The step is the first of an episode.
    Start,
}

/// Marker arrays by name.
pub(crate) const MARKERS: &[(Marker, &str)] = &[
    (Marker::End, "terminals"),
    (Marker::End, "timeouts"),
    (Marker::End, "terminations"),
    (Marker::End, "truncations"),
    (Marker::End, "dones"),
    (Marker::Start, "episode_starts"),
];

/// One episode: its environment, first step and length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Episode {
    pub env: usize,
    pub start: usize,
    pub len: usize,
}

/// The markers of `steps × envs` steps, combined.
pub(crate) struct Markers {
    steps: usize,
    envs: usize,
    end: Vec<bool>,
    start: Vec<bool>,
}

impl Markers {
    pub fn new(steps: usize, envs: usize) -> Self {
        Self {
            steps,
            envs,
            end: vec![false; steps * envs],
            start: vec![false; steps * envs],
        }
    }

    /// Adds one marker array (C order, `steps × envs`; nonzero is set).
    pub fn add(&mut self, kind: Marker, values: &[f64]) {
        let dst = match kind {
            Marker::End => &mut self.end,
            Marker::Start => &mut self.start,
        };
        for (d, &v) in dst.iter_mut().zip(values) {
            *d |= v != 0.0;
        }
    }

    /// The episodes, environment by environment.
    pub fn episodes(&self) -> Vec<Episode> {
        let mut out = Vec::new();
        for env in 0..self.envs {
            let mut start = 0;
            for t in 0..self.steps {
                let i = t * self.envs + env;
                if self.start[i] && t > start {
                    out.push(Episode {
                        env,
                        start,
                        len: t - start,
                    });
                    start = t;
                }
                if self.end[i] {
                    out.push(Episode {
                        env,
                        start,
                        len: t + 1 - start,
                    });
                    start = t + 1;
                }
            }
            if start < self.steps {
                out.push(Episode {
                    env,
                    start,
                    len: self.steps - start,
                });
            }
        }
        out
    }
}

/// Consecutive episodes of the given lengths over `steps` steps.
pub(crate) fn from_lengths(lens: &[usize], steps: usize) -> Result<Vec<Episode>, String> {
    let total: usize = lens.iter().sum();
    if total != steps {
        return Err(format!(
            "the lengths add up to {total} steps, but the arrays hold {steps}"
        ));
    }
    let mut start = 0;
    Ok(lens
        .iter()
        .map(|&len| {
            let e = Episode { env: 0, start, len };
            start += len;
            e
        })
        .collect())
}

/// Where each dataset step came from.
pub(crate) struct Layout {
    /// Row of the `steps × envs` step array (C order) of each dataset step.
    pub rows: Vec<usize>,
}

/// The source row of every step of `episodes`, in dataset order.
pub(crate) fn layout(episodes: &[Episode], _steps: usize, envs: usize) -> Layout {
    let mut rows = Vec::with_capacity(episodes.iter().map(|e| e.len).sum());
    for e in episodes {
        rows.extend((e.start..e.start + e.len).map(|t| t * envs + e.env));
    }
    Layout { rows }
}

/// The inverse of [`Layout::rows`]: the dataset row of each of `n` source
/// rows (`usize::MAX` for rows no episode holds).
pub(crate) fn dest_rows(rows: &[usize], n: usize) -> Vec<usize> {
    let mut out = vec![usize::MAX; n];
    for (d, &r) in rows.iter().enumerate() {
        out[r] = d;
    }
    out
}

/// Like [`dest_rows`] for observations with one extra final row per episode
/// (one environment, consecutive episodes): the extra rows are dropped.
pub(crate) fn dest_rows_with_final(episodes: &[Episode], obs_rows: usize) -> Vec<usize> {
    let mut out = vec![usize::MAX; obs_rows];
    let mut d = 0;
    for (j, e) in episodes.iter().enumerate() {
        for t in 0..e.len {
            out[e.start + j + t] = d;
            d += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(env: usize, start: usize, len: usize) -> Episode {
        Episode { env, start, len }
    }

    #[test]
    fn ends_starts_and_unfinished_tails() {
        let mut m = Markers::new(6, 1);
        m.add(Marker::End, &[0., 1., 0., 0., 1., 0.]);
        assert_eq!(m.episodes(), vec![ep(0, 0, 2), ep(0, 2, 3), ep(0, 5, 1)]);
        let mut m = Markers::new(5, 1);
        m.add(Marker::Start, &[1., 0., 1., 0., 0.]);
        assert_eq!(m.episodes(), vec![ep(0, 0, 2), ep(0, 2, 3)]);
        // A terminal and a timeout on different steps both end episodes.
        let mut m = Markers::new(4, 1);
        m.add(Marker::End, &[1., 0., 0., 0.]);
        m.add(Marker::End, &[0., 0., 1., 0.]);
        assert_eq!(m.episodes(), vec![ep(0, 0, 1), ep(0, 1, 2), ep(0, 3, 1)]);
    }

    #[test]
    fn environments_are_separate_streams() {
        // 3 steps × 2 envs, C order (t, e): env 0 ends at t=0, env 1 at t=1.
        let mut m = Markers::new(3, 2);
        m.add(Marker::End, &[1., 0., 0., 1., 0., 0.]);
        let eps = m.episodes();
        assert_eq!(
            eps,
            vec![ep(0, 0, 1), ep(0, 1, 2), ep(1, 0, 2), ep(1, 2, 1)]
        );
        let l = layout(&eps, 3, 2);
        assert_eq!(l.rows, vec![0, 2, 4, 1, 3, 5]);
        assert_eq!(dest_rows(&l.rows, 6), vec![0, 3, 1, 4, 2, 5]);
    }

    #[test]
    fn final_observations_are_dropped() {
        let eps = from_lengths(&[2, 1], 3).unwrap();
        // obs rows: e0 s0, e0 s1, e0 final, e1 s0, e1 final.
        assert_eq!(
            dest_rows_with_final(&eps, 5),
            vec![0, 1, usize::MAX, 2, usize::MAX]
        );
        assert!(from_lengths(&[2, 2], 3).is_err());
    }
}
