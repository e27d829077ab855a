//! The output directory of `firn run`: created and locked ([`crate::lock`]) before anything
//! in it is cleaned up or written, and what it holds when a write fails.

use crate::claim::{Claim, claim};
use crate::lock::{LockError, OutLock};
use crate::run::RunError;
use firn_mpi::Comm;
use std::path::Path;

/// The writer (one process, or rank 0) creates `out`, locks it ([`crate::lock`]) before
/// anything is cleaned up or written, and claims it for the run's scene ([`crate::claim`]).
/// Collective in a distributed run: when rank 0 is refused, every
/// rank fails with rank 0's message.
pub(crate) fn lock_out(
    out: &Path,
    how: &Claim,
    comm: Option<&mut (dyn Comm + 'static)>,
) -> Result<Option<OutLock>, RunError> {
    let writes = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let mine = writes.then(|| -> Result<OutLock, RunError> {
        create_dirs(out)?;
        let lock = OutLock::acquire(out)?;
        if let Some(note) = lock.takeover_note() {
            eprintln!("note: {note}");
        }
        claim(out, how)?;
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

/// What a run has on disk: the newest complete frame and the newest checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Written {
    /// The newest frame whose files are all written (`None`: not even frame 0).
    pub frame: Option<u32>,
    /// The newest checkpoint written or resumed from.
    pub checkpoint: Option<u32>,
}

impl Written {
    /// Which frames of `out` are complete and how to continue, for an error message.
    pub fn describe(&self, out: &Path) -> String {
        let out = out.display();
        let frames = match self.frame {
            None => format!("no frame is complete in {out}"),
            Some(0) => format!("frame 0 is written in {out}"),
            Some(f) => format!("frames 0..={f} are written in {out}"),
        };
        let next = match self.checkpoint {
            Some(c) => format!(
                "the newest checkpoint is frame {c}; rerun with --resume to continue from it"
            ),
            None => "there is no checkpoint yet; a rerun starts from frame 0".to_string(),
        };
        format!("{frames}; {next}")
    }

    /// What the output holds once `frame` (and its checkpoint, with `checkpoint`) is written.
    pub(crate) fn after(self, frame: u32, checkpoint: bool) -> Written {
        Written {
            frame: Some(frame),
            checkpoint: if checkpoint {
                Some(frame)
            } else {
                self.checkpoint
            },
        }
    }
}

/// How far writing a frame got before it failed.
pub(crate) enum Unwritten {
    /// A file of the frame itself failed.
    Frame(RunError),
    /// The checkpoint failed, after every file of the frame was written.
    Checkpoint(RunError),
}

impl Unwritten {
    /// The error of a run whose output held `before` when writing `frame` failed.
    pub(crate) fn error(self, before: Written, frame: u32, out: &Path) -> RunError {
        let (source, written) = match self {
            Unwritten::Frame(e) => (e, before),
            Unwritten::Checkpoint(e) => (e, before.after(frame, false)),
        };
        RunError::Write {
            source: Box::new(source),
            written,
            out: out.to_path_buf(),
        }
    }
}
