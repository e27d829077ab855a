//! The distributed halo: ghost sums folded in the one-process order, velocities back to the
//! ghosts, faults agreed, and particles migrated with an order-preserving merge.
//!
//! The exact ghost-sum rule (measured in `../shared/MPI.md`): a grid block `G` sums its
//! sources in (source key, body) order, and the sources of lower keys live on lower ranks. The
//! rank that owns `G - (1, .., 1)`, the lowest key any source of `G` can have, sends its
//! partial sum (its contributions are the first ones of the fold); every other rank sends its
//! raw tile octants; the owner starts from the partial sum, adds the raw octants in sender
//! order, then its own sources. That is the one-process sequence of float additions.

use crate::comm::{Comm, CommExt};
use crate::partition::{Partition, block_weights, cost_per_particle, imbalance, merge_weights};
use crate::wire::{Reader, Writer};
use firn_grid::{BlockKey, Channels, Ownership, SparseGrid, Tiles};
use firn_sim::{AnyBody, Candidate, Halo, Part, PartSrc, SimError, Simulation};
use std::time::{Duration, Instant};

/// When to re-partition.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rebalance {
    /// Keep the first partition.
    Never,
    /// Re-partition after every step (tests the migration; costly).
    EveryStep,
    /// At a [`DistributedHalo::rebalance`] call (once per frame), re-partition when max/mean
    /// load exceeds `max_imbalance` and the new cut would lower it by at least 10%
    /// (hysteresis: a partition that is as good as it gets is not redone every frame).
    Threshold {
        /// Max over mean load that triggers it (e.g. 1.2).
        max_imbalance: f64,
    },
}

/// Time and traffic of the halo on this rank, for scaling reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct HaloStats {
    /// Time in the P2G ghost exchange and fold.
    pub p2g: Duration,
    /// Time in the velocity exchange.
    pub velocities: Duration,
    /// Time in reductions (time step, faults).
    pub reduce: Duration,
    /// Time in particle migration and re-partitioning.
    pub migrate: Duration,
    /// Particles sent to other ranks.
    pub migrated: u64,
    /// Ghost blocks sent (summed over steps).
    pub ghost_blocks: u64,
    /// Re-partitions done.
    pub repartitions: u64,
}

/// The [`Halo`] of one rank of a distributed run.
pub struct DistributedHalo<C: Comm> {
    comm: C,
    part: Partition,
    policy: Rebalance,
    /// This step's ghost blocks, per owner (ascending): slots in the order they were sent.
    ghosts: Vec<(usize, Vec<u32>)>,
    /// This step's owned blocks that lower ranks wrote into, per sender: slots to answer.
    replies: Vec<(usize, Vec<u32>)>,
    /// What the next [`Halo::transfer`] sends.
    pending: Pending,
    /// What the last [`Halo::transfer`] received, by source rank.
    arrived: Vec<(usize, Vec<u8>)>,
    /// Whether the step's independent work runs during transfers ([`Halo::overlaps`]).
    overlap: bool,
    stats: HaloStats,
}

/// The messages a `post_*` hook prepared for the next [`Halo::transfer`].
enum Pending {
    /// Nothing to send.
    Nothing,
    /// Ghost-block contributions, per owner (a sparse exchange: senders are not known).
    P2g(Vec<(usize, Vec<u8>)>),
    /// Velocities for the ranks whose ghosts they are; one message comes back from each
    /// owner of this rank's ghosts.
    Velocities(Vec<(usize, Vec<u8>)>),
}

impl<C: Comm> DistributedHalo<C> {
    /// The halo of rank `comm.rank()` under `part`; keeps only this rank's particles of `sim`
    /// (which holds the whole scene, or a whole restored state).
    pub fn new<const D: usize>(
        comm: C,
        part: Partition,
        policy: Rebalance,
        sim: &mut Simulation<D>,
    ) -> Result<Self, SimError> {
        assert_eq!(part.ranks(), comm.size(), "one partition range per rank");
        sim.retain_owned(part.range(comm.rank()))?;
        Ok(DistributedHalo {
            comm,
            part,
            policy,
            ghosts: Vec::new(),
            replies: Vec::new(),
            pending: Pending::Nothing,
            arrived: Vec::new(),
            overlap: true,
            stats: HaloStats::default(),
        })
    }

