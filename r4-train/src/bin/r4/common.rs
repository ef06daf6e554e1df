//! What several commands share: loading, progress, formatting, and the
//! mapping of library field names to flags.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use r4_infer::{Named, OwnedModel};
use r4_train::data::Dataset;
use r4_train::fit::{Fitted, Observer, Recipe, fit};
use r4_train::metrics::Metrics;
use r4_train::train::{Choice, Scored, Search, TrainConfig, VALIDATION_FRAC, score_line};

use crate::progress::{Progress, StepCount};

/// A value parser for a named setting: the library's names as the possible
/// values (each with its line of help), parsed by the library's `FromStr`,
/// so the command line spells no name of its own.
pub fn named<T>() -> impl clap::builder::TypedValueParser<Value = T>
where
    T: Named + std::str::FromStr<Err = r4_infer::UnknownName> + Clone + Send + Sync,
{
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        T::ALL
            .iter()
            .map(|v| PossibleValue::new(v.name()).help(v.about())),
    )
    .try_map(|s| s.parse::<T>())
}

/// Loads a model file.
pub fn load_model(p: &Path) -> Result<OwnedModel> {
    Ok(r4_infer::load(p)?)
}

/// Refuses an `.npz` whose declared step sizes cannot fit `model` from its
/// array headers alone, before anything is decompressed (a mismatch found
/// after reading gigabytes helps nobody).
pub fn check_fits(model: &OwnedModel, data: &Path) -> Result<()> {
    if !data
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"))
    {
        return Ok(());
    }
    let Some((obs, act)) = r4_train::data::npz_step_dims(data)? else {
        return Ok(());
    };
    let s = *model.model().spec();
    let (want_obs, want_act) = (s.obs_dim as usize, s.act_dim as usize);
    if obs != want_obs {
        anyhow::bail!(
            "{}: its steps have {obs} observation values; the model takes {want_obs}",
            data.display()
        );
    }
    if s.uses_action && act != want_act {
        anyhow::bail!(
            "{}: its steps have {act} action values; the model takes {want_act}",
            data.display()
        );
    }
    Ok(())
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

/// Fits `recipe` with progress on stderr (bars on a terminal, lines
/// otherwise): the search's trainings counted as one bar with each score as
/// a note, then the ensemble's bar. `data_name` is how messages name the
/// training data (`--data`).
pub fn run_fit(
    recipe: &Recipe,
    data: &Dataset,
    test: Option<&Dataset>,
    quiet: bool,
    data_name: &'static str,
) -> Result<Fitted> {
    let observer = CliObserver {
        quiet,
        data_name,
        search_steps: recipe.search_steps(data),
        search: OnceLock::new(),
        training: OnceLock::new(),
    };
    let fitted = fit(recipe, data, test, &observer, &AtomicBool::new(false));
    if let Some(p) = observer.training.get() {
        p.finish();
    }
    if let Some(c) = observer.search.get() {
        c.finish();
    }
    Ok(fitted?)
}

/// `, a softplus output` when the search chose the output.
pub fn output_words(c: &Choice) -> String {
    c.output
        .map_or(String::new(), |o| format!(", a {} output", o.name()))
}

/// The command line's view of a fit.
struct CliObserver {
    quiet: bool,
    data_name: &'static str,
    search_steps: usize,
    search: OnceLock<StepCount>,
    training: OnceLock<Progress>,
}

impl Observer for CliObserver {
    fn step(&self, member: usize, step: usize, message: &str) {
        if let Some(p) = self.training.get() {
            p.report(member, step, message);
        } else if let Some(c) = self.search.get() {
            c.step();
        }
    }

    fn search_started(&self, search: &Search, trainings: usize, members: usize) {
        let k = search.splits.get();
        if !self.quiet && trainings > 0 {
            let on = if k == 1 {
                "a split".to_string()
            } else {
                format!("each of {k} splits")
            };
            let grid = &search.grid;
            let what = if search.outputs.is_empty() {
                format!("λ from {grid:?}")
            } else if let [only] = search.outputs[..] {
                format!("λ from {grid:?} with a {} output", only.name())
            } else {
                let names: Vec<&str> = search.outputs.iter().map(|o| o.name()).collect();
                format!("the output from {names:?} and λ from {grid:?}")
            };
            let halving = if search.keep > 0 && search.keep < search.candidates() {
                format!(
                    "; all to half their steps, the best {} on to the rest (--l2-keep)",
                    search.keep
                )
            } else {
                String::new()
            };
            eprintln!(
                "r4: choosing {what}: {trainings} trainings of {members} member(s) on {:.0}% of {} in {on}, scored on the rest{halving} (--l2 fixes λ instead)",
                100.0 * (1.0 - VALIDATION_FRAC),
                self.data_name
            );
        }
        let _ = self
            .search
            .set(StepCount::new("choosing λ", self.search_steps, self.quiet));
    }

    fn scored(&self, scored: &Scored, splits: usize) {
        if let (false, Some(c)) = (self.quiet, self.search.get()) {
            c.note(&format!("r4:   {}", score_line(scored, splits)));
        }
    }

    fn chosen(&self, choice: &Choice) {
        if let Some(c) = self.search.get() {
            c.finish();
        }
        if let (false, Some(why)) = (self.quiet, choice.report["outputs_dropped"]["why"].as_str()) {
            eprintln!("r4: output not chosen: {why}");
        }
        // Said whether or not --quiet: the training is not what was asked.
        if let Some(why) = &choice.skipped {
            eprintln!(
                "r4: λ not chosen: {why}; training with λ = {}{}",
                choice.l2,
                output_words(choice)
            );
        }
    }

    fn training_started(&self, cfg: &TrainConfig) {
        let _ = self
            .training
            .set(Progress::new(cfg.ensemble, cfg.steps, self.quiet));
    }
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
