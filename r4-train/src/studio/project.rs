//! The project folder: `project.json` (classes, labels, which data it rates),
//! `journal.r4j`, `models/model-NNNN.{r4,json,svg}`, `export/`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{MAX_CLASSES, StudioConfig, StudioError};
use crate::data::Dataset;

const FORMAT: &str = "r4-studio-project/1";

/// What identifies the data a project rates.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct DataId {
    trajectories: usize,
    steps: usize,
    obs_dim: usize,
    act_dim: usize,
    /// CRC-32 of the step offsets and the bits of every observation and
    /// action, hex.
    fingerprint: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Meta {
    format: String,
    classes: u32,
    labels: Vec<String>,
    data: DataId,
}

/// A project folder, opened.
#[derive(Debug, Clone)]
pub struct Project {
    /// The folder.
    pub dir: PathBuf,
    /// Rating classes.
    pub classes: u32,
    /// A label per class.
    pub labels: Vec<String>,
}

fn data_id(ds: &Dataset) -> DataId {
    let mut h = crc32fast::Hasher::new();
    for &o in &ds.offsets {
        h.update(&(o as u64).to_le_bytes());
    }
    for v in ds.obs.iter().chain(&ds.act) {
        h.update(&v.to_bits().to_le_bytes());
    }
    DataId {
        trajectories: ds.len(),
        steps: ds.total_steps(),
        obs_dim: ds.obs_dim,
        act_dim: ds.act_dim,
        fingerprint: format!("{:08x}", h.finalize()),
    }
}

fn default_labels(n: u32) -> Vec<String> {
    if n == 3 {
        vec!["bad".into(), "ok".into(), "good".into()]
    } else {
        (1..=n).map(|k| k.to_string()).collect()
    }
}

impl Project {
    /// Opens the project in `cfg.project` (creating it when missing) and
    /// checks that it rates `data` with the classes asked for; returns it
    /// with its lock held. The lock is taken before `project.json` is read or
    /// written, so two studios started at once on a new folder cannot both
    /// write it (the loser is refused and writes nothing).
    pub(crate) fn open_or_create(
        cfg: &StudioConfig,
        data: &Dataset,
    ) -> Result<(Self, std::fs::File), StudioError> {
        let dir = cfg.project.clone();
        let meta_path = dir.join("project.json");
        // A new project's settings are checked before anything is created.
        let fresh = if meta_path.exists() {
            None
        } else {
            Some(new_settings(cfg)?)
        };
        std::fs::create_dir_all(&dir).map_err(|e| StudioError::io(&dir, e))?;
        let lock = lock(&dir)?;
        if meta_path.exists() {
            return Ok((Self::verify(cfg, data, &dir, &meta_path)?, lock));
        }
        let (classes, labels) = match fresh {
            Some(s) => s,
            None => new_settings(cfg)?,
        };
        let meta = Meta {
            format: FORMAT.into(),
            classes,
            labels: labels.clone(),
            data: data_id(data),
        };
        let text = serde_json::to_vec_pretty(&meta).expect("meta serializes");
        r4_infer::write_atomic(&meta_path, |f| std::io::Write::write_all(f, &text))
            .map_err(|e| StudioError::io(&meta_path, e))?;
        let project = Self {
            dir,
            classes,
            labels,
        };
        Ok((project, lock))
    }

