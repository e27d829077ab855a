//! A whole checkpoint (one file, written by a one-process run or gathered on rank 0) resumed
//! by a distributed run: rank 0 alone reads and restores it, cuts the balanced partition of
//! the restored particles, and sends every other rank its share as packed particle records,
//! one rank at a time. No other rank reads the file or holds more than its share, and rank 0
//! holds the whole state once, as the run that wrote the file did.
//!
//! Every rank learns the outcome from rank 0, so all of them skip a damaged file together
//! (falling back to an older checkpoint) or stop with the same error.

use crate::run::RunError;
use firn_grid::BlockKey;
use firn_mpi::{Comm, Partition};
use firn_sim::{Part, PartSrc, Simulation, StateReader, StateWriter};
use std::path::Path;

/// What rank 0 found, as every rank learns it.
pub(crate) enum Outcome {
    /// Restored: this rank holds its share of the partition, which is returned; `frame` is the
    /// checkpoint's frame.
    Restored { frame: u32, part: Partition },
    /// The file does not read back intact (why): try an older checkpoint.
    Unreadable(String),
}

const RESTORED: u32 = 0;
const UNREADABLE: u32 = 1;
const OTHER_SCENE: u32 = 2;
const FAILED: u32 = 3;

/// Restore the whole checkpoint at `path` on every rank of `comm` (collective), each rank
/// keeping its share of the balanced partition of its particles.
pub(crate) fn restore<const D: usize>(
    sim: &mut Simulation<D>,
    path: &Path,
    scene_crc: u32,
    comm: &mut dyn Comm,
) -> Result<Outcome, RunError> {
    let bad = |reason: String| RunError::Resume {
        path: path.to_path_buf(),
        reason,
    };
    let verdict = if comm.rank() == 0 {
        read_on_root(sim, path, scene_crc, comm.size())
    } else {
        Vec::new()
    };
    let verdict = comm.all_gather(verdict).swap_remove(0);
    let mut r = StateReader::new(&verdict);
    let status = r.u32("status").map_err(&bad)?;
    let frame = r.u32("frame").map_err(&bad)?;
    let detail = r.str("detail").map_err(&bad)?;
    match status {
        RESTORED => {}
        UNREADABLE => return Ok(Outcome::Unreadable(detail)),
        OTHER_SCENE | FAILED => return Err(bad(detail)),
        other => return Err(bad(format!("rank 0 sent an unknown status {other}"))),
    }
    let cuts = (0..r.u32("cut count").map_err(&bad)?)
        .map(|_| r.u64("cut").map(BlockKey))
        .collect::<Result<Vec<_>, _>>()
        .map_err(&bad)?;
    let part = Partition::from_cuts(cuts).map_err(|e| bad(e.to_string()))?;
    let restored = if comm.rank() == 0 {
        send_shares(sim, &part, comm);
        sim.retain_owned(part.range(0)).map_err(|e| e.to_string())
    } else {
        receive_share(sim, comm)
    };
    // Only a malformed message can fail here; every rank stops with the first rank's reason.
    let reasons = comm.all_gather(restored.err().unwrap_or_default().into_bytes());
    if let Some(reason) = reasons.iter().find(|r| !r.is_empty()) {
        return Err(bad(String::from_utf8_lossy(reason).into_owned()));
    }
    Ok(Outcome::Restored { frame, part })
}

