//! Memory budgets: estimate what a job needs before it starts, and refuse
//! it with the estimate when the machine does not have that much available
//! (rather than being killed half-way).
//!
//! ```
//! use r4_train::mem::{check, MemoryError};
//! assert!(check("a tiny job", 1024).is_ok());
//! match check("an impossible job", u64::MAX) {
//!     Err(MemoryError { needed, .. }) => assert_eq!(needed, u64::MAX),
//!     Ok(()) => {} // no way to tell what is available on this platform
//! }
//! ```

/// A job needs more memory than is available.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} needs about {} of memory, but {} is available", human(*needed), human(*available))]
pub struct MemoryError {
    /// The job.
    pub what: String,
    /// Its estimate, in bytes.
    pub needed: u64,
    /// What the system reports as available, in bytes.
    pub available: u64,
}

/// Bytes as `12.3 GB`.
pub fn human(b: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KB", "MB", "GB", "TB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// Memory available to new work, from `/proc/meminfo` (`MemAvailable`);
/// `None` where the system does not say.
pub fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// `Err` when `needed` bytes exceed what is [`available`] (never when the
/// system does not say).
pub fn check(what: &str, needed: u64) -> Result<(), MemoryError> {
    match available() {
        Some(available) if needed > available => Err(MemoryError {
            what: what.to_string(),
            needed,
            available,
        }),
        _ => Ok(()),
    }
}
