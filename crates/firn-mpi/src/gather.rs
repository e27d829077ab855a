//! Gathering a distributed run onto rank 0: every rank's particles, in binned order, put into
//! a simulation of the whole scene, so rank 0 writes the same files as a one-process run.

use crate::comm::Comm;
use crate::wire::{Reader, Writer};
use firn_grid::BlockKey;
use firn_sim::{Part, PartSrc, SimError, Simulation};

/// Gather the particles of every rank into `whole` on rank 0 (`whole` is ignored elsewhere
/// and may be `None` there). Collective. `whole` must be built from the same scene; it gets
/// the particles in the one-process binned order and `sim`'s clock.
pub fn gather_to_root<const D: usize, C: Comm + ?Sized>(
    comm: &mut C,
    sim: &mut Simulation<D>,
    whole: Option<&mut Simulation<D>>,
) -> Result<(), SimError> {
    sim.sort_particles();
    let mut w = Writer::default();
    for b in sim.bodies() {
        let (keys, starts) = (b.block_keys(), b.block_starts());
        w.u32(keys.len() as u32);
        for (k, s) in keys.iter().zip(starts.windows(2)) {
            w.u64(k.0);
            w.u32(s[1] - s[0]);
        }
        b.pack(0, b.len(), &mut w.0);
    }
    let me = comm.rank();
    let mine = w.0;
    let got = if me == 0 {
        comm.exchange(Vec::new())
    } else {
        comm.exchange(vec![(0, mine.clone())]);
        Vec::new()
    };
    let Some(whole) = whole.filter(|_| me == 0) else {
        return Ok(());
    };
    // Messages in rank order, rank 0's own first.
    let mut msgs: Vec<&[u8]> = vec![&mine];
    msgs.extend(got.iter().map(|(_, m)| m.as_slice()));
    let mut readers: Vec<Reader<'_>> = msgs.iter().map(|m| Reader::new(m)).collect();
    for b in whole.bodies_mut() {
        let rec = b.record_bytes();
        let mut parts: Vec<Part<'_>> = Vec::new();
        for r in readers.iter_mut() {
            let nb = r.u32() as usize;
            let heads: Vec<(BlockKey, u32)> =
                (0..nb).map(|_| (BlockKey(r.u64()), r.u32())).collect();
            let total: usize = heads.iter().map(|h| h.1 as usize).sum();
            let mut bytes = r.take(total * rec);
            for (key, count) in heads {
                let (now, rest) = bytes.split_at(count as usize * rec);
                bytes = rest;
                parts.push(Part {
                    key,
                    count,
                    src: PartSrc::Packed(now),
                });
            }
        }
        b.assemble(&parts)
            .map_err(|reason| SimError::Restore { reason })?;
    }
    whole.copy_clock_from(sim);
    Ok(())
}
