//! The rating studio (`r4 studio`): a local web application in which people
//! rate rollouts, and r4 trains and checks reward models while they rate.
//!
//! ```text
//! rollouts.npz ─> Studio::open ─> project/ (project.json, journal.r4j, models/, export/)
//!                     │
//!   browser ── token, Host check ──> http (axum) ──> rate / undo ──> journal (fsync) ──> ratings
//!                     │                           └─> next (order, random, informative)
//!                     │                           └─> train (background thread) ──> SSE progress
//!                     │                                  └─> models/model-NNNN.r4 + .json + .svg
//!                     └─> agreement (tau-b, Krippendorff's alpha), export (NPZ, CSV)
//! ```
//!
//! | module | holds |
//! |---|---|
//! | [`journal`] | the append-only, checksummed, fsynced ratings journal and its recovery |
//! | [`ratings`] | what the records make: each rater's current ratings, undo, the combined rating |
//! | [`agreement`] | tau-b between raters, Krippendorff's alpha (ordinal), disagreements |
//! | `project` | the project folder: its settings, the data's fingerprint, model versions |
//! | `next` | which trajectory to show next |
//! | `training` | the background training job and what it reports |
//! | `http` | the server: routes, token and Host checks, body limits, the embedded page |
//! | `views` | the read-only answers: state, one trajectory (blind rating), the next one |
//! | `view` | how the page shows trajectories; the data a studio starts from |
//! | [`live`] | batches a running job submits (`--live`), kept before they are acknowledged |
//! | `live_http` | the job's submit and long-poll answers |
//!
//! Everything the server reads is the data file and the project folder given
//! on the command line (and `--videos` when given); the page and its
//! JavaScript (uPlot, vendored) are compiled in.
//!
//! ```no_run
//! use r4_train::studio::{Studio, StudioConfig};
//! let cfg = StudioConfig::new("rollouts.npz", "ratings/");
//! let studio = Studio::open(cfg)?;
//! let server = studio.bind()?;
//! println!("{}", server.url());
//! server.run()?;
//! # Ok::<(), r4_train::studio::StudioError>(())
//! ```

pub mod agreement;
mod export;
mod http;
pub mod journal;
pub mod live;
mod live_http;
mod media;
mod next;
mod project;
pub mod ratings;
mod respond;
mod training;
mod view;
mod views;

use std::net::{IpAddr, Ipv4Addr};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, RwLock};

use crate::data::{DataError, Dataset, LoadOptions};
use crate::fit::Recipe;

pub use http::{MAX_BODY_BYTES, Running, Server};
pub use next::Strategy;
pub use project::Project;

use journal::{Journal, Record, Recovery};
use live::{Landed, LiveStore, Pool, SubmitError};
use ratings::Ratings;
use view::{empty_data, load_data};

/// Longest rater name, in bytes.
pub const MAX_RATER_BYTES: usize = 64;
/// Most classes a project may have.
pub const MAX_CLASSES: u32 = 20;

