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

/// A `Key: value kB` line of a `/proc` file, in bytes.
fn proc_kb(file: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(file).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kb: u64 = line[key.len()..].split_whitespace().next()?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Memory available to new work: the least of the system's `MemAvailable`,
/// what the cgroup's `memory.max` leaves, and what the address-space limit
/// (`ulimit -v`) leaves; `None` where the system says none of them.
pub fn available() -> Option<u64> {
    let system = proc_kb("/proc/meminfo", "MemAvailable:");
    let cgroup = (|| {
        let max: u64 = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
            .ok()?
            .trim()
            .parse()
            .ok()?;
        let used: u64 = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
            .ok()?
            .trim()
            .parse()
            .ok()?;
        Some(max.saturating_sub(used))
    })();
    let address_space = (|| {
        let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
        let line = limits
            .lines()
            .find(|l| l.starts_with("Max address space"))?;
        let soft: u64 = line["Max address space".len()..]
            .split_whitespace()
            .next()?
            .parse()
            .ok()?;
        let used = proc_kb("/proc/self/status", "VmSize:").unwrap_or(0);
        Some(soft.saturating_sub(used))
    })();
    [system, cgroup, address_space].into_iter().flatten().min()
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
