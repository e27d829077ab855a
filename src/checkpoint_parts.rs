//! Checkpoints of runs too large to gather (`firn run --parts` under `mpirun`): every rank
//! writes its own particles, rank 0 a manifest, and a run resumes from them at any rank count,
//! each rank reading only the parts that hold particles it owns.
//!
//! Files in `DIR/checkpoint/`, `NNNN` the frame:
//!
//! * `checkpoint_NNNN.part_RRRR.firnckpt`: rank `R`'s particles in the checkpoint container
//!   ([`checkpoint::encode`], so checksummed and versioned alike). Its state is the body count
//!   (`u32`) and per body a length-prefixed run of packed particle records
//!   ([`firn_sim::migrate`]: every bit of a particle, id included) in binned order.
//! * `checkpoint_NNNN.parts`: the manifest, in the same container. Its state is the rank count
//!   (`u32`); per part its file length (`u64`) and checksum (`u32`, the container's last word);
//!   the clock ([`Simulation::save_clock`], length-prefixed); the body count, and per body its
//!   name, model, record bytes (`u32`) and, per part, its block table: the block count (`u32`)
//!   and each block's key (`u64`) and particle count (`u32`), in key order.
//!
//! Rank 0 writes the manifest only once every part is on disk, so a set without a manifest is
//! not a checkpoint (and is removed with the older sets). The parts of ranks `0, 1, ..` hold
//! contiguous, ascending ranges of block keys, so their records, body by body and in rank
//! order, are the one-process binned order: a set restores to exactly the state a whole
//! checkpoint of the same frame holds, at any rank count, one process included.

use crate::checkpoint::{self, Checkpoint};
use crate::run::RunError;
use firn_grid::BlockKey;
use firn_mpi::partition::{cost_per_particle, merge_weights};
use firn_mpi::{Comm, Partition};
use firn_sim::{Part, PartSrc, Simulation, StateReader, StateWriter};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Path of rank `rank`'s part of the checkpoint taken after `frame`.
pub fn part_path(out: &Path, frame: u32, rank: usize) -> PathBuf {
    checkpoint::checkpoint_dir(out).join(format!(
        "checkpoint_{frame:04}.part_{rank:04}.{}",
        checkpoint::EXT
    ))
}

/// Path of the manifest of the checkpoint parts taken after `frame`.
pub fn manifest_path(out: &Path, frame: u32) -> PathBuf {
    checkpoint::checkpoint_dir(out).join(format!("checkpoint_{frame:04}.{MANIFEST_EXT}"))
}

/// Extension of a part set's manifest.
pub const MANIFEST_EXT: &str = "parts";

/// One part file as the manifest records it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PartFile {
    /// File length in bytes.
    pub len: u64,
    /// The container's checksum (its last four bytes).
    pub crc: u32,
}

/// Key and particle count of each block of a body in one part, in key order.
pub type Blocks = Vec<(BlockKey, u32)>;

/// One body's block tables.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BodyTable {
    /// Body name.
    pub name: String,
    /// Model name.
    pub model: String,
    /// Bytes of one packed particle record.
    pub record: u32,
    /// `blocks[part]`: key and particle count of each block of the body in that part, in key
    /// order.
    pub blocks: Vec<Blocks>,
}

/// A part set's manifest.
#[derive(Clone, Debug, PartialEq)]
pub struct Manifest {
    /// The last frame written before the snapshot.
    pub frame: u32,
    /// CRC-32 of the scene text it was written for.
    pub scene_crc: u32,
    /// The simulation state without particles ([`Simulation::save_clock`]).
    pub clock: Vec<u8>,
    /// The parts, in rank order.
    pub parts: Vec<PartFile>,
    /// Per body, its block tables.
    pub bodies: Vec<BodyTable>,
}

/// This rank's part payload: per body its packed records in binned order.
fn payload<const D: usize>(sim: &Simulation<D>) -> Vec<u8> {
    let mut w = StateWriter::default();
    w.u32(sim.bodies().len() as u32);
    let mut records = Vec::new();
    for b in sim.bodies() {
        records.clear();
        b.pack(0, b.len(), &mut records);
        w.blob(&records);
    }
    w.bytes
}

