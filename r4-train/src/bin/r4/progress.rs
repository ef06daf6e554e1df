//! Training progress on stderr: one bar per ensemble member on a terminal
//! (indicatif's MultiProgress), plain lines about every 5% otherwise (a log
//! file, CI, a pipe), nothing with `--quiet`. A λ search, whose trainings
//! run side by side, shows one count of all their steps ([`StepCount`]).

use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Where progress goes.
pub enum Progress {
    /// Nothing is shown.
    Quiet,
    /// One bar per member.
    Bars {
        _multi: MultiProgress,
        bars: Vec<ProgressBar>,
    },
    /// Plain lines: `r4: training 35% (2100/6000 steps; member 2/4), 12 s elapsed, ETA 22 s`.
    Lines(Mutex<Lines>),
}

/// State of the plain-line reporter.
pub struct Lines {
    label: String,
    start: Instant,
    done: Vec<usize>,
    steps: usize,
    next_pct: u64,
    last_msg: String,
}

fn secs(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.0} s")
    } else if s < 3600.0 {
        format!("{}m{:02.0}s", (s / 60.0).floor(), s % 60.0)
    } else {
        format!("{}h{:02.0}m", (s / 3600.0).floor(), (s % 3600.0) / 60.0)
    }
}

impl Progress {
    /// A reporter for `members` members of `steps` steps each: bars when
    /// stderr is a terminal, lines when it is not.
    pub fn new(members: usize, steps: usize, quiet: bool) -> Self {
        Self::with_terminal(
            "training",
            members,
            steps,
            quiet,
            std::io::stderr().is_terminal(),
        )
    }

    fn with_terminal(
        label: &str,
        members: usize,
        steps: usize,
        quiet: bool,
        terminal: bool,
    ) -> Self {
        if quiet || members == 0 || steps == 0 {
            return Self::Quiet;
        }
        if !terminal {
            return Self::Lines(Mutex::new(Lines {
                label: label.to_string(),
                start: Instant::now(),
                done: vec![0; members],
                steps,
                next_pct: 5,
                last_msg: String::new(),
            }));
        }
        let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "{prefix} {elapsed_precise} [{bar:30}] {pos}/{len} steps, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        let bars = (0..members)
            .map(|m| {
                let b = multi.add(ProgressBar::new(steps as u64));
                b.set_style(style.clone());
                b.set_prefix(if members > 1 {
                    format!("member {}/{members}", m + 1)
                } else if label == "training" {
                    String::new()
                } else {
                    label.to_string()
                });
                b
            })
            .collect();
        Self::Bars {
            _multi: multi,
            bars,
        }
    }

    /// Member `member` has taken `step` steps; `msg` is non-empty at
    /// evaluations. Returns a line to print, if any (only for `Lines`, so
    /// that tests can read it; [`Self::report`] prints it).
    fn line(&self, member: usize, step: usize, msg: &str) -> Option<String> {
        match self {
            Self::Quiet => None,
            Self::Bars { bars, .. } => {
                if let Some(b) = bars.get(member) {
                    b.set_position(step as u64);
                    if !msg.is_empty() {
                        b.set_message(msg.to_string());
                    }
                }
                None
            }
            Self::Lines(state) => {
                let mut s = state.lock().unwrap_or_else(|p| p.into_inner());
                if let Some(d) = s.done.get_mut(member) {
                    *d = step;
                }
                if !msg.is_empty() {
                    s.last_msg = msg.to_string();
                }
                let members = s.done.len();
                let total = (s.steps * members) as u64;
                let done: u64 = s.done.iter().map(|&d| d as u64).sum();
                let pct = done * 100 / total.max(1);
                if pct < s.next_pct {
                    return None;
                }
                s.next_pct = (pct / 5 + 1) * 5;
                let elapsed = s.start.elapsed().as_secs_f64();
                let eta = elapsed * (total - done.min(total)) as f64 / done.max(1) as f64;
                let running = s.done.iter().filter(|&&d| d > 0 && d < s.steps).count();
                let finished = s.done.iter().filter(|&&d| d >= s.steps).count();
                let members_txt = if members > 1 {
                    format!("; members: {finished} done, {running} running, of {members}")
                } else {
                    String::new()
                };
                let msg_txt = if s.last_msg.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", s.last_msg)
                };
                Some(format!(
                    "r4: {} {pct:>3}% ({done}/{total} steps{members_txt}), {} elapsed, ETA {}{msg_txt}",
                    s.label,
                    secs(elapsed),
                    secs(eta)
                ))
            }
        }
    }

    /// Reports one step of one member.
    pub fn report(&self, member: usize, step: usize, msg: &str) {
        if let Some(l) = self.line(member, step, msg) {
            eprintln!("{l}");
        }
    }

    /// Clears the bars.
    pub fn finish(&self) {
        if let Self::Bars { bars, .. } = self {
            for b in bars {
                b.finish_and_clear();
            }
        }
    }
}

