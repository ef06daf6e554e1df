//! The ratings journal: an append-only file of checksummed records, each
//! synced to disk before it is acknowledged.
//!
//! One record per line: eight hex digits of the CRC-32 of the JSON that
//! follows, a space, the JSON, `\n`. Records are numbered `0, 1, 2, ...`.
//!
//! Reading it back ([`Journal::open`]):
//! * every complete line is checked (CRC, JSON, numbering);
//! * a damaged **tail** (an unfinished last line, or damaged lines with no
//!   valid record after them: what a crash or power loss during a write
//!   leaves) is moved to a side file `journal.corrupt-<offset>`, cut from the
//!   journal and reported in [`Recovery`]; the records before it are kept;
//! * a damaged line **followed by valid records** is not a torn write but a
//!   damaged file: opening fails with [`StudioError::Journal`] naming the
//!   line, and nothing is changed, so nothing is misread or dropped.
//!
//! ```
//! use r4_train::studio::journal::{Journal, Record};
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("journal.r4j");
//! let (mut j, records, _) = Journal::open(&path)?;
//! assert!(records.is_empty());
//! j.append(&Record::rate(0, 3, 2, "ann", 1_700_000_000_000))?;
//! drop(j);
//! let (_, records, recovery) = Journal::open(&path)?;
//! assert_eq!(records.len(), 1);
//! assert!(recovery.is_none());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::StudioError;

/// Longest record accepted when reading (a rater name is at most 64 bytes,
/// so real records are far shorter).
const MAX_RECORD_BYTES: usize = 4096;

/// What a record does.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "lowercase")]
pub enum Op {
    /// `rater` gave trajectory `traj` the class `rating`.
    Rate {
        /// Trajectory index in the data file.
        traj: usize,
        /// Class, `0..classes`.
        rating: u32,
    },
    /// `rater` took back record `undoes` (a rating of theirs).
    Undo {
        /// The number of the record taken back.
        undoes: u64,
    },
}

/// One journal record.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Record {
    /// Its number: records are numbered `0, 1, 2, ...` in file order.
    pub seq: u64,
    /// What it does.
    #[serde(flatten)]
    pub op: Op,
    /// Who did it.
    pub rater: String,
    /// When, in milliseconds since the Unix epoch.
    pub time_ms: u64,
}

impl Record {
    /// A rating record.
    pub fn rate(seq: u64, traj: usize, rating: u32, rater: &str, time_ms: u64) -> Self {
        Self {
            seq,
            op: Op::Rate { traj, rating },
            rater: rater.to_string(),
            time_ms,
        }
    }

    /// An undo record.
    pub fn undo(seq: u64, undoes: u64, rater: &str, time_ms: u64) -> Self {
        Self {
            seq,
            op: Op::Undo { undoes },
            rater: rater.to_string(),
            time_ms,
        }
    }

    fn line(&self) -> Vec<u8> {
        let json = serde_json::to_string(self).expect("a record always serializes");
        format!("{:08x} {json}\n", crc32fast::hash(json.as_bytes())).into_bytes()
    }
}

/// A damaged tail found and set aside when the journal was opened.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Recovery {
    /// Valid records kept.
    pub kept: usize,
    /// Byte offset where the damaged tail began.
    pub offset: u64,
    /// Bytes of the damaged tail.
    pub bytes: u64,
    /// Whether the tail was an unfinished line (a write cut short) rather
    /// than complete lines failing their checksum.
    pub unfinished: bool,
    /// Where the damaged bytes were saved.
    pub saved_to: PathBuf,
}

impl std::fmt::Display for Recovery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the journal's last {} bytes (from offset {}) were {}; they were moved to {} and the {} records before them kept",
            self.bytes,
            self.offset,
            if self.unfinished {
                "an unfinished record (a write cut short)"
            } else {
                "damaged records"
            },
            self.saved_to.display(),
            self.kept
        )
    }
}