    /// The project `meta_path` describes, checked against `data` and the
    /// classes and labels asked for.
    fn verify(
        cfg: &StudioConfig,
        data: &Dataset,
        dir: &std::path::Path,
        meta_path: &std::path::Path,
    ) -> Result<Self, StudioError> {
        let bad = |m: String| StudioError::Project {
            path: dir.to_path_buf(),
            message: m,
        };
        let id = data_id(data);
        let text = std::fs::read(meta_path).map_err(|e| StudioError::io(meta_path, e))?;
        let meta: Meta = serde_json::from_slice(&text)
            .map_err(|e| bad(format!("project.json is not a studio project: {e}")))?;
        if meta.format != FORMAT {
            return Err(bad(format!("unknown project format {:?}", meta.format)));
        }
        if meta.classes < 2
            || meta.classes > MAX_CLASSES
            || meta.labels.len() != meta.classes as usize
        {
            return Err(bad("project.json: classes and labels do not fit".into()));
        }
        if meta.data != id {
            return Err(bad(format!(
                "it rates other data ({} trajectories, {} steps, fingerprint {}) than {} ({} trajectories, {} steps, fingerprint {}); give the project's own data or a new --project",
                meta.data.trajectories,
                meta.data.steps,
                meta.data.fingerprint,
                cfg.data
                    .as_ref()
                    .map_or("the live data".into(), |d| d.display().to_string()),
                id.trajectories,
                id.steps,
                id.fingerprint
            )));
        }
        if let Some(c) = cfg.classes
            && c != meta.classes
        {
            return Err(bad(format!(
                "it has {} classes, not {c} (leave out --classes to keep them)",
                meta.classes
            )));
        }
        if let Some(l) = &cfg.labels
            && *l != meta.labels
        {
            return Err(bad(format!(
                "its labels are {:?}, not {l:?} (leave out --labels to keep them)",
                meta.labels
            )));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            classes: meta.classes,
            labels: meta.labels,
        })
    }
}

/// The classes and labels of a new project, as asked for.
fn new_settings(cfg: &StudioConfig) -> Result<(u32, Vec<String>), StudioError> {
    let classes = cfg
        .classes
        .or(cfg.labels.as_ref().map(|l| l.len() as u32))
        .unwrap_or(3);
    if !(2..=MAX_CLASSES).contains(&classes) {
        return Err(StudioError::Config(format!(
            "--classes must be 2 to {MAX_CLASSES}, not {classes}"
        )));
    }
    let labels = cfg
        .labels
        .clone()
        .unwrap_or_else(|| default_labels(classes));
    if labels.len() != classes as usize {
        return Err(StudioError::Config(format!(
            "{} labels for {classes} classes",
            labels.len()
        )));
    }
    if labels.iter().any(|l| l.is_empty() || l.len() > 32) {
        return Err(StudioError::Config(
            "each label must have 1 to 32 bytes".into(),
        ));
    }
    Ok((classes, labels))
}

/// Takes the project folder's lock (`lock`, an advisory lock the operating
/// system drops when the process ends, even by `kill -9`), so that two
/// studios never write one project or append to one journal.
fn lock(dir: &std::path::Path) -> Result<std::fs::File, StudioError> {
    use std::io::{Read, Seek, Write};
    let p = dir.join("lock");
    let io = |e: std::io::Error| StudioError::io(&p, e);
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&p)
        .map_err(io)?;
    if !fs4::fs_std::FileExt::try_lock_exclusive(&f).map_err(io)? {
        let mut holder = String::new();
        f.read_to_string(&mut holder).ok();
        return Err(StudioError::Project {
            path: dir.to_path_buf(),
            message: format!(
                "it is open in another r4 studio (process {}); stop that one first",
                holder.trim()
            ),
        });
    }
    f.set_len(0).map_err(io)?;
    f.rewind().map_err(io)?;
    write!(f, "{}", std::process::id()).map_err(io)?;
    Ok(f)
}

impl Project {
    /// The ratings journal.
    pub fn journal_path(&self) -> PathBuf {
        self.dir.join("journal.r4j")
    }

    /// The folder of trained models.
    pub fn models_dir(&self) -> PathBuf {
        self.dir.join("models")
    }

    /// The folder exports are written to.
    pub fn export_dir(&self) -> PathBuf {
        self.dir.join("export")
    }

    /// `models/model-NNNN.<ext>`.
    pub fn model_path(&self, version: u32, ext: &str) -> PathBuf {
        self.models_dir().join(format!("model-{version:04}.{ext}"))
    }

    /// Model versions saved so far, ascending.
    pub fn versions(&self) -> Vec<u32> {
        let mut v: Vec<u32> = std::fs::read_dir(self.models_dir())
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| version_of(&e.path()))
            .collect();
        v.sort_unstable();
        v
    }
}

fn version_of(p: &Path) -> Option<u32> {
    let name = p.file_name()?.to_str()?;
    let n = name.strip_prefix("model-")?.strip_suffix(".r4")?;
    (n.len() == 4).then(|| n.parse().ok()).flatten()
}