    /// The balanced partition of the scene `sim` holds whole, for `comm`'s ranks; computed
    /// from the particles alone, so every rank finds the same one without messages.
    pub fn balanced<const D: usize>(
        comm: C,
        policy: Rebalance,
        sim: &mut Simulation<D>,
    ) -> Result<Self, SimError> {
        sim.bin();
        let part =
            Partition::of_bodies(sim.bodies(), comm.size()).map_err(|e| SimError::Restore {
                reason: e.to_string(),
            })?;
        Self::new(comm, part, policy, sim)
    }

    /// Whether each step runs the work that needs nothing from other ranks while its halo
    /// messages travel (on by default; off, the step waits for them first). Either way the
    /// bits are the same.
    pub fn set_overlap(&mut self, on: bool) {
        self.overlap = on;
    }

    /// The communicator.
    pub fn comm(&mut self) -> &mut C {
        &mut self.comm
    }

    /// This rank.
    pub fn partition_rank(&self) -> usize {
        self.comm.rank()
    }

    /// The current partition.
    pub fn partition(&self) -> &Partition {
        &self.part
    }

    /// Time and traffic so far.
    pub fn stats(&self) -> HaloStats {
        self.stats
    }

    /// This rank's work: particles times their model's cost.
    fn load<const D: usize>(bodies: &[AnyBody<D>]) -> u64 {
        bodies
            .iter()
            .map(|b| b.len() as u64 * cost_per_particle(b.model_name()))
            .sum()
    }

    /// Max over mean load of the ranks (one all-gather of integers).
    pub fn imbalance<const D: usize>(&mut self, bodies: &[AnyBody<D>]) -> f64 {
        let loads: Vec<u64> = self
            .comm
            .all_gather_u64(&[Self::load(bodies)])
            .into_iter()
            .map(|v| v.first().copied().unwrap_or(0))
            .collect();
        imbalance(&loads)
    }

    /// Re-partition if the policy asks for it (or `force`); returns whether it did. Collective.
    pub fn rebalance<const D: usize>(&mut self, bodies: &mut [AnyBody<D>], force: bool) -> bool {
        let t0 = Instant::now();
        let threshold = match self.policy {
            Rebalance::Threshold { max_imbalance } => Some(max_imbalance),
            _ => None,
        };
        if !force && threshold.is_none() {
            return false;
        }
        let now = self.imbalance(bodies);
        if !force && threshold.is_some_and(|t| now <= t) {
            return false;
        }
        // Every rank's block weights, merged by key: before migration (`Rebalance::EveryStep`)
        // a rank still holds the particles that left its range in this step, so the ranks'
        // lists, joined in rank order, are neither sorted nor free of repeated keys.
        let mine: Vec<u64> = block_weights(bodies)
            .into_iter()
            .flat_map(|(k, w)| [k.0, w])
            .collect();
        let all: Vec<(BlockKey, u64)> = merge_weights(
            self.comm
                .all_gather_u64(&mine)
                .into_iter()
                .flat_map(|v| {
                    v.chunks_exact(2)
                        .map(|c| (BlockKey(c[0]), c[1]))
                        .collect::<Vec<_>>()
                })
                .collect(),
        );
        let Ok(next) = Partition::balanced(&all, self.comm.size()) else {
            return false;
        };
        let better = imbalance(&next.loads(&all));
        if next == self.part || (!force && better > 0.9 * now) {
            return false;
        }
        self.part = next;
        self.move_particles(bodies);
        self.stats.repartitions += 1;
        self.stats.migrate += t0.elapsed();
        true
    }

