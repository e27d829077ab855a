//! `firn run --resume`: restore the newest checkpoint that reads back intact, whole or as a
//! part set, falling back to older ones.

use crate::checkpoint;
use crate::resume_whole::Outcome;
use crate::run::RunError;
use firn_mpi::{Comm, CommExt, Partition};
use firn_scene::BuiltScene;
use std::path::Path;

/// Why a checkpoint of another scene is refused.
pub(crate) const OTHER_SCENE: &str = "it was written for a different scene file (the scene \
    text changed); rerun without --resume, or resume with the original scene";

fn resuming(path: &Path, frame: u32, time: f64) {
    eprintln!(
        "resuming from {} (frame {frame}, t = {time:.6} s)",
        path.display()
    );
}

/// Restore the newest valid checkpoint of `out`; returns its frame, or `None` when there is
/// none (the run starts from frame 0). Corrupt checkpoints are named on stderr and skipped.
/// In one process a whole checkpoint is restored whole. In a distributed run (collective)
/// rank 0 alone reads a whole checkpoint and sends every rank its share
/// ([`crate::resume_whole`]), and a part set is restored as this rank's share of its balanced
/// partition; either way the partition is returned and the ranks agree on whether it worked.
#[allow(clippy::type_complexity)] // the frame, and the partition of a part set
pub(crate) fn resume<const D: usize>(
    b: &mut BuiltScene<D>,
    out: &Path,
    scene_crc: u32,
    comm: Option<&mut (dyn Comm + 'static)>,
) -> Result<Option<(u32, Option<Partition>)>, RunError> {
    let say = comm.as_ref().is_none_or(|c| c.rank() == 0);
    let at = comm.as_ref().map_or((0, 1), |c| (c.rank(), c.size()));
    let mut comm = comm;
    // A part set that failed to restore leaves the simulation unusable: if no older
    // checkpoint restores either, the run stops with that failure instead of frame 0.
    let mut failure = None;
    for c in checkpoint::candidates(out) {
        let skip = |reason: &dyn std::fmt::Display| {
            eprintln!(
                "warning: skipping checkpoint {}: {reason}",
                c.path.display()
            )
        };
        if let Some(comm) = comm.as_mut().filter(|comm| comm.size() > 1 && !c.parts) {
            match crate::resume_whole::restore(&mut b.sim, &c.path, scene_crc, &mut **comm)? {
                Outcome::Unreadable(reason) => {
                    say.then(|| skip(&reason));
                    continue;
                }
                Outcome::Restored { frame, part } => {
                    if say {
                        resuming(&c.path, frame, b.sim.time());
                    }
                    return Ok(Some((frame, Some(part))));
                }
            }
        }
        let found = match checkpoint::load(out, &c) {
            Ok(found) => found,
            Err(reason) => {
                say.then(|| skip(&reason));
                continue;
            }
        };
        if found.scene_crc() != scene_crc {
            return Err(RunError::Resume {
                path: c.path,
                reason: OTHER_SCENE.into(),
            });
        }
        let part = match &found {
            checkpoint::Found::Whole(ck) => {
                b.sim
                    .restore_state(&ck.state)
                    .map_err(|e| RunError::Resume {
                        path: c.path.clone(),
                        reason: e.to_string(),
                    })?;
                None
            }
            checkpoint::Found::Parts(m) => {
                // A part only the ranks that read it can find damaged: they agree, and all
                // fall back to the next older checkpoint.
                let restored = crate::checkpoint_parts::restore(&mut b.sim, out, m, at);
                let failed = match comm.as_mut() {
                    Some(comm) => comm.any(restored.is_err()),
                    None => restored.is_err(),
                };
                match restored {
                    Err(e) => {
                        skip(&e);
                        failure = Some(e);
                        continue;
                    }
                    Ok(_) if failed => {
                        failure = Some(RunError::Peer { frame: m.frame });
                        continue;
                    }
                    Ok(part) => Some(part),
                }
            }
        };
        if say {
            resuming(&c.path, found.frame(), b.sim.time());
        }
        return Ok(Some((found.frame(), part)));
    }
    if let Some(e) = failure {
        return Err(e);
    }
    if say {
        eprintln!(
            "note: no valid checkpoint in {}; starting from frame 0",
            checkpoint::checkpoint_dir(out).display()
        );
    }
    Ok(None)
}