/// What a rank tells rank 0 of its part: whether it is written, its length and checksum,
/// and per body the block table.
fn table<const D: usize>(sim: &Simulation<D>, written: Option<PartFile>) -> Vec<u8> {
    let mut w = StateWriter::default();
    let f = written.unwrap_or(PartFile { len: 0, crc: 0 });
    w.u32(u32::from(written.is_some()));
    w.u64(f.len);
    w.u32(f.crc);
    w.u32(sim.bodies().len() as u32);
    for b in sim.bodies() {
        w.str(b.name());
        w.str(b.model_name());
        w.u32(b.record_bytes() as u32);
        w.u32(b.block_keys().len() as u32);
        for (k, s) in b.block_keys().iter().zip(b.block_starts().windows(2)) {
            w.u64(k.0);
            w.u32(s[1] - s[0]);
        }
    }
    w.bytes
}

/// The manifest from every rank's [`table`], or `None` when a rank's part is not written.
fn from_tables(
    frame: u32,
    scene_crc: u32,
    clock: Vec<u8>,
    tables: &[Vec<u8>],
) -> Result<Option<Manifest>, String> {
    let mut m = Manifest {
        frame,
        scene_crc,
        clock,
        parts: Vec::with_capacity(tables.len()),
        bodies: Vec::new(),
    };
    for (rank, t) in tables.iter().enumerate() {
        let mut r = StateReader::new(t);
        let written = r.u32("written")? == 1;
        let f = PartFile {
            len: r.u64("length")?,
            crc: r.u32("checksum")?,
        };
        if !written {
            return Ok(None);
        }
        m.parts.push(f);
        let bodies = r.u32("body count")? as usize;
        for b in 0..bodies {
            let (name, model, record) = (r.str("name")?, r.str("model")?, r.u32("record")?);
            if rank == 0 {
                m.bodies.push(BodyTable {
                    name,
                    model,
                    record,
                    blocks: Vec::with_capacity(tables.len()),
                });
            }
            let body = m
                .bodies
                .get_mut(b)
                .ok_or_else(|| format!("rank {rank} has more bodies than rank 0"))?;
            read_blocks(&mut r, &mut body.blocks)?;
        }
    }
    Ok(Some(m))
}

fn read_blocks(r: &mut StateReader<'_>, out: &mut Vec<Blocks>) -> Result<(), String> {
    let n = r.u32("block count")? as usize;
    let mut blocks = Vec::with_capacity(n.min(1 << 20));
    for _ in 0..n {
        blocks.push((BlockKey(r.u64("block key")?), r.u32("block count")?));
    }
    out.push(blocks);
    Ok(())
}

fn encode_manifest(m: &Manifest) -> Vec<u8> {
    let mut w = StateWriter::default();
    w.u32(m.parts.len() as u32);
    for p in &m.parts {
        w.u64(p.len);
        w.u32(p.crc);
    }
    w.blob(&m.clock);
    w.u32(m.bodies.len() as u32);
    for b in &m.bodies {
        w.str(&b.name);
        w.str(&b.model);
        w.u32(b.record);
        for blocks in &b.blocks {
            w.u32(blocks.len() as u32);
            for (k, c) in blocks {
                w.u64(k.0);
                w.u32(*c);
            }
        }
    }
    checkpoint::encode(&Checkpoint {
        frame: m.frame,
        scene_crc: m.scene_crc,
        state: w.bytes,
    })
}

