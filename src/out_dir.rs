//! The output directory of `firn run`: created and locked ([`crate::lock`]) before anything
//! in it is cleaned up or written.

use crate::lock::{LockError, OutLock};
use crate::run::RunError;
use firn_mpi::Comm;
use std::path::Path;

/// The writer (one process, or rank 0) creates `out` and locks it ([`crate::lock`]) before
/// anything is cleaned up or written. Collective in a distributed run: when rank 0 is refused,
/// every rank fails with rank 0's message.
pub(crate) fn lock_out(
    out: &Path,
    comm: Option<&mut (dyn Comm + 'static)>,
) -> Result<Option<OutLock>, RunError> {
    let writes = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let mine = writes.then(|| -> Result<OutLock, RunError> {
        create_dirs(out)?;
        let lock = OutLock::acquire(out)?;
        if let Some(note) = lock.takeover_note() {
            eprintln!("note: {note}");
        }
        Ok(lock)
    });
    let Some(comm) = comm else {
        return mine.transpose();
    };
    let reason = match &mine {
        Some(Err(e)) => e.to_string(),
        _ => String::new(),
    };
    let verdict = comm
        .all_gather(reason.into_bytes())
        .into_iter()
        .next()
        .unwrap_or_default();
    match mine {
        Some(lock) => lock.map(Some),
        None if verdict.is_empty() => Ok(None),
        None => Err(LockError::Rank0(String::from_utf8_lossy(&verdict).into_owned()).into()),
    }
}

/// Create `dir` and its missing parents; the error names the one that could not be created.
pub(crate) fn create_dirs(dir: &Path) -> Result<(), RunError> {
    if dir.is_dir() {
        return Ok(());
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        create_dirs(parent)?;
    }
    match std::fs::create_dir(dir) {
        Err(e) if !(e.kind() == std::io::ErrorKind::AlreadyExists && dir.is_dir()) => {
            Err(RunError::OutDir {
                path: dir.to_path_buf(),
                source: e,
            })
        }
        _ => Ok(()),
    }
}
