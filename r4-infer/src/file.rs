//! Files (`std` feature): encode to a `Vec`, atomic save, load.

use std::format;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::vec::Vec;

use crate::error::InferError;
use crate::format::{ModelParts, decode, encode_into, encoded_len};
use crate::model::Model;
use crate::spec::ModelSpec;

/// Encodes a model into a new `Vec<u8>`.
pub fn encode(parts: &ModelParts<'_>) -> Result<Vec<u8>, InferError> {
    let mut out = std::vec![0u8; encoded_len(parts)?];
    let n = encode_into(parts, &mut out)?;
    out.truncate(n);
    Ok(out)
}

/// Writes a file atomically: `write` fills a temporary file in the same
/// folder, which is flushed, fsynced and renamed over `path` (then the folder
/// is fsynced). If `write` or any step fails, the temporary file is removed and
/// whatever was at `path` before is untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut File) -> io::Result<()>,
) -> io::Result<()> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    remove_stale_temps(&dir, &name.to_string_lossy());
    let result = (|| {
        let mut f = File::create(&tmp)?;
        write(&mut f)?;
        f.flush()?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, path)?;
        // Make the rename itself durable where the platform allows it.
        if let Ok(d) = File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Removes `.NAME.tmp-PID-N` files in `dir` left by processes that no
/// longer run (a save killed between creating and renaming its temporary
/// file). Only where the process table is visible (`/proc`); elsewhere
/// nothing is removed.
fn remove_stale_temps(dir: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{name}.tmp-");
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let Some((pid, n)) = rest.split_once('-') else {
            continue;
        };
        let (Ok(pid), true) = (pid.parse::<u32>(), n.bytes().all(|b| b.is_ascii_digit())) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Encodes and saves a model atomically (see [`write_atomic`]).
pub fn save(path: impl AsRef<Path>, parts: &ModelParts<'_>) -> Result<(), SaveError> {
    let bytes = encode(parts).map_err(SaveError::Encode)?;
    write_atomic(path.as_ref(), |f| f.write_all(&bytes))
        .map_err(|e| SaveError::Io(path.as_ref().to_path_buf(), e))
}

/// Why [`save`] failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum SaveError {
    /// The model could not be encoded.
    Encode(InferError),
    /// Writing the file failed (the previous file, if any, is intact).
    Io(PathBuf, io::Error),
}

impl std::fmt::Display for SaveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Encode(e) => write!(f, "cannot encode model: {e}"),
            Self::Io(p, e) => write!(f, "cannot write {}: {e}", p.display()),
        }
    }
}

impl std::error::Error for SaveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Encode(e) => Some(e),
            Self::Io(_, e) => Some(e),
        }
    }
}

/// Why [`load`] failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    Io(PathBuf, io::Error),
    /// The bytes are not a valid model.
    Decode(PathBuf, InferError),
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io(p, e) => write!(f, "cannot read {}: {e}", p.display()),
            Self::Decode(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

impl std::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io(_, e) => Some(e),
            Self::Decode(_, e) => Some(e),
        }
    }
}

/// A model that owns its floats (decoded from a file or bytes).
#[derive(Debug, Clone)]
pub struct OwnedModel {
    spec: ModelSpec,
    shape: r4_core::MlpShape,
    floats: Vec<f32>,
}

impl OwnedModel {
    /// Decodes bytes and copies the floats out.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, InferError> {
        let m = decode(bytes)?;
        let mut floats = std::vec![0.0f32; m.float_count()];
        m.load_into(&mut floats)?;
        Ok(Self {
            spec: *m.spec(),
            shape: *m.shape(),
            floats,
        })
    }

    /// The spec.
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The float block: mean, inverse std, then every member's parameters.
    pub fn floats(&self) -> &[f32] {
        &self.floats
    }

    /// A runtime-shaped model over the owned floats.
    pub fn model(&self) -> Model<'_> {
        // Validated by decode and immutable since.
        Model::from_validated(self.spec, self.shape, &self.floats)
    }

    /// The parts to encode this model again.
    pub fn parts(&self) -> ModelParts<'_> {
        let d = self.spec.input_dim();
        ModelParts {
            spec: self.spec,
            input_mean: &self.floats[..d],
            input_inv_std: &self.floats[d..2 * d],
            params: &self.floats[2 * d..],
        }
    }
}

/// The largest model file the format can hold: 256 members of the widest,
/// deepest network (1024 inputs, four hidden layers of 1024) with their
/// normalisation, plus 64 KiB for the header and spec.
pub const MAX_FILE_BYTES: u64 = {
    let w = r4_core::mlp::MAX_WIDTH as u64;
    let per_member = w * w * r4_core::mlp::MAX_HIDDEN_LAYERS as u64 + w * 4 + w + 1;
    (per_member * crate::spec::MAX_MEMBERS as u64 + 2 * w) * 4 + 65536
};

/// Reads the bytes of a model file, bounded by what the format can hold: a
/// file that does not start with the magic is refused after 4 bytes (so
/// `/dev/zero` or a data file given by mistake is not read to its end), and
/// no more than [`MAX_FILE_BYTES`] are read from anything.
pub fn read_model_file(path: impl AsRef<Path>) -> Result<Vec<u8>, LoadError> {
    let path = path.as_ref();
    let io = |e: io::Error| LoadError::Io(path.to_path_buf(), e);
    let f = File::open(path).map_err(io)?;
    let meta = f.metadata().map_err(io)?;
    if meta.is_dir() {
        return Err(io(io::Error::new(
            io::ErrorKind::InvalidInput,
            "is a folder, not a model file",
        )));
    }
    if meta.is_file() && meta.len() > MAX_FILE_BYTES {
        return Err(io(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{} bytes is larger than any model file can be ({MAX_FILE_BYTES})",
                meta.len()
            ),
        )));
    }
    let mut r = io::Read::take(f, MAX_FILE_BYTES + 1);
    let mut bytes = Vec::with_capacity(if meta.is_file() {
        meta.len() as usize
    } else {
        4096
    });
    io::Read::read_to_end(&mut io::Read::take(&mut r, 4), &mut bytes).map_err(io)?;
    if bytes.len() == 4 && bytes[..] != crate::format::MAGIC[..] {
        return Err(LoadError::Decode(path.to_path_buf(), InferError::BadMagic));
    }
    io::Read::read_to_end(&mut r, &mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(io(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("more than {MAX_FILE_BYTES} bytes, larger than any model file can be"),
        )));
    }
    Ok(bytes)
}

/// Reads (see [`read_model_file`]) and decodes a model file.
pub fn load(path: impl AsRef<Path>) -> Result<OwnedModel, LoadError> {
    let path = path.as_ref();
    let bytes = read_model_file(path)?;
    OwnedModel::from_bytes(&bytes).map_err(|e| LoadError::Decode(path.to_path_buf(), e))
}
