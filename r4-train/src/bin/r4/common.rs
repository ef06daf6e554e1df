//! What several commands share: loading, progress, formatting, and the
//! mapping of library field names to flags.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use r4_infer::OwnedModel;
use r4_train::data::Dataset;
use r4_train::metrics::Metrics;
use r4_train::train::{TrainConfig, Trained, train};

/// Loads rated trajectories.
pub fn load_data(p: &Path) -> Result<Dataset> {
    Ok(Dataset::load(p)?)
}

/// Loads a model file.
pub fn load_model(p: &Path) -> Result<OwnedModel> {
    Ok(r4_infer::load(p)?)
}

/// Library messages name settings in backticks (`` `val_frac` ``); the
/// command line calls them `--val-frac`.
pub fn flags_in(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(a) = rest.find('`') {
        let Some(len) = rest[a + 1..].find('`') else {
            break;
        };
        let name = &rest[a + 1..a + 1 + len];
        out.push_str(&rest[..a]);
        if !name.is_empty()
            && name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b == b'_' || b.is_ascii_digit())
        {
            out.push_str("--");
            out.push_str(&name.replace('_', "-"));
        } else {
            out.push('`');
            out.push_str(name);
            out.push('`');
        }
        rest = &rest[a + 2 + len..];
    }
    out.push_str(rest);
    out
}

/// A progress bar over `total` steps (hidden when `quiet`).
pub fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} steps {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb
}

/// Trains with a progress bar.
pub fn run_training(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
    quiet: bool,
) -> Result<Trained> {
    let pb = progress_bar((cfg.steps * cfg.ensemble) as u64, quiet);
    let cb = |_m: usize, _s: usize, msg: &str| {
        pb.inc(1);
        if !msg.is_empty() {
            pb.set_message(msg.to_string());
        }
    };
    let t = train(cfg, data, test, &cb);
    pb.finish_and_clear();
    Ok(t?)
}

/// One line of metrics.
pub fn fmt_metrics(m: &Metrics) -> String {
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.4}"));
    format!(
        "pairwise accuracy {}, tau-b vs true return {}",
        f(m.pairwise_accuracy),
        f(m.tau_b)
    )
}

/// `p` with `ext` appended (`model.r4` -> `model.r4.report.json`).
pub fn with_ext(p: &Path, ext: &str) -> PathBuf {
    let mut s = p.as_os_str().to_owned();
    s.push(ext);
    PathBuf::from(s)
}

/// Writes `text` to `path` atomically.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, text.as_bytes()))
        .with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::flags_in;

    #[test]
    fn field_names_become_flags() {
        assert_eq!(
            flags_in("`val_frac` is 2, but must be in [0, 0.95)"),
            "--val-frac is 2, but must be in [0, 0.95)"
        );
        assert_eq!(flags_in("a `Weird Thing` stays"), "a `Weird Thing` stays");
        assert_eq!(flags_in("unclosed `x"), "unclosed `x");
    }
}
