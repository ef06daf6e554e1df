//! Live trajectories: what a running job submits while people rate.
//!
//! A job posts a batch of trajectories (an `.npz` in the layout `r4 train`
//! reads, frames included) under a name of its choosing. The batch is
//! written to `live/NNNNNN.npz` and synced, checked by the data loader, and
//! only then recorded in `live/index.jsonl` (one synced line a batch) and
//! acknowledged: a batch is either wholly in the project or, after a crash
//! before its line, not at all (the file is removed at the next open and the
//! job, never having had an answer, sends it again). A name already taken
//! answers with the batch it names, so a restarted job that sends its
//! batches again is asked nothing twice.
//!
//! The studio's trajectories are the data file's (when one was given),
//! then every batch in the order it arrived; ratings name trajectories by
//! that index, so the journal stays valid across restarts.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::StudioError;
use crate::data::{Dataset, Frames, LoadOptions, read_frames};

/// Longest batch name, in bytes.
pub const MAX_BATCH_NAME: usize = 128;
/// Most trajectories one batch may hold.
pub const MAX_BATCH_TRAJECTORIES: usize = 10_000;

/// Every trajectory the studio shows, with where it came from.
#[derive(Debug, Clone)]
pub(crate) struct Pool {
    /// The trajectories (ratings in it are not used).
    pub(crate) data: Arc<Dataset>,
    /// Frames by the first trajectory they belong to (the data file's at 0,
    /// each batch's at its first index).
    frames: Vec<(usize, Arc<Frames>)>,
    /// Each trajectory's query priority (higher: asked sooner); `None` for
    /// the data file's and for batches sent without one.
    pub(crate) priority: Vec<Option<f64>>,
    /// Each trajectory's batch and row; `None` for the data file's.
    pub(crate) origin: Vec<Option<(Arc<str>, usize)>>,
    /// When each trajectory arrived (ms since the epoch; 0 for the file's).
    pub(crate) arrived_ms: Vec<u64>,
}

impl Pool {
    /// The data file's trajectories and frames.
    pub(crate) fn new(data: Dataset, frames: Option<Frames>) -> Self {
        let n = data.len();
        Self {
            data: Arc::new(data),
            frames: frames.map(|f| vec![(0, Arc::new(f))]).unwrap_or_default(),
            priority: vec![None; n],
            origin: vec![None; n],
            arrived_ms: vec![0; n],
        }
    }

    /// How many trajectories there are.
    pub(crate) fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether any trajectory has frames.
    pub(crate) fn has_frames(&self) -> bool {
        !self.frames.is_empty()
    }

    /// Frame `t` of trajectory `i` with its width and height, if it has one.
    pub(crate) fn frame(&self, i: usize, t: usize) -> Option<(&[u8], usize, usize)> {
        let k = self.frames.partition_point(|(first, _)| *first <= i);
        let (first, f) = self.frames.get(k.checked_sub(1)?)?;
        f.frame(i - first, t).map(|rgb| (rgb, f.width, f.height))
    }

    /// Appends a batch (its frames checked by the caller).
    fn push(&mut self, batch: &Dataset, frames: Option<Frames>, line: &IndexLine) {
        let first = self.len();
        let name: Arc<str> = line.batch.as_str().into();
        self.data = Arc::new(concat(&self.data, batch));
        if let Some(f) = frames {
            self.frames.push((first, Arc::new(f)));
        }
        for row in 0..batch.len() {
            self.priority.push(line.priority.get(row).copied());
            self.origin.push(Some((Arc::clone(&name), row)));
            self.arrived_ms.push(line.time_ms);
        }
    }
}

/// `a` then `b`. True returns are kept only when both have them.
fn concat(a: &Dataset, b: &Dataset) -> Dataset {
    if a.is_empty() && a.obs_dim == 0 {
        return Dataset {
            ratings: vec![0; b.len()],
            num_classes: 1,
            layout: None,
            ..b.clone()
        };
    }
    let mut out = a.clone();
    let base = *a.offsets.last().unwrap_or(&0);
    out.obs.extend_from_slice(&b.obs);
    out.act.extend_from_slice(&b.act);
    out.offsets.extend(b.offsets[1..].iter().map(|o| o + base));
    out.ratings.extend(std::iter::repeat_n(0, b.len()));
    out.true_return = match (&a.true_return, &b.true_return) {
        (Some(x), Some(y)) if !a.is_empty() => Some(x.iter().chain(y).copied().collect()),
        (_, Some(y)) if a.is_empty() => Some(y.clone()),
        _ => None,
    };
    out.horizon = a.horizon.max(b.horizon);
    out.layout = None;
    out
}

/// One line of `live/index.jsonl`: a batch that is in the project.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct IndexLine {
    batch: String,
    file: String,
    first: usize,
    count: usize,
    #[serde(default)]
    priority: Vec<f64>,
    time_ms: u64,
}

