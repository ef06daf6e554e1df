//! What several commands share: loading, progress, formatting, and the
//! mapping of library field names to flags.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use r4_infer::OwnedModel;
use r4_train::data::Dataset;
use r4_train::metrics::Metrics;
use r4_train::train::{TrainConfig, Trained, train};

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

/// Trains with progress on stderr (bars on a terminal, lines otherwise).
pub fn run_training(
    cfg: &TrainConfig,
    data: &Dataset,
    test: Option<&Dataset>,
    quiet: bool,
) -> Result<Trained> {
    let progress = crate::progress::Progress::new(cfg.ensemble, cfg.steps, quiet);
    let cb = |m: usize, s: usize, msg: &str| progress.report(m, s, msg);
    let t = train(cfg, data, test, &cb);
    progress.finish();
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

/// How every command that reads data reads it.
#[derive(clap::Args, Debug, Clone)]
pub struct InputArgs {
    /// Most bytes read from a data file, and most bytes its arrays may
    /// decompress to.
    #[arg(long, default_value_t = r4_train::data::DEFAULT_MAX_INPUT_BYTES)]
    pub max_input_bytes: u64,
    /// Ratings of the --data trajectories from a CSV with the columns
    /// trajectory,rating (0-based index for NPZ data, the trajectory label
    /// for CSV data); they replace the data's own.
    #[arg(long, value_name = "CSV")]
    pub ratings: Option<PathBuf>,
    /// The lowest level of the rating scale (1 for ratings 1..n).
    #[arg(
        long,
        default_value_t = 0,
        value_name = "LEVEL",
        allow_hyphen_values = true
    )]
    pub rating_base: i64,
    /// Refuse rating levels no trajectory has, and trajectories the
    /// --ratings file leaves out, instead of warning.
    #[arg(long)]
    pub strict: bool,
}

impl InputArgs {
    /// The loader's options for the file `--ratings` rates.
    pub fn options(&self, require_ratings: bool) -> r4_train::data::LoadOptions {
        r4_train::data::LoadOptions {
            max_input_bytes: self.max_input_bytes,
            rating_base: self.rating_base,
            strict: self.strict,
            ratings: self.ratings.clone(),
            require_ratings,
        }
    }

    /// Loads rated trajectories (`--data`), printing the loader's warnings.
    pub fn load(&self, p: &Path) -> Result<Dataset> {
        load_reporting(p, &self.options(true))
    }

    /// Loads trajectories that may be unrated (a replay buffer).
    pub fn load_maybe_unrated(&self, p: &Path) -> Result<Dataset> {
        load_reporting(p, &self.options(false))
    }

    /// Loads another rated file (`--test`) with its own ratings file.
    pub fn load_other(&self, p: &Path, ratings: Option<&Path>) -> Result<Dataset> {
        let mut o = self.options(true);
        o.ratings = ratings.map(Path::to_path_buf);
        load_reporting(p, &o)
    }
}

fn load_reporting(p: &Path, o: &r4_train::data::LoadOptions) -> Result<Dataset> {
    let (ds, warnings) = Dataset::load_with_warnings(p, o)?;
    for w in warnings {
        eprintln!("r4: warning: {}", flags_in(&w));
    }
    Ok(ds)
}

/// What identifies a file: its device and inode when it exists, else the
/// canonical path it would have.
#[derive(PartialEq, Eq)]
enum FileId {
    Inode(u64, u64),
    Path(PathBuf),
}

fn file_id(p: &Path) -> Option<FileId> {
    if let Ok(m) = std::fs::metadata(p) {
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            return Some(FileId::Inode(m.dev(), m.ino()));
        }
        #[cfg(not(unix))]
        {
            let _ = m;
            return std::fs::canonicalize(p).ok().map(FileId::Path);
        }
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(FileId::Path(
        std::fs::canonicalize(parent).ok()?.join(p.file_name()?),
    ))
}

/// Checks, before any work: every output's folder exists and is writable,
/// no output is a folder, an input (same file by inode or canonical path) or
/// another output. Labels are the flags, for messages.
pub fn check_io(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    let mut seen: Vec<(&str, FileId)> = Vec::new();
    for &(flag, p) in inputs {
        if let Some(id) = file_id(p) {
            seen.push((flag, id));
        }
    }
    let n_inputs = seen.len();
    for &(flag, p) in outputs {
        if p.is_dir() {
            anyhow::bail!("{flag} {} is a folder, not a file", p.display());
        }
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            anyhow::bail!(
                "{flag} {}: the folder {} does not exist",
                p.display(),
                dir.display()
            );
        }
        let probe = dir.join(format!(".r4-write-check-{}", std::process::id()));
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&probe)
            .with_context(|| {
                format!("{flag} {}: cannot write in {}", p.display(), dir.display())
            })?;
        let _ = std::fs::remove_file(&probe);
        let id = file_id(p).with_context(|| format!("{flag} {}: not a valid path", p.display()))?;
        if let Some((i, (other, _))) = seen.iter().enumerate().find(|(_, (_, s))| *s == id) {
            if i < n_inputs {
                anyhow::bail!(
                    "{flag} {} is also the input {other}: refusing to overwrite it",
                    p.display()
                );
            }
            anyhow::bail!("{flag} and {other} name the same file {}", p.display());
        }
        seen.push((flag, id));
    }
    Ok(())
}
