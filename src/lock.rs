//! The output-directory lock: one firn process at a time writes into a directory.
//!
//! `DIR/.firn.lock` is a small TOML file naming the holder (pid, host, start time, command
//! line), locked with [`File::try_lock`] for as long as the holder runs. The kernel drops the
//! lock when the process ends, however it ends, so a lock file whose lock is free was left by
//! a process that died: the next run takes it over. A normal end, an error included, removes
//! the file ([`OutLock`]'s `Drop`).

use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Name of the lock file inside the output directory.
pub const LOCK_NAME: &str = ".firn.lock";
/// Most bytes read from a lock file (a holder's details are a few hundred).
const MAX_LOCK_BYTES: u64 = 64 * 1024;
/// How long a refused process waits for a new holder to write its details.
const DETAILS_WAIT: Duration = Duration::from_secs(1);
/// Tries when the lock file is removed or replaced between opening and locking it.
const ATTEMPTS: usize = 10;

/// Who holds (or held) an output directory.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// Start time, UTC (`YYYY-MM-DD HH:MM:SS UTC`).
    pub started: String,
    /// The command line, arguments joined by spaces.
    pub command: String,
}

impl Holder {
    /// This process, now.
    pub fn this_process() -> Self {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        Holder {
            pid: std::process::id(),
            host: host_name(),
            started: utc(now),
            command: std::env::args().collect::<Vec<_>>().join(" "),
        }
    }
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pid {} on host {}, started {} (`{}`)",
            self.pid, self.host, self.started, self.command
        )
    }
}

/// What was in the lock file before this process took it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Takeover {
    /// A process that died holding the directory.
    Holder(Holder),
    /// A lock file whose contents are not a holder's details.
    Unreadable,
}

/// Why an output directory could not be locked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LockError {
    /// Another process holds the directory.
    #[error(
        "{} is in use by another firn process: {} (lock file {}); wait for it to finish, or \
         write elsewhere (another --out)",
        dir.display(),
        who(holder),
        lock.display()
    )]
    Held {
        /// The output directory.
        dir: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// Its holder, when its details could be read.
        holder: Option<Box<Holder>>,
    },
    /// The lock file could not be created, locked, read or written.
    #[error("cannot {op} {}: {source}", path.display())]
    Io {
        /// What was being done (`create the lock file`, `lock`, ...).
        op: &'static str,
        /// The lock file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// On a rank other than 0 of a distributed run: rank 0, which writes the files, could not
    /// lock the directory; its message.
    #[error("{0}")]
    Rank0(String),
}

/// The holder's details for a message.
fn who(holder: &Option<Box<Holder>>) -> String {
    holder.as_ref().map_or_else(
        || "its details could not be read".to_string(),
        |h| h.to_string(),
    )
}

/// An output directory held by this process until the value is dropped, which removes the
/// lock file (the kernel releases the lock itself when the process ends in any other way).
#[derive(Debug)]
pub struct OutLock {
    file: File,
    path: PathBuf,
    took_over: Option<Takeover>,
}

impl OutLock {
    /// Lock the existing directory `dir`, or say who holds it. A lock file left by a process
    /// that no longer holds it is taken over ([`OutLock::took_over`]).
    pub fn acquire(dir: &Path) -> Result<OutLock, LockError> {
        let path = dir.join(LOCK_NAME);
        let io = |op, source| LockError::Io {
            op,
            path: path.clone(),
            source,
        };
        for _ in 0..ATTEMPTS {
            refuse_non_regular(&path).map_err(|e| io("lock", e))?;
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| io("create the lock file", e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(LockError::Held {
                        dir: dir.to_path_buf(),
                        lock: path.clone(),
                        holder: wait_for_details(&path),
                    });
                }
                Err(TryLockError::Error(e)) => return Err(io("lock", e)),
            }
            // The holder removed the file between our open and our lock: ours is not it.
            if !is_at(&file, &path) {
                continue;
            }
            let mut lock = OutLock {
                file,
                path: path.clone(),
                took_over: None,
            };
            let old = read_text(&mut lock.file).map_err(|e| io("read the lock file", e))?;
            lock.took_over = (!old.is_empty()).then(|| match toml::from_str(&old) {
                Ok(h) => Takeover::Holder(h),
                Err(_) => Takeover::Unreadable,
            });
            lock.write(&Holder::this_process())
                .map_err(|e| io("write the lock file", e))?;
            return Ok(lock);
        }
        Err(io(
            "lock",
            std::io::Error::other("the lock file kept being replaced by other processes"),
        ))
    }

    /// What was in the lock file when this process took it over from a dead one.
    pub fn took_over(&self) -> Option<&Takeover> {
        self.took_over.as_ref()
    }

    /// The one-line note for a takeover, if there was one.
    pub fn takeover_note(&self) -> Option<String> {
        let what = match self.took_over.as_ref()? {
            Takeover::Holder(h) => format!(
                "left by pid {} on host {} (started {}), which no longer holds it",
                h.pid, h.host, h.started
            ),
            Takeover::Unreadable => "left by a process that no longer holds it".to_string(),
        };
        Some(format!("taking over {}, {what}", self.path.display()))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, holder: &Holder) -> std::io::Result<()> {
        let text = toml::to_string(holder).map_err(std::io::Error::other)?;
        self.file.set_len(0)?;
        self.file.rewind()?;
        self.file.write_all(text.as_bytes())?;
        self.file.sync_data()
    }
}