    /// Send every particle whose block another rank owns to it and merge what arrives by
    /// (block key, sender rank), this rank's own particles at its own rank.
    fn move_particles<const D: usize>(&mut self, bodies: &mut [AnyBody<D>]) {
        let me = self.comm.rank();
        let n = self.comm.size();
        let mut out: Vec<Writer> = (0..n).map(|_| Writer::default()).collect();
        let mut any = vec![false; n];
        for b in bodies.iter() {
            let (keys, starts) = (b.block_keys(), b.block_starts());
            // Blocks per destination, in key order.
            let mut per: Vec<Vec<usize>> = vec![Vec::new(); n];
            for (i, k) in keys.iter().enumerate() {
                let o = self.part.owner(*k);
                if o != me {
                    per[o].push(i);
                }
            }
            for (dst, blocks) in per.iter().enumerate() {
                if dst == me {
                    continue;
                }
                let w = &mut out[dst];
                w.u32(blocks.len() as u32);
                for &i in blocks {
                    let count = starts[i + 1] - starts[i];
                    w.u64(keys[i].0);
                    w.u32(count);
                    self.stats.migrated += count as u64;
                }
                for &i in blocks {
                    b.pack(starts[i] as usize, starts[i + 1] as usize, &mut w.0);
                }
                any[dst] |= !blocks.is_empty();
            }
        }
        let sends: Vec<(usize, Vec<u8>)> = out
            .into_iter()
            .enumerate()
            .filter(|(d, _)| any[*d])
            .map(|(d, w)| (d, w.0))
            .collect();
        let sent_to: Vec<usize> = sends.iter().map(|s| s.0).collect();
        let got = self.comm.exchange(sends);
        let mut readers: Vec<(usize, Reader<'_>)> =
            got.iter().map(|(s, m)| (*s, Reader::new(m))).collect();
        for b in bodies.iter_mut() {
            let rec = b.record_bytes();
            // (key, sender, part) for received and kept runs; a stable sort merges them.
            let mut parts: Vec<(BlockKey, usize, Part<'_>)> = Vec::new();
            for (src, r) in readers.iter_mut() {
                let nb = r.u32() as usize;
                let heads: Vec<(BlockKey, u32)> =
                    (0..nb).map(|_| (BlockKey(r.u64()), r.u32())).collect();
                for (key, count) in heads {
                    let bytes = r.take(count as usize * rec);
                    parts.push((
                        key,
                        *src,
                        Part {
                            key,
                            count,
                            src: PartSrc::Packed(bytes),
                        },
                    ));
                }
            }
            let changed = !parts.is_empty() || !sent_to.is_empty();
            if !changed {
                continue;
            }
            for (i, k) in b.block_keys().iter().enumerate() {
                if self.part.owner(*k) == me {
                    let s = b.block_starts();
                    parts.push((
                        *k,
                        me,
                        Part {
                            key: *k,
                            count: s[i + 1] - s[i],
                            src: PartSrc::Local(s[i]),
                        },
                    ));
                }
            }
            parts.sort_by_key(|p| (p.0, p.1));
            let parts: Vec<Part<'_>> = parts.into_iter().map(|p| p.2).collect();
            if let Err(e) = b.assemble(&parts) {
                panic!("rank {me}: migration produced an invalid body: {e}");
            }
        }
        debug_assert!(readers.iter().all(|(_, r)| r.is_done()));
    }
}

/// Block coordinate `c - (1, .., 1)`: the lowest key any source of block `c` can have.
fn lowest_source<const D: usize>(c: [i32; D]) -> BlockKey {
    let mut s = c;
    for x in s.iter_mut() {
        *x -= 1;
    }
    BlockKey::from_coord(s)
}

impl<C: Comm, const D: usize> Halo<D> for DistributedHalo<C> {
    fn ownership(&self) -> Ownership {
        self.part.range(self.comm.rank())
    }

    fn needs_tiles(&self) -> bool {
        true
    }

    fn overlaps(&self) -> bool {
        self.overlap
    }

    fn post_p2g(&mut self, grid: &SparseGrid<D>, tiles: &[Tiles<'_>], tile_channels: usize) {
        let t0 = Instant::now();
        let me = self.comm.rank();
        let n = tile_channels * SparseGrid::<D>::NODES;
        // Ghost blocks by owner, in slot (= key) order.
        let mut by_owner: Vec<(usize, Vec<u32>)> = Vec::new();
        for (s, (&k, &own)) in grid.keys().iter().zip(grid.owned()).enumerate() {
            if own {
                continue;
            }
            let o = self.part.owner(k);
            match by_owner.iter_mut().find(|e| e.0 == o) {
                Some(e) => e.1.push(s as u32),
                None => by_owner.push((o, vec![s as u32])),
            }
        }
        by_owner.sort_by_key(|e| e.0);
        let mut sends = Vec::with_capacity(by_owner.len());
        let mut buf = Vec::new();
        for (owner, slots) in &by_owner {
            let mut w = Writer::default();
            w.u32(slots.len() as u32);
            for &s in slots {
                let s = s as usize;
                let coord = grid.coords()[s];
                w.u64(grid.keys()[s].0);
                if self.part.owner(lowest_source(coord)) == me {
                    w.u8(0);
                    w.f32s(&grid.block(s)[..n]);
                } else {
                    let srcs = grid.sources(s);
                    w.u8(1);
                    w.u32(srcs.len() as u32);
                    for &src in srcs {
                        buf.clear();
                        grid.source_octant(tiles, tile_channels, src, &mut buf);
                        w.f32s(&buf);
                    }
                }
            }
            sends.push((*owner, w.0));
        }
        self.stats.ghost_blocks += by_owner.iter().map(|e| e.1.len() as u64).sum::<u64>();
        self.ghosts = by_owner;
        self.pending = Pending::P2g(sends);
        self.stats.p2g += t0.elapsed();
    }

    fn transfer(&mut self) {
        let t0 = Instant::now();
        match std::mem::replace(&mut self.pending, Pending::Nothing) {
            Pending::Nothing => {}
            Pending::P2g(sends) => {
                self.arrived = self.comm.exchange(sends);
                self.stats.p2g += t0.elapsed();
            }
            Pending::Velocities(sends) => {
                let from: Vec<usize> = self.ghosts.iter().map(|g| g.0).collect();
                self.arrived = self.comm.exchange_known(sends, &from);
                self.stats.velocities += t0.elapsed();
            }
        }
    }

    fn fold_p2g(&mut self, grid: &mut SparseGrid<D>, tiles: &[Tiles<'_>], tile_channels: usize) {
        let t0 = Instant::now();
        let me = self.comm.rank();
        let n = tile_channels * SparseGrid::<D>::NODES;
        let got = std::mem::take(&mut self.arrived);
        // Decode: per received block its partial sum and raw octants, in sender order.
        let mut floats: Vec<f32> = Vec::new();
        let mut order: Vec<BlockKey> = Vec::new();
        let mut entries: Vec<(Option<usize>, Vec<usize>)> = Vec::new();
        let mut replies = Vec::with_capacity(got.len());
        for (src, msg) in &got {
            let mut r = Reader::new(msg);
            let nb = r.u32() as usize;
            let mut keys = Vec::with_capacity(nb);
            for _ in 0..nb {
                let key = BlockKey(r.u64());
                keys.push(key);
                let e = match order.iter().position(|k| *k == key) {
                    Some(i) => i,
                    None => {
                        order.push(key);
                        entries.push((None, Vec::new()));
                        order.len() - 1
                    }
                };
                if r.u8() == 0 {
                    assert!(
                        entries[e].0.is_none() && entries[e].1.is_empty(),
                        "rank {me}: a partial sum must be a block's first contribution"
                    );
                    entries[e].0 = Some(floats.len());
                    r.f32s_into(n, &mut floats);
                } else {
                    for _ in 0..r.u32() {
                        entries[e].1.push(floats.len());
                        r.f32s_into(n, &mut floats);
                    }
                }
            }
            assert!(r.is_done(), "rank {me}: trailing bytes in a halo message");
            replies.push((*src, keys));
        }
        let slots = grid.extend_blocks(&order);
        let prefix: Vec<Option<&[f32]>> = entries
            .iter()
            .map(|e| e.0.map(|at| &floats[at..at + n]))
            .collect();
        let raw: Vec<Vec<&[f32]>> = entries
            .iter()
            .map(|e| e.1.iter().map(|&at| &floats[at..at + n]).collect())
            .collect();
        grid.refold(&slots, &prefix, &raw, tiles, tile_channels);
        self.replies = replies
            .into_iter()
            .map(|(src, keys)| {
                let s = keys
                    .iter()
                    .map(|k| grid.slot(*k).expect("received block is active"))
                    .collect();
                (src, s)
            })
            .collect();
        self.stats.p2g += t0.elapsed();
    }

    fn post_velocities(&mut self, grid: &SparseGrid<D>) {
        let t0 = Instant::now();
        let np = SparseGrid::<D>::NODES;
        let vel = (grid.channels() - Channels::VELOCITY) * np;
        let at = Channels::VELOCITY * np;
        let sends: Vec<(usize, Vec<u8>)> = self
            .replies
            .iter()
            .map(|(dst, slots)| {
                let mut w = Writer::default();
                for &s in slots {
                    w.f32s(&grid.block(s as usize)[at..at + vel]);
                }
                (*dst, w.0)
            })
            .collect();
        self.pending = Pending::Velocities(sends);
        self.stats.velocities += t0.elapsed();
    }

    fn fold_velocities(&mut self, grid: &mut SparseGrid<D>) {
        let t0 = Instant::now();
        let np = SparseGrid::<D>::NODES;
        let vel = (grid.channels() - Channels::VELOCITY) * np;
        let at = Channels::VELOCITY * np;
        let got = std::mem::take(&mut self.arrived);
        let mut v = Vec::with_capacity(vel);
        for ((_, msg), (_, slots)) in got.iter().zip(&self.ghosts) {
            let mut r = Reader::new(msg);
            for &s in slots {
                v.clear();
                r.f32s_into(vel, &mut v);
                grid.block_mut(s as usize)[at..at + vel].copy_from_slice(&v);
            }
            assert!(r.is_done(), "velocity message of the wrong length");
        }
        self.stats.velocities += t0.elapsed();
    }

    fn max_all(&mut self, v: &mut [f64]) {
        let t0 = Instant::now();
        self.comm.max_f64(v);
        self.stats.reduce += t0.elapsed();
    }

    fn first_of(&mut self, local: Option<Candidate>, counts: &[usize]) -> Option<Candidate> {
        let mut w = Writer::default();
        w.u32(counts.len() as u32);
        for &c in counts {
            w.u64(c as u64);
        }
        if let Some(c) = &local {
            w.bytes(&c.to_bytes());
        }
        let all = self.comm.all_gather(w.0);
        let mut offset = vec![0usize; counts.len()];
        let mut best: Option<Candidate> = None;
        for msg in &all {
            let mut r = Reader::new(msg);
            let nb = r.u32() as usize;
            let here: Vec<usize> = (0..nb).map(|_| r.u64() as usize).collect();
            let rest = &msg[4 + 8 * nb..];
            if let Some(mut c) = Candidate::from_bytes(rest) {
                c.index += offset.get(c.set).copied().unwrap_or(0);
                if best.as_ref().is_none_or(|b| c.before(b)) {
                    best = Some(c);
                }
            }
            for (o, h) in offset.iter_mut().zip(here) {
                *o += h;
            }
        }
        best
    }

    fn migrate(&mut self, bodies: &mut [AnyBody<D>]) {
        let t0 = Instant::now();
        if self.policy == Rebalance::EveryStep {
            self.rebalance(bodies, true);
        }
        self.move_particles(bodies);
        self.stats.migrate += t0.elapsed();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::local;

    fn halo(comm: local::LocalComm) -> DistributedHalo<local::LocalComm> {
        let n = comm.size();
        let cuts = (1..n as u64).map(|r| BlockKey(r * 100)).collect();
        DistributedHalo {
            comm,
            part: Partition::from_cuts(cuts).unwrap(),
            policy: Rebalance::Never,
            ghosts: Vec::new(),
            replies: Vec::new(),
            pending: Pending::Nothing,
            arrived: Vec::new(),
            overlap: true,
            stats: HaloStats::default(),
        }
    }

    fn cand(set: usize, index: usize, priority: f32) -> Candidate {
        Candidate {
            set,
            index,
            priority,
            fault: None,
            position: vec![index as f32],
        }
    }

    #[test]
    fn the_first_candidate_gets_its_global_index_on_every_rank() {
        let out = local::run(3, |c| {
            let r = c.rank();
            let mut h = halo(c);
            let counts = [10 * (r + 1), 5];
            // Faults: rank 1 in body 1, rank 2 in body 0; body 0 comes first.
            let local = match r {
                1 => Some(cand(1, 3, 0.0)),
                2 => Some(cand(0, 0, 0.0)),
                _ => None,
            };
            let first = Halo::<2>::first_of(&mut h, local, &counts);
            // Fastest: the highest priority wins whatever its body.
            let local = Some(cand(1, r, if r == 0 { 1.0 } else { 0.5 }));
            let fastest = Halo::<2>::first_of(&mut h, local, &counts);
            (first, fastest)
        });
        for r in out {
            let (first, fastest) = r.unwrap();
            // Body 0 on ranks 0 and 1 holds 10 + 20 particles before rank 2's.
            assert_eq!(
                first,
                Some(cand(0, 30, 0.0)).map(|c| Candidate {
                    position: vec![0.0],
                    ..c
                })
            );
            assert_eq!(fastest.map(|c| (c.set, c.index)), Some((1, 0)));
        }
    }
}