/// Where a batch landed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Landed {
    /// Index of its first trajectory.
    pub first: usize,
    /// How many trajectories it holds.
    pub count: usize,
    /// Whether the name was taken already (nothing new was added).
    pub existed: bool,
}

/// The `live/` folder of a project.
pub(crate) struct LiveStore {
    dir: PathBuf,
    index: Option<std::fs::File>,
    names: HashMap<String, (usize, usize)>,
    files: usize,
}

fn index_path(dir: &Path) -> PathBuf {
    dir.join("index.jsonl")
}

/// Whether `name` may name a batch: 1 to [`MAX_BATCH_NAME`] bytes of
/// letters, digits and `. _ - : /`.
pub(crate) fn valid_batch_name(name: &str) -> bool {
    (1..=MAX_BATCH_NAME).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._-:/".contains(&b))
}

impl LiveStore {
    /// Opens `project/live` (nothing is created until the first batch) and
    /// appends every batch it records to `pool`, in order. A torn last line
    /// (a crash while it was written) is dropped with its file.
    pub(crate) fn open(
        project: &Path,
        pool: &mut Pool,
        load: &LoadOptions,
    ) -> Result<Self, StudioError> {
        let dir = project.join("live");
        let path = index_path(&dir);
        let mut store = Self {
            dir: dir.clone(),
            index: None,
            names: HashMap::new(),
            files: 0,
        };
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(store),
            Err(e) => return Err(StudioError::io(&path, e)),
        };
        let bad = |m: String| StudioError::Project {
            path: path.clone(),
            message: m,
        };
        let lines: Vec<&str> = text.split_inclusive('\n').collect();
        let mut kept = 0usize;
        for (k, raw) in lines.iter().enumerate() {
            let torn = !raw.ends_with('\n');
            let line: IndexLine = match serde_json::from_str(raw.trim_end()) {
                Ok(l) if !torn => l,
                _ if k + 1 == lines.len() => break,
                Ok(_) | Err(_) => return Err(bad(format!("line {} is damaged", k + 1))),
            };
            if line.first != pool.len() || store.names.contains_key(&line.batch) {
                return Err(bad(format!(
                    "line {}: batch {:?} does not follow the batches before it",
                    k + 1,
                    line.batch
                )));
            }
            let (batch, frames) = read_batch(&dir.join(&line.file), load)
                .map_err(|e| bad(format!("batch {:?}: {e}", line.batch)))?;
            check_fits(pool, &batch, frames.as_ref(), line.priority.len())
                .map_err(|m| bad(format!("batch {:?}: {m}", line.batch)))?;
            store
                .names
                .insert(line.batch.clone(), (line.first, line.count));
            store.files += 1;
            kept += raw.len();
            pool.push(&batch, frames, &line);
        }
        if kept < text.len() {
            // Cut the torn tail so the next line starts clean.
            let f = std::fs::OpenOptions::new()
                .write(true)
                .open(&path)
                .map_err(|e| StudioError::io(&path, e))?;
            f.set_len(kept as u64)
                .and_then(|()| f.sync_all())
                .map_err(|e| StudioError::io(&path, e))?;
        }
        Ok(store)
    }

    /// The batch already named `name`, if any.
    pub(crate) fn existing(&self, name: &str) -> Option<Landed> {
        self.names.get(name).map(|&(first, count)| Landed {
            first,
            count,
            existed: true,
        })
    }

    /// Adds the batch `bytes` (an `.npz`) named `name` with `priority` (one
    /// value per trajectory, or none) to the project and to `pool`. Returns
    /// the new trajectories' place; refuses (`Err(message)`, nothing kept)
    /// data that does not load or does not fit the trajectories already
    /// there.
    pub(crate) fn submit(
        &mut self,
        name: &str,
        bytes: &[u8],
        priority: &[f64],
        pool: &mut Pool,
        load: &LoadOptions,
    ) -> Result<Landed, SubmitError> {
        if let Some(l) = self.existing(name) {
            return Ok(l);
        }
        if !valid_batch_name(name) {
            return Err(SubmitError::Bad(format!(
                "a batch name must have 1 to {MAX_BATCH_NAME} letters, digits or . _ - : /"
            )));
        }
        if priority.iter().any(|p| !p.is_finite()) {
            return Err(SubmitError::Bad("priorities must be finite".into()));
        }
        std::fs::create_dir_all(&self.dir)
            .map_err(|e| SubmitError::Io(StudioError::io(&self.dir, e)))?;
        let file = format!("{:06}.npz", self.files);
        let path = self.dir.join(&file);
        r4_infer::write_atomic(&path, |f| f.write_all(bytes))
            .map_err(|e| SubmitError::Io(StudioError::io(&path, e)))?;
        let checked = read_batch(&path, load)
            .map_err(|e| e.to_string())
            .and_then(|(b, f)| {
                if b.len() > MAX_BATCH_TRAJECTORIES {
                    return Err(format!(
                        "{} trajectories in one batch; at most {MAX_BATCH_TRAJECTORIES}",
                        b.len()
                    ));
                }
                check_fits(pool, &b, f.as_ref(), priority.len())?;
                Ok((b, f))
            });
        let (batch, frames) = match checked {
            Ok(x) => x,
            Err(m) => {
                let _ = std::fs::remove_file(&path);
                return Err(SubmitError::Bad(m));
            }
        };
        let line = IndexLine {
            batch: name.to_string(),
            file,
            first: pool.len(),
            count: batch.len(),
            priority: priority.to_vec(),
            time_ms: super::now_ms(),
        };
        self.append(&line).map_err(SubmitError::Io)?;
        self.files += 1;
        self.names
            .insert(line.batch.clone(), (line.first, line.count));
        pool.push(&batch, frames, &line);
        Ok(Landed {
            first: line.first,
            count: line.count,
            existed: false,
        })
    }

    fn append(&mut self, line: &IndexLine) -> Result<(), StudioError> {
        let path = index_path(&self.dir);
        if self.index.is_none() {
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(|e| StudioError::io(&path, e))?;
            self.index = Some(f);
        }
        let mut text = serde_json::to_string(line).expect("an index line serializes");
        text.push('\n');
        let f = self.index.as_mut().expect("opened above");
        f.write_all(text.as_bytes())
            .and_then(|()| f.sync_data())
            .map_err(|e| StudioError::io(&path, e))
    }
}