/// Rank 0: read, check and restore the file whole, and cut the partition for `ranks`; the
/// verdict every rank learns (status, frame, detail, cuts).
fn read_on_root<const D: usize>(
    sim: &mut Simulation<D>,
    path: &Path,
    scene_crc: u32,
    ranks: usize,
) -> Vec<u8> {
    let mut w = StateWriter::default();
    let mut say = |status: u32, frame: u32, detail: &str| {
        w.u32(status);
        w.u32(frame);
        w.str(detail);
    };
    let ck = match crate::checkpoint::read(path) {
        Ok(ck) => ck,
        Err(reason) => {
            say(UNREADABLE, 0, &reason);
            return w.bytes;
        }
    };
    if ck.scene_crc != scene_crc {
        say(OTHER_SCENE, ck.frame, crate::resume::OTHER_SCENE);
        return w.bytes;
    }
    let restored = sim.restore_state(&ck.state).map_err(|e| e.to_string());
    drop(ck.state);
    let part = restored.and_then(|()| {
        sim.sort_particles();
        Partition::of_bodies(sim.bodies(), ranks).map_err(|e| e.to_string())
    });
    match part {
        Err(reason) => say(FAILED, ck.frame, &reason),
        Ok(part) => {
            say(RESTORED, ck.frame, "");
            w.u32(part.cuts().len() as u32);
            for c in part.cuts() {
                w.u64(c.0);
            }
        }
    }
    w.bytes
}

/// Rank 0: send each other rank its share of `sim` (binned and sorted) under `part`, one
/// rank per exchange so that at most one share is packed at a time.
fn send_shares<const D: usize>(sim: &Simulation<D>, part: &Partition, comm: &mut dyn Comm) {
    let clock = sim.save_clock();
    for r in 1..comm.size() {
        let own = part.range(r);
        let mut w = StateWriter::default();
        w.blob(&clock);
        w.u32(sim.bodies().len() as u32);
        let mut records = Vec::new();
        for b in sim.bodies() {
            records.clear();
            let blocks: Vec<(BlockKey, &[u32])> = b
                .block_keys()
                .iter()
                .zip(b.block_starts().windows(2))
                .filter(|(k, _)| own.owns(**k))
                .map(|(&k, s)| (k, s))
                .collect();
            w.u32(blocks.len() as u32);
            for (k, s) in blocks {
                w.u64(k.0);
                w.u32(s[1] - s[0]);
                b.pack(s[0] as usize, s[1] as usize, &mut records);
            }
            w.blob(&records);
        }
        comm.exchange(vec![(r, w.bytes)]);
    }
}

/// Any rank but 0: receive this rank's share from rank 0 and restore it.
fn receive_share<const D: usize>(
    sim: &mut Simulation<D>,
    comm: &mut dyn Comm,
) -> Result<(), String> {
    let mut share = None;
    for r in 1..comm.size() {
        let got = comm.exchange(Vec::new());
        if r == comm.rank() {
            share = got.into_iter().find(|(from, _)| *from == 0).map(|m| m.1);
        }
    }
    let share = share.ok_or("rank 0 sent no particles")?;
    let mut r = StateReader::new(&share);
    let clock = r.blob("clock")?;
    let bodies = r.u32("body count")? as usize;
    if bodies != sim.bodies().len() {
        return Err(format!(
            "{bodies} bodies sent; the scene has {}",
            sim.bodies().len()
        ));
    }
    let mut parts = Vec::with_capacity(bodies);
    for b in sim.bodies() {
        let blocks = (0..r.u32("block count")?)
            .map(|_| Ok((BlockKey(r.u64("block key")?), r.u32("block particles")?)))
            .collect::<Result<Vec<_>, String>>()?;
        let records = r.blob("particle records")?;
        let rec = b.record_bytes();
        let mut at = 0usize;
        let mut body = Vec::with_capacity(blocks.len());
        for (key, count) in blocks {
            let end = at
                .checked_add(count as usize * rec)
                .filter(|&e| e <= records.len())
                .ok_or_else(|| format!("body `{}`: records shorter than its blocks", b.name()))?;
            body.push(Part {
                key,
                count,
                src: PartSrc::Packed(&records[at..end]),
            });
            at = end;
        }
        if at != records.len() {
            return Err(format!(
                "body `{}`: records longer than its blocks",
                b.name()
            ));
        }
        parts.push(body);
    }
    if !r.is_done() {
        return Err("trailing bytes after the particles".into());
    }
    sim.restore_parts(clock, &parts).map_err(|e| e.to_string())
}