impl Drop for OutLock {
    fn drop(&mut self) {
        // Remove the file only if it is still ours (someone may have deleted and recreated it);
        // failing to remove it costs the next run a takeover note.
        if is_at(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// An error when `path` exists and is not a regular file (a link, a directory, a device).
fn refuse_non_regular(path: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => Err(std::io::Error::other("not a regular file")),
        _ => Ok(()),
    }
}

/// Whether `path` (not followed if a link) is the open `file`.
fn is_at(file: &File, path: &Path) -> bool {
    let (Ok(open), Ok(named)) = (file.metadata(), std::fs::symlink_metadata(path)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        open.dev() == named.dev() && open.ino() == named.ino()
    }
    #[cfg(not(unix))]
    {
        named.file_type().is_file() && open.len() == named.len()
    }
}

/// The text of `file` from its start, at most [`MAX_LOCK_BYTES`].
fn read_text(file: &mut File) -> std::io::Result<String> {
    file.rewind()?;
    let mut bytes = Vec::new();
    file.take(MAX_LOCK_BYTES).read_to_end(&mut bytes)?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

/// The details of the holder of `path`, waiting up to [`DETAILS_WAIT`] for a holder that has
/// just taken the lock to write them.
fn wait_for_details(path: &Path) -> Option<Box<Holder>> {
    let start = std::time::Instant::now();
    loop {
        let holder = File::open(path)
            .and_then(|mut f| read_text(&mut f))
            .ok()
            .and_then(|t| toml::from_str(&t).ok());
        if holder.is_some() || start.elapsed() > DETAILS_WAIT {
            return holder.map(Box::new);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// This machine's name (Linux), or `unknown`.
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown".to_string())
}

/// `secs` after the Unix epoch as `YYYY-MM-DD HH:MM:SS UTC` (proleptic Gregorian calendar).
fn utc(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Howard Hinnant's civil_from_days, for days since 1970-01-01 (non-negative here).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch directory, removed when the returned guard drops.
    fn dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("firn-lock-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn dates_are_utc_calendar_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_735_689_599), "2024-12-31 23:59:59 UTC");
    }

    #[test]
    fn a_held_directory_is_refused_and_freed_on_drop() {
        let d = dir("held");
        let d = d.path().to_path_buf();
        let lock = OutLock::acquire(&d).unwrap();
        assert!(lock.took_over().is_none());
        let text = std::fs::read_to_string(lock.path()).unwrap();
        let holder: Holder = toml::from_str(&text).unwrap();
        assert_eq!(holder.pid, std::process::id());
        // A second open file description in this process does not share the lock.
        let e = OutLock::acquire(&d).unwrap_err().to_string();
        assert!(e.contains(&d.display().to_string()), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        assert!(e.contains("another --out"), "{e}");
        drop(lock);
        assert!(!d.join(LOCK_NAME).exists());
        assert!(OutLock::acquire(&d).is_ok());
    }

    #[test]
    fn a_dead_holders_file_is_taken_over_and_a_link_is_refused() {
        let d = dir("stale");
        let d = d.path().to_path_buf();
        let dead = Holder {
            pid: 4_000_000,
            host: "elsewhere".into(),
            started: utc(0),
            command: "firn run".into(),
        };
        std::fs::write(d.join(LOCK_NAME), toml::to_string(&dead).unwrap()).unwrap();
        let lock = OutLock::acquire(&d).unwrap();
        assert_eq!(lock.took_over(), Some(&Takeover::Holder(dead)));
        let note = lock.takeover_note().unwrap();
        assert!(note.contains("pid 4000000 on host elsewhere"), "{note}");
        drop(lock);
        std::fs::write(d.join(LOCK_NAME), "junk = [").unwrap();
        let lock = OutLock::acquire(&d).unwrap();
        assert_eq!(lock.took_over(), Some(&Takeover::Unreadable));
        drop(lock);
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink("/dev/null", d.join(LOCK_NAME)).unwrap();
            let e = OutLock::acquire(&d).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
    }
}