/// What went wrong in the studio.
#[derive(Debug, thiserror::Error)]
pub enum StudioError {
    /// The data file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// A file of the project could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The journal is damaged in a way that recovery must not guess about.
    #[error("journal {}: {message}", path.display())]
    Journal {
        /// The journal.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The project folder does not fit the data or the settings.
    #[error("project {}: {message}", path.display())]
    Project {
        /// The project folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The server could not start.
    #[error("cannot serve on {addr}: {source}")]
    Bind {
        /// The address.
        addr: String,
        /// The error.
        source: std::io::Error,
    },
}

impl StudioError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Settings of a studio.
#[derive(Debug, Clone)]
pub struct StudioConfig {
    /// The rollouts (`.npz` or `.csv`; ratings in it are not shown); `None`
    /// for a live studio that starts with the trajectories its job sends.
    pub data: Option<PathBuf>,
    /// The project folder (created when missing).
    pub project: PathBuf,
    /// Rating classes of a new project (default 3); an existing project keeps
    /// its own and refuses a different number.
    pub classes: Option<u32>,
    /// Class labels of a new project (default `bad, ok, good` for 3,
    /// `1..n` otherwise).
    pub labels: Option<Vec<String>>,
    /// Address to serve on (default 127.0.0.1).
    pub bind: IpAddr,
    /// Port (0: any free port).
    pub port: u16,
    /// Input limits of the data file.
    pub load: LoadOptions,
    /// Folder of per-trajectory videos (`<index>.mp4` or `.webm`).
    pub videos: Option<PathBuf>,
    /// What the Train button fits (its steps can be changed on the page),
    /// with λ chosen on validation splits of the trajectories it trains on.
    /// Default: [`Recipe::default`], what `r4 train` fits by default; a
    /// recipe without a search trains with `recipe.train.l2`.
    pub recipe: Recipe,
    /// Seed of the random order and of the held-out split.
    pub seed: u64,
    /// The access token (default: 32 random bytes, hex).
    pub token: Option<String>,
    /// The rater name the page starts with.
    pub rater: String,
    /// Accept trajectories from a running job while people rate
    /// (`r4 studio --live`; see [`live`]).
    pub live: bool,
    /// Show every rater's ratings of a trajectory before one has rated it
    /// (default: hidden until then, so that nobody is anchored by others).
    pub show_others: bool,
    /// The project owner's evaluation view: TAC against the data's true
    /// returns in the Train view, and the true-return panel of the model
    /// picture (default: neither is shown to raters).
    pub evaluation: bool,
    /// How long a POST may take, its body included (default 120 s; a live
    /// batch five times as long): a request whose body never arrives is
    /// answered 408 instead of holding its connection.
    pub post_timeout: std::time::Duration,
}

impl StudioConfig {
    /// Defaults for `data` and `project`.
    pub fn new(data: impl Into<PathBuf>, project: impl Into<PathBuf>) -> Self {
        Self {
            data: Some(data.into()),
            project: project.into(),
            classes: None,
            labels: None,
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 8000,
            load: LoadOptions {
                require_ratings: false,
                ..LoadOptions::default()
            },
            videos: None,
            recipe: Recipe::default(),
            seed: 0,
            token: None,
            rater: "rater".into(),
            live: false,
            show_others: false,
            evaluation: false,
            post_timeout: std::time::Duration::from_secs(120),
        }
    }

    /// A live studio ([`StudioConfig::live`]) on `project` with no data
    /// file: it starts empty and shows what its job sends.
    pub fn live(project: impl Into<PathBuf>) -> Self {
        Self {
            data: None,
            live: true,
            ..Self::new("", project)
        }
    }
}

/// The journal and what it holds, under one lock.
pub(crate) struct Book {
    journal: Journal,
    ratings: Ratings,
    /// How many records are on disk (the next record's number), for those
    /// waiting on new ratings.
    seq: tokio::sync::watch::Sender<u64>,
}

impl Book {
    /// Checks `rec`, syncs it to the journal, then applies it: a record is
    /// applied only once it is on disk.
    fn commit(&mut self, rec: &Record) -> Result<(), RequestError> {
        let bad = |e: ratings::RecordError| RequestError::Bad(e.to_string());
        self.ratings.check(rec).map_err(bad)?;
        self.journal.append(rec).map_err(RequestError::Failed)?;
        self.ratings.apply(rec).map_err(bad)?;
        self.seq.send_replace(rec.seq + 1);
        Ok(())
    }
}

/// A studio: the data, the project and its ratings, ready to serve.
pub struct Studio {
    pub(crate) cfg: StudioConfig,
    /// Every trajectory shown: the data file's, then each live batch's.
    pub(crate) pool: RwLock<Pool>,
    pub(crate) live: Mutex<LiveStore>,
    pub(crate) project: Project,
    pub(crate) book: Mutex<Book>,
    pub(crate) recovery: Option<Recovery>,
    pub(crate) warnings: Vec<String>,
    pub(crate) jobs: training::Jobs,
    /// Held while the studio exists.
    _lock: std::fs::File,
}

impl Studio {
    /// Loads the data, opens (or creates) the project and replays its
    /// journal; a damaged journal tail is set aside and reported
    /// ([`Studio::recovery`]).
    pub fn open(cfg: StudioConfig) -> Result<Self, StudioError> {
        if !valid_rater(&cfg.rater) {
            return Err(StudioError::Config(format!(
                "a rater name must have 1 to {MAX_RATER_BYTES} bytes, no surrounding spaces, and no control, zero-width or bidirectional-override characters"
            )));
        }
        if let Some(t) = &cfg.token
            && (t.len() < 16 || !t.bytes().all(|b| b.is_ascii_alphanumeric()))
        {
            return Err(StudioError::Config(
                "a token must have at least 16 letters or digits".into(),
            ));
        }
        cfg.recipe
            .validate()
            .map_err(|e| StudioError::Config(format!("training settings: {e}")))?;
        let (data, frames, warnings) = match &cfg.data {
            Some(path) => load_data(path, &cfg.load)?,
            None if cfg.live => (empty_data(), None, Vec::new()),
            None => {
                return Err(StudioError::Config(
                    "a studio needs a data file, or --live to take trajectories from a job".into(),
                ));
            }
        };
        if let Some(v) = &cfg.videos
            && !v.is_dir()
        {
            return Err(StudioError::Config(format!(
                "--videos {}: not a folder",
                v.display()
            )));
        }
        let (project, lock) = Project::open_or_create(&cfg, &data)?;
        let mut pool = Pool::new(data, frames);
        let live = LiveStore::open(&project.dir, &mut pool, &cfg.load)?;
        let journal_path = project.journal_path();
        let (journal, records, recovery) = Journal::open(&journal_path)?;
        let mut ratings = Ratings::new(pool.len(), project.classes);
        for r in &records {
            ratings.apply(r).map_err(|m| StudioError::Journal {
                path: journal_path.clone(),
                message: format!("record {}: {m}", r.seq),
            })?;
        }
        let seq = records.last().map_or(0, |r| r.seq + 1);
        let jobs = training::Jobs::new(&project);
        let studio = Self {
            cfg,
            pool: RwLock::new(pool),
            live: Mutex::new(live),
            project,
            book: Mutex::new(Book {
                journal,
                ratings,
                seq: tokio::sync::watch::Sender::new(seq),
            }),
            recovery,
            warnings,
            jobs,
            _lock: lock,
        };
        training::restore_scores(&studio);
        Ok(studio)
    }

    /// The trajectories as they stand (a live studio's grow).
    pub(crate) fn data(&self) -> Arc<Dataset> {
        Arc::clone(&self.pool().data)
    }

    pub(crate) fn pool(&self) -> std::sync::RwLockReadGuard<'_, Pool> {
        // The pool is replaced whole under the write lock: never half-changed.
        self.pool.read().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds a batch of trajectories from a running job (a live studio only):
    /// `bytes` an `.npz` in the data layout (with `frames` to show them),
    /// `name` the job's name for it, `priority` one query priority per
    /// trajectory or none. On disk before it returns; a name already taken
    /// returns that batch and adds nothing.
    pub fn submit(
        &self,
        name: &str,
        bytes: &[u8],
        priority: &[f64],
    ) -> Result<Landed, RequestError> {
        if !self.cfg.live {
            return Err(RequestError::Bad(
                "this studio takes no trajectories: start it with --live".into(),
            ));
        }
        let mut live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(l) = live.existing(name) {
            return Ok(l);
        }
        // Built on a copy, so readers never wait on the file work.
        let mut pool = self.pool().clone();
        let landed = live
            .submit(name, bytes, priority, &mut pool, &self.cfg.load)
            .map_err(|e| match e {
                SubmitError::Bad(m) => RequestError::Bad(m),
                SubmitError::Io(e) => RequestError::Failed(e),
            })?;
        let n = pool.len();
        // Room in the ratings before anyone can see the new trajectories.
        self.lock().ratings.grow(n);
        *self.pool.write().unwrap_or_else(|p| p.into_inner()) = pool;
        Ok(landed)
    }

    /// The count of records on disk, to wait on.
    pub(crate) fn seq_watch(&self) -> tokio::sync::watch::Receiver<u64> {
        self.lock().seq.subscribe()
    }

    /// The damaged journal tail set aside when the project was opened.
    pub fn recovery(&self) -> Option<&Recovery> {
        self.recovery.as_ref()
    }

    /// The loader's warnings about the data.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The project.
    pub fn project(&self) -> &Project {
        &self.project
    }

    /// A copy of the ratings as they stand.
    pub fn ratings(&self) -> Ratings {
        self.lock().ratings.clone()
    }

    pub(crate) fn lock(&self) -> std::sync::MutexGuard<'_, Book> {
        // A panic while holding the lock cannot leave the book half-changed:
        // records are applied only after they are on disk.
        self.book.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Records `rater`'s rating of `traj`, synced to disk before it returns.
    /// Returns the record's number.
    pub fn rate(&self, traj: usize, rating: u32, rater: &str) -> Result<u64, RequestError> {
        check_rater(rater)?;
        let mut b = self.lock();
        let rec = Record::rate(b.journal.next_seq(), traj, rating, rater, now_ms());
        b.commit(&rec)?;
        Ok(rec.seq)
    }

    /// Takes back `rater`'s latest rating that stands; returns the
    /// trajectory and class it had, or `None` when nothing is left to undo.
    pub fn undo(&self, rater: &str) -> Result<Option<(usize, u32)>, RequestError> {
        check_rater(rater)?;
        let mut b = self.lock();
        let Some(target) = b.ratings.last_standing(rater) else {
            return Ok(None);
        };
        let rec = Record::undo(b.journal.next_seq(), target, rater, now_ms());
        b.commit(&rec)?;
        Ok(b.ratings.record(target))
    }

    /// The rated trajectories as a dataset (combined ratings, classes that
    /// nobody used left out and the rest re-indexed in order), with the
    /// trajectory index of each row in the data file.
    pub fn rated_dataset(&self) -> Result<(Dataset, Vec<usize>), RequestError> {
        let combined = self.lock().ratings.combined_all();
        let (mut ds, idx) = self.rated_subset(&combined)?;
        let mut used = vec![false; ds.num_classes];
        for &r in &ds.ratings {
            used[r as usize] = true;
        }
        let mut remap = vec![0u32; used.len()];
        let mut k = 0;
        for (c, &u) in used.iter().enumerate() {
            remap[c] = k;
            k += u as u32;
        }
        for r in ds.ratings.iter_mut() {
            *r = remap[*r as usize];
        }
        ds.num_classes = k as usize;
        Ok((ds, idx))
    }

    /// The trajectories `combined` rates, with those ratings on the
    /// project's scale, and their indices in the data file.
    pub(crate) fn rated_subset(
        &self,
        combined: &[Option<u32>],
    ) -> Result<(Dataset, Vec<usize>), RequestError> {
        let idx: Vec<usize> = (0..combined.len())
            .filter(|&i| combined[i].is_some())
            .collect();
        if idx.is_empty() {
            return Err(RequestError::Bad("nothing is rated yet".into()));
        }
        let mut ds = self.data().subset(&idx);
        ds.ratings = idx.iter().map(|&i| combined[i].unwrap_or(0)).collect();
        ds.num_classes = self.project.classes as usize;
        Ok((ds, idx))
    }

    /// Binds the server (see [`Server`]).
    pub fn bind(self) -> Result<Server, StudioError> {
        Server::bind(Arc::new(self))
    }
}

/// A request the studio refused or could not carry out.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// The request is wrong (HTTP 400).
    #[error("{0}")]
    Bad(String),
    /// Something is busy (HTTP 409).
    #[error("{0}")]
    Busy(String),
    /// Writing failed: nothing was acknowledged (HTTP 500).
    #[error(transparent)]
    Failed(StudioError),
}

/// Whether `r` can name a rater: 1 to [`MAX_RATER_BYTES`] bytes, something
/// visible in it, no surrounding spaces, and no control, zero-width or
/// bidirectional-override characters (with which one name could pass for
/// another in the export and the agreement view).
///
/// ```
/// use r4_train::studio::valid_rater;
/// assert!(valid_rater("ann") && valid_rater("Ann B."));
/// assert!(!valid_rater("") && !valid_rater("   ") && !valid_rater(" ann"));
/// assert!(!valid_rater("an\u{200b}n") && !valid_rater("\u{202e}nna") && !valid_rater("a\nb"));
/// ```
pub fn valid_rater(r: &str) -> bool {
    let invisible = |c: char| {
        c.is_control()
            || matches!(c, '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2060}'..='\u{2069}' | '\u{feff}' | '\u{00ad}')
    };
    !r.is_empty() && r.len() <= MAX_RATER_BYTES && r.trim() == r && !r.chars().any(invisible)
}

fn check_rater(r: &str) -> Result<(), RequestError> {
    if !valid_rater(r) {
        return Err(RequestError::Bad(format!(
            "a rater name must have 1 to {MAX_RATER_BYTES} bytes, no surrounding spaces, and no control, zero-width or bidirectional-override characters"
        )));
    }
    Ok(())
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}