/// The open journal, ready to append.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: File,
    len: u64,
    next_seq: u64,
    /// Set when a failed append could not be cut back: no more writes.
    poisoned: bool,
}

/// Parses one complete line (without its `\n`).
fn parse_line(line: &[u8]) -> Option<Record> {
    if line.len() < 10 || line.len() > MAX_RECORD_BYTES || line[8] != b' ' {
        return None;
    }
    let crc = u32::from_str_radix(std::str::from_utf8(&line[..8]).ok()?, 16).ok()?;
    let json = &line[9..];
    if crc32fast::hash(json) != crc {
        return None;
    }
    serde_json::from_slice(json).ok()
}

fn sync_dir(path: &Path) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)?.sync_all()
}

impl Journal {
    /// Opens (or creates) the journal at `path` and reads every record back,
    /// setting a damaged tail aside (see the [module docs](self)).
    pub fn open(path: &Path) -> Result<(Self, Vec<Record>, Option<Recovery>), StudioError> {
        let io = |e: std::io::Error| StudioError::io(path, e);
        let created = !path.exists();
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .create(true)
            .open(path)
            .map_err(io)?;
        if created {
            sync_dir(path).map_err(io)?;
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io)?;
        let mut records = Vec::new();
        let mut good_end = 0usize;
        let mut first_bad: Option<(usize, usize)> = None; // (line number, offset)
        let mut pos = 0usize;
        let mut line_no = 0usize;
        while pos < bytes.len() {
            line_no += 1;
            let (end, complete) = match bytes[pos..].iter().position(|&b| b == b'\n') {
                Some(k) => (pos + k, true),
                None => (bytes.len(), false),
            };
            let rec = if complete {
                parse_line(&bytes[pos..end])
            } else {
                None
            };
            match rec {
                Some(r) if first_bad.is_none() => {
                    if r.seq != records.len() as u64 {
                        return Err(StudioError::Journal {
                            path: path.to_path_buf(),
                            message: format!(
                                "line {line_no}: record number {} where {} was due (records missing or repeated); the file was changed by something other than r4 studio",
                                r.seq,
                                records.len()
                            ),
                        });
                    }
                    records.push(r);
                    good_end = end + 1;
                }
                Some(_) => {
                    let (bad_line, _) = first_bad.unwrap_or_default();
                    return Err(StudioError::Journal {
                        path: path.to_path_buf(),
                        message: format!(
                            "line {bad_line} is damaged and valid records follow it (line {line_no}): the file is damaged, not cut short by a crash; nothing was changed — restore it from a backup or remove the damaged line by hand"
                        ),
                    });
                }
                None => {
                    if first_bad.is_none() {
                        first_bad = Some((line_no, pos));
                    }
                }
            }
            pos = if complete { end + 1 } else { end };
        }
        let mut recovery = None;
        if good_end < bytes.len() {
            let tail = &bytes[good_end..];
            // A second tear at the same offset gets a name of its own: an
            // earlier set-aside tail is never overwritten.
            let mut saved_to = path.with_extension(format!("corrupt-{good_end}"));
            let mut k = 1;
            while saved_to.exists() {
                saved_to = path.with_extension(format!("corrupt-{good_end}-{k}"));
                k += 1;
            }
            let mut side =
                File::create_new(&saved_to).map_err(|e| StudioError::io(&saved_to, e))?;
            side.write_all(tail)
                .and_then(|_| side.sync_all())
                .map_err(|e| StudioError::io(&saved_to, e))?;
            sync_dir(&saved_to).map_err(|e| StudioError::io(&saved_to, e))?;
            file.set_len(good_end as u64).map_err(io)?;
            file.sync_all().map_err(io)?;
            recovery = Some(Recovery {
                kept: records.len(),
                offset: good_end as u64,
                bytes: tail.len() as u64,
                unfinished: !tail.ends_with(b"\n"),
                saved_to,
            });
        }
        let next_seq = records.len() as u64;
        Ok((
            Self {
                path: path.to_path_buf(),
                file,
                len: good_end as u64,
                next_seq,
                poisoned: false,
            },
            records,
            recovery,
        ))
    }