/// Read and verify the manifest at `path` (container, checksum and layout; the parts are
/// checked by [`check_parts`]).
pub fn read_manifest(path: &Path) -> Result<Manifest, String> {
    let ck = checkpoint::read(path)?;
    let mut r = StateReader::new(&ck.state);
    let ranks = r.u32("part count")? as usize;
    if ranks == 0 {
        return Err("a manifest of no parts".into());
    }
    let mut parts = Vec::with_capacity(ranks.min(1 << 20));
    for _ in 0..ranks {
        parts.push(PartFile {
            len: r.u64("part length")?,
            crc: r.u32("part checksum")?,
        });
    }
    let clock = r.blob("clock")?.to_vec();
    let n = r.u32("body count")? as usize;
    let mut bodies = Vec::with_capacity(n.min(1 << 16));
    for _ in 0..n {
        let mut b = BodyTable {
            name: r.str("body name")?,
            model: r.str("model name")?,
            record: r.u32("record bytes")?,
            blocks: Vec::with_capacity(ranks.min(1 << 20)),
        };
        for _ in 0..ranks {
            read_blocks(&mut r, &mut b.blocks)?;
        }
        bodies.push(b);
    }
    if !r.is_done() {
        return Err("trailing bytes after the last body".into());
    }
    Ok(Manifest {
        frame: ck.frame,
        scene_crc: ck.scene_crc,
        clock,
        parts,
        bodies,
    })
}

/// Every part of `m` is on disk with the length and checksum the manifest records (reads
/// each part's last four bytes only; a rank verifies a part's whole checksum when it reads it).
pub fn check_parts(out: &Path, m: &Manifest) -> Result<(), String> {
    for (rank, p) in m.parts.iter().enumerate() {
        let path = part_path(out, m.frame, rank);
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        let cannot = |e: std::io::Error| format!("part {name}: {e}");
        let mut f = std::fs::File::open(&path).map_err(cannot)?;
        let len = f.metadata().map_err(cannot)?.len();
        if len != p.len || len < 4 {
            return Err(format!(
                "part {name} is {len} bytes; the manifest says {}",
                p.len
            ));
        }
        let mut crc = [0u8; 4];
        f.seek(SeekFrom::End(-4)).map_err(cannot)?;
        f.read_exact(&mut crc).map_err(cannot)?;
        if u32::from_le_bytes(crc) != p.crc {
            return Err(format!(
                "part {name} is not the one the manifest lists (checksum differs)"
            ));
        }
    }
    Ok(())
}

/// Write this rank's part of the checkpoint after `frame`; rank 0 then writes the manifest
/// (once every part is written) and removes the older checkpoints beyond
/// [`checkpoint::KEEP`]. Collective. Returns the files this rank wrote.
pub fn write<const D: usize>(
    comm: &mut dyn Comm,
    sim: &mut Simulation<D>,
    out: &Path,
    frame: u32,
    scene_crc: u32,
) -> Result<Vec<PathBuf>, RunError> {
    sim.sort_particles();
    let path = part_path(out, frame, comm.rank());
    let bytes = checkpoint::encode(&Checkpoint {
        frame,
        scene_crc,
        state: payload(sim),
    });
    let crc = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().unwrap_or_default());
    let written = std::fs::create_dir_all(checkpoint::checkpoint_dir(out))
        .map_err(|source| firn_io::IoError::Write {
            path: path.clone(),
            source,
        })
        .and_then(|()| firn_io::write_atomic(&path, &bytes));
    let file = PartFile {
        len: bytes.len() as u64,
        crc,
    };
    drop(bytes);
    let tables = comm.all_gather(table(sim, written.is_ok().then_some(file)));
    written?;
    if comm.rank() != 0 {
        return Ok(vec![path]);
    }
    let bad = |reason: String| RunError::Resume {
        path: manifest_path(out, frame),
        reason,
    };
    let Some(m) = from_tables(frame, scene_crc, sim.save_clock(), &tables).map_err(bad)? else {
        // Another rank failed; it reports why, and no manifest makes this set a checkpoint.
        return Ok(vec![path]);
    };
    let mpath = manifest_path(out, frame);
    firn_io::write_atomic(&mpath, &encode_manifest(&m))?;
    checkpoint::prune(out, frame);
    Ok(vec![path, mpath])
}