/// Why a batch was not taken.
#[derive(Debug)]
pub(crate) enum SubmitError {
    /// The batch is wrong (HTTP 400).
    Bad(String),
    /// Writing failed (HTTP 500).
    Io(StudioError),
}

/// A batch file's trajectories and frames, as the data loader reads them.
fn read_batch(path: &Path, load: &LoadOptions) -> Result<(Dataset, Option<Frames>), String> {
    let opts = LoadOptions {
        require_ratings: false,
        ..load.clone()
    };
    let ds = Dataset::load_with(path, &opts).map_err(|e| e.to_string())?;
    let frames = read_frames(path, opts.max_input_bytes).map_err(|e| e.to_string())?;
    if ds.is_empty() {
        return Err("the batch holds no trajectories".into());
    }
    Ok((ds, frames))
}

/// Refuses a batch whose sizes differ from the trajectories already there,
/// whose frames do not cover its steps, or with a priority count that is
/// neither zero nor one per trajectory.
fn check_fits(
    pool: &Pool,
    batch: &Dataset,
    frames: Option<&Frames>,
    priorities: usize,
) -> Result<(), String> {
    let have = &pool.data;
    if !(have.is_empty() && have.obs_dim == 0)
        && (batch.obs_dim != have.obs_dim || batch.act_dim != have.act_dim)
    {
        return Err(format!(
            "its steps have {} observation and {} action values; the studio's have {} and {}",
            batch.obs_dim, batch.act_dim, have.obs_dim, have.act_dim
        ));
    }
    if let Some(f) = frames
        && (f.n != batch.len() || f.horizon < batch.horizon)
    {
        return Err(format!(
            "frames has {} trajectories of {} frames, but the batch has {} of up to {} steps",
            f.n,
            f.horizon,
            batch.len(),
            batch.horizon
        ));
    }
    if priorities != 0 && priorities != batch.len() {
        return Err(format!(
            "{priorities} priorities for {} trajectories",
            batch.len()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_names() {
        assert!(valid_batch_name("seed0/round-3.a:1"));
        assert!(!valid_batch_name(""));
        assert!(!valid_batch_name("a b"));
        assert!(!valid_batch_name(&"x".repeat(MAX_BATCH_NAME + 1)));
    }

    #[test]
    fn concat_keeps_rows_and_offsets() {
        let (a, _) = crate::sim::arm::generate(3, 2, 0);
        let (b, _) = crate::sim::arm::generate(2, 2, 1);
        let c = concat(&a, &b);
        assert_eq!(c.len(), 5);
        assert_eq!(c.subset(&[3, 4]).obs, b.obs);
        assert_eq!(c.subset(&[0, 1, 2]).obs, a.obs);
        let empty = Dataset {
            obs_dim: 0,
            act_dim: 0,
            obs: vec![],
            act: vec![],
            offsets: vec![0],
            ratings: vec![],
            num_classes: 1,
            true_return: None,
            horizon: 0,
            layout: None,
        };
        assert_eq!(concat(&empty, &b).obs, b.obs);
    }
}