    /// The number the next record must carry.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Appends `rec` and syncs it to disk; when this returns `Ok` the record
    /// survives a crash or power loss. A failed write is cut back off the
    /// file, so the journal never holds half a record it acknowledged or
    /// one it did not.
    pub fn append(&mut self, rec: &Record) -> Result<(), StudioError> {
        if self.poisoned {
            return Err(StudioError::Journal {
                path: self.path.clone(),
                message: "an earlier write failed and could not be undone; restart r4 studio"
                    .into(),
            });
        }
        if rec.seq != self.next_seq {
            return Err(StudioError::Journal {
                path: self.path.clone(),
                message: format!("record number {} where {} was due", rec.seq, self.next_seq),
            });
        }
        let line = rec.line();
        let res = self
            .file
            .write_all(&line)
            .and_then(|_| self.file.sync_data());
        if let Err(e) = res {
            if self
                .file
                .set_len(self.len)
                .and_then(|_| self.file.sync_data())
                .is_err()
            {
                self.poisoned = true;
            }
            return Err(StudioError::io(&self.path, e));
        }
        self.len += line.len() as u64;
        self.next_seq += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_records(path: &Path, n: usize) {
        let (mut j, _, _) = Journal::open(path).unwrap();
        for i in 0..n {
            j.append(&Record::rate(i as u64, i, (i % 3) as u32, "a", 1))
                .unwrap();
        }
    }

    #[test]
    fn unfinished_tail_is_set_aside_and_reported() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("journal.r4j");
        write_records(&p, 5);
        let full = std::fs::read(&p).unwrap();
        // A write cut short in the middle of the last record.
        std::fs::write(&p, &full[..full.len() - 7]).unwrap();
        let (mut j, recs, rec) = Journal::open(&p).unwrap();
        assert_eq!(recs.len(), 4);
        let rec = rec.expect("the cut must be reported");
        assert!(rec.unfinished);
        assert_eq!(rec.kept, 4);
        let saved = std::fs::read(&rec.saved_to).unwrap();
        assert_eq!(saved.len() as u64, rec.bytes);
        // Appending continues the numbering after the kept records.
        j.append(&Record::rate(4, 9, 1, "b", 2)).unwrap();
        drop(j);
        let (_, recs, rec) = Journal::open(&p).unwrap();
        assert_eq!(recs.len(), 5);
        assert!(rec.is_none());
        assert_eq!(recs[4].op, Op::Rate { traj: 9, rating: 1 });
    }

    #[test]
    fn damaged_middle_is_refused_and_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("journal.r4j");
        write_records(&p, 5);
        let mut bytes = std::fs::read(&p).unwrap();
        let second = bytes.iter().position(|&b| b == b'\n').unwrap() + 20;
        bytes[second] ^= 0x01;
        std::fs::write(&p, &bytes).unwrap();
        let err = Journal::open(&p).unwrap_err().to_string();
        assert!(err.contains("line 2 is damaged"), "{err}");
        assert_eq!(std::fs::read(&p).unwrap(), bytes);
    }

    #[test]
    fn damaged_complete_last_line_is_a_tail() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("journal.r4j");
        write_records(&p, 3);
        let mut bytes = std::fs::read(&p).unwrap();
        let n = bytes.len();
        bytes[n - 5] ^= 0x20;
        std::fs::write(&p, &bytes).unwrap();
        let (_, recs, rec) = Journal::open(&p).unwrap();
        assert_eq!(recs.len(), 2);
        assert!(!rec.unwrap().unfinished);
    }

    #[test]
    fn renumbered_records_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("journal.r4j");
        let line = Record::rate(1, 0, 0, "a", 0).line();
        std::fs::write(&p, line).unwrap();
        assert!(Journal::open(&p).is_err());
    }
}