/// Restore the part set `m` of `out` into `sim` (built from the same scene) as rank `rank` of
/// `ranks`: the balanced partition of the manifest's blocks for `ranks` ranks, and this rank's
/// particles under it, read from the parts that hold them. Returns the partition.
pub fn restore<const D: usize>(
    sim: &mut Simulation<D>,
    out: &Path,
    m: &Manifest,
    (rank, ranks): (usize, usize),
) -> Result<Partition, RunError> {
    let bad_manifest = |reason: String| RunError::Resume {
        path: manifest_path(out, m.frame),
        reason,
    };
    if m.bodies.len() != sim.bodies().len() {
        return Err(bad_manifest(format!(
            "it has {} bodies and the scene {}",
            m.bodies.len(),
            sim.bodies().len()
        )));
    }
    for (t, b) in m.bodies.iter().zip(sim.bodies()) {
        if t.name != b.name() || t.model != b.model_name() || t.record as usize != b.record_bytes()
        {
            return Err(bad_manifest(format!(
                "it holds body `{}` ({}, {}-byte records) where the scene has `{}` ({}, {})",
                t.name,
                t.model,
                t.record,
                b.name(),
                b.model_name(),
                b.record_bytes()
            )));
        }
    }
    let weights = merge_weights(
        m.bodies
            .iter()
            .flat_map(|t| {
                let cost = cost_per_particle(&t.model);
                t.blocks
                    .iter()
                    .flatten()
                    .map(move |&(k, c)| (k, c as u64 * cost))
            })
            .collect(),
    );
    let part = Partition::balanced(&weights, ranks).map_err(|e| bad_manifest(e.to_string()))?;
    let own = part.range(rank);
    // Per body: this rank's blocks and their records, gathered part by part.
    let mut mine: Vec<(Blocks, Vec<u8>)> = vec![Default::default(); m.bodies.len()];
    for p in 0..m.parts.len() {
        if !m
            .bodies
            .iter()
            .any(|t| t.blocks[p].iter().any(|b| own.owns(b.0)))
        {
            continue;
        }
        let path = part_path(out, m.frame, p);
        let bad = |reason: String| RunError::Resume {
            path: path.clone(),
            reason,
        };
        let ck = checkpoint::read(&path).map_err(bad)?;
        if (ck.frame, ck.scene_crc) != (m.frame, m.scene_crc) {
            return Err(bad(
                "it belongs to another checkpoint than its manifest".into()
            ));
        }
        let mut r = StateReader::new(&ck.state);
        let bodies = r.u32("body count").map_err(bad)? as usize;
        if bodies != m.bodies.len() {
            return Err(bad(format!(
                "{bodies} bodies; the manifest has {}",
                m.bodies.len()
            )));
        }
        for (t, (keys, bytes)) in m.bodies.iter().zip(mine.iter_mut()) {
            let records = r.blob("particle records").map_err(bad)?;
            let rec = t.record as usize;
            let total = t.blocks[p]
                .iter()
                .try_fold(0usize, |n, b| n.checked_add(b.1 as usize));
            let total = total.unwrap_or(usize::MAX);
            if total.checked_mul(rec) != Some(records.len()) {
                return Err(bad(format!(
                    "body `{}`: {} bytes of records; the manifest says {total} particles of {rec} bytes",
                    t.name,
                    records.len()
                )));
            }
            let mut at = 0;
            for &(key, count) in &t.blocks[p] {
                let end = at + count as usize * rec;
                if own.owns(key) {
                    keys.push((key, count));
                    bytes.extend_from_slice(&records[at..end]);
                }
                at = end;
            }
        }
    }
    let parts: Vec<Vec<Part<'_>>> = mine
        .iter()
        .zip(&m.bodies)
        .map(|((keys, bytes), t)| {
            let mut at = 0;
            keys.iter()
                .map(|&(key, count)| {
                    let end = at + count as usize * t.record as usize;
                    let src = PartSrc::Packed(&bytes[at..end]);
                    at = end;
                    Part { key, count, src }
                })
                .collect()
        })
        .collect();
    sim.restore_parts(&m.clock, &parts)
        .map_err(|e| bad_manifest(e.to_string()))?;
    Ok(part)
}