/// One count of the steps of several trainings that run side by side, as a
/// λ search's do: the training callback does not say which training a step
/// belongs to, so every call is one step of the whole.
pub struct StepCount {
    progress: Progress,
    done: AtomicUsize,
    total: usize,
}

impl StepCount {
    /// A count of `total` steps shown as `label` (`r4: choosing λ 35% (..)`).
    pub fn new(label: &str, total: usize, quiet: bool) -> Self {
        Self::with_terminal(label, total, quiet, std::io::stderr().is_terminal())
    }

    fn with_terminal(label: &str, total: usize, quiet: bool, terminal: bool) -> Self {
        Self {
            progress: Progress::with_terminal(label, 1, total, quiet, terminal),
            done: AtomicUsize::new(0),
            total,
        }
    }

    /// One more step; the line to print, if any (for tests; [`Self::step`]
    /// prints it).
    fn line(&self) -> Option<String> {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        self.progress.line(0, d.min(self.total), "")
    }

    /// Reports one step of any of the trainings (their messages, such as a
    /// loss, are not shown: they would mix trainings).
    pub fn step(&self) {
        if let Some(l) = self.line() {
            eprintln!("{l}");
        }
    }

    /// Prints `line` on stderr, above the bar when there is one.
    pub fn note(&self, line: &str) {
        match &self.progress {
            Progress::Bars { _multi, .. } => {
                if _multi.println(line).is_err() {
                    eprintln!("{line}");
                }
            }
            _ => eprintln!("{line}"),
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.progress.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_lines_every_five_percent_with_eta() {
        let p = Progress::with_terminal("training", 2, 100, false, false);
        let mut lines = Vec::new();
        for s in 1..=100 {
            for m in 0..2 {
                lines.extend(p.line(m, s, if s == 50 { "val 0.9" } else { "" }));
            }
        }
        assert_eq!(lines.len(), 20, "{lines:#?}");
        assert!(lines[0].contains("  5% (10/200 steps; members: 0 done, 2 running, of 2)"));
        assert!(lines[0].contains("elapsed, ETA"));
        assert!(lines[19].contains("100% (200/200 steps; members: 2 done, 0 running"));
        assert!(lines[19].contains("[val 0.9]"));
        assert!(
            lines
                .iter()
                .all(|l| !l.contains('\r') && !l.contains('\x1b'))
        );
        assert!(
            Progress::with_terminal("training", 2, 100, true, false)
                .line(0, 50, "")
                .is_none()
        );
    }

    #[test]
    fn a_search_counts_the_steps_of_all_its_trainings() {
        let c = StepCount::with_terminal("choosing λ", 40, false, false);
        let lines: Vec<String> = (0..40).filter_map(|_| c.line()).collect();
        assert_eq!(lines.len(), 20, "{lines:#?}");
        assert!(
            lines[0].starts_with("r4: choosing λ   5% (2/40 steps)"),
            "{}",
            lines[0]
        );
        assert!(lines[19].starts_with("r4: choosing λ 100% (40/40 steps)"));
        // More steps than announced never read past 100%.
        assert!(c.line().is_none());
        assert!(
            StepCount::with_terminal("x", 40, true, false)
                .line()
                .is_none()
        );
    }

    #[test]
    fn durations_read_well() {
        assert_eq!(secs(12.3), "12 s");
        assert_eq!(secs(125.0), "2m05s");
        assert_eq!(secs(7300.0), "2h02m");
    }
}
