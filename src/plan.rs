//! `firn partition`: the partition of a scene for N ranks, computed from the scene alone (no
//! simulation, no messages): load balance, ghost blocks, peers and halo bytes per step, with
//! the communication time that implies on common networks. A user can plan a 1024-rank run
//! on a laptop.

use firn_grid::{BlockKey, SparseGrid, offset};
use firn_mpi::Partition;
use firn_mpi::partition::{cost_per_particle, imbalance};
use firn_sim::Simulation;
use serde::Serialize;

/// One-core throughput of a fluid particle-step on the reference machine (fluid-1m,
/// `docs/benchmarks.md`); other materials scale by their cost.
pub const FLUID_STEPS_PER_CORE: f64 = 6.6e6;

/// A network for the communication model: latency per message and bandwidth.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Network {
    /// Name.
    pub name: &'static str,
    /// Latency of one message (s).
    pub latency_s: f64,
    /// Bandwidth (bytes/s).
    pub bytes_per_s: f64,
}

/// The networks `firn partition` models.
pub const NETWORKS: [Network; 2] = [
    Network {
        name: "10GbE",
        latency_s: 30e-6,
        bytes_per_s: 1.25e9,
    },
    Network {
        name: "InfiniBand",
        latency_s: 2e-6,
        bytes_per_s: 10e9,
    },
];

/// One rank's share.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RankPlan {
    /// Particles.
    pub particles: u64,
    /// Cost-weighted load (fluid particle = 4).
    pub load: u64,
    /// Grid blocks it updates.
    pub owned_blocks: usize,
    /// Ghost blocks it sends P2G sums for (and gets velocities back).
    pub ghost_blocks: usize,
    /// Ranks it exchanges halo data with.
    pub peers: usize,
    /// Halo bytes sent and received per step (P2G sums and velocities; migration excluded).
    pub bytes_per_step: u64,
    /// Halo messages sent and received per step.
    pub messages_per_step: u64,
    /// Particles in particle blocks whose `2^D` target blocks the rank owns: their G2P reads
    /// no ghost, so it runs while the velocities travel (`firn_sim::StepStats`).
    pub interior_particles: u64,
}

/// What `firn partition` prints.
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    /// Scene file.
    pub scene: String,
    /// Ranks.
    pub ranks: usize,
    /// Particles in all.
    pub particles: u64,
    /// Active grid blocks in all.
    pub grid_blocks: usize,
    /// Max over mean load.
    pub imbalance: f64,
    /// Ghost blocks over all ranks.
    pub ghost_blocks: usize,
    /// Most peers of any rank.
    pub max_peers: usize,
    /// Most halo bytes per step of any rank.
    pub max_bytes_per_step: u64,
    /// The smallest share of its particles any rank can advance while its velocities travel
    /// ([`RankPlan::interior_particles`] over [`RankPlan::particles`]).
    pub min_interior_share: f64,
    /// Compute time per step of the busiest rank at `threads` threads (s, model).
    pub compute_s: f64,
    /// Worker threads per rank assumed.
    pub threads: usize,
    /// Halo time per step of the busiest rank on each network (s, model), and its share of
    /// the step.
    pub networks: Vec<NetworkTime>,
    /// Per rank (all of them).
    pub per_rank: Vec<RankPlan>,
}

/// Distinct ranks seen, sorted (the peers of a rank).
#[derive(Default)]
struct PeerSet(Vec<usize>);

impl PeerSet {
    fn add(&mut self, v: usize) {
        if let Err(i) = self.0.binary_search(&v) {
            self.0.insert(i, v);
        }
    }
}

/// The halo time of the busiest rank on one network.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct NetworkTime {
    /// The network.
    pub network: Network,
    /// Halo time per step (s).
    pub halo_s: f64,
    /// Its share of the step (halo / (halo + compute)).
    pub share: f64,
}

/// Plan `sim` (the whole scene, binned) on `ranks` ranks of `threads` threads each; body `i`'s
/// particles count `scale[i]` times (1 unless the scene was sampled more sparsely than it
/// will run).
pub fn plan<const D: usize>(
    scene: &str,
    sim: &mut Simulation<D>,
    ranks: usize,
    threads: usize,
    scale: &[f64],
) -> Result<PlanReport, firn_mpi::PartitionError> {
    sim.bin();
    let factor = |i: usize| scale.get(i).copied().unwrap_or(1.0);
    let mut weights: Vec<(BlockKey, u64)> = Vec::new();
    for (i, b) in sim.bodies().iter().enumerate() {
        let cost = cost_per_particle(b.model_name()) as f64 * factor(i);
        for (k, w) in b.block_keys().iter().zip(b.block_starts().windows(2)) {
            weights.push((*k, ((w[1] - w[0]) as f64 * cost).round() as u64));
        }
    }
    let weights = firn_mpi::partition::merge_weights(weights);
    let part = Partition::balanced(&weights, ranks)?;
    let channels = sim.config().transfer.channels(D);
    let np = SparseGrid::<D>::NODES;
    let block_bytes = (channels.count() * np * 4) as u64;
    let vel_bytes = (channels.gathered() * np * 4) as u64;
    // Per rank: particles and load.
    let mut per: Vec<RankPlan> = vec![RankPlan::default(); ranks];
    for (i, b) in sim.bodies().iter().enumerate() {
        let cost = cost_per_particle(b.model_name()) as f64;
        for (k, w) in b.block_keys().iter().zip(b.block_starts().windows(2)) {
            let owner = part.owner(*k);
            let r = &mut per[owner];
            let n = (w[1] - w[0]) as f64 * factor(i);
            r.particles += n.round() as u64;
            r.load += (n * cost).round() as u64;
            let c = k.coord::<D>();
            let interior =
                (0..1usize << D).all(|o| part.owner(BlockKey::from_coord(offset(c, o))) == owner);
            if interior {
                r.interior_particles += n.round() as u64;
            }
        }
    }
    // Grid blocks and their sources: the active set is every particle block dilated by
    // {0,1}^D; a source is (particle block, body).
    let grid = sim.grid();
    let mut peers: Vec<PeerSet> = (0..ranks).map(|_| PeerSet::default()).collect();
    let mut pair_msgs: Vec<(usize, usize)> = Vec::new();
    for (s, key) in grid.keys().iter().enumerate() {
        let owner = part.owner(*key);
        per[owner].owned_blocks += 1;
        // Sources of this block by rank, in fold order.
        let mut by_rank: Vec<(usize, u64)> = Vec::new();
        for src in grid.sources(s) {
            let c = sim.bodies()[src.set as usize].particle_blocks()[src.tile as usize];
            let r = part.owner(BlockKey::from_coord(c));
            match by_rank.last_mut() {
                Some(last) if last.0 == r => last.1 += 1,
                _ => by_rank.push((r, 1)),
            }
        }
        let mut lowest = grid.coords()[s];
        for x in lowest.iter_mut() {
            *x -= 1;
        }
        let lowest_rank = part.owner(BlockKey::from_coord(lowest));
        for &(r, n) in by_rank.iter().filter(|e| e.0 != owner) {
            let units = if r == lowest_rank { 1 } else { n };
            let bytes = 13 + units * block_bytes + vel_bytes;
            per[r].ghost_blocks += 1;
            per[r].bytes_per_step += bytes;
            per[owner].bytes_per_step += bytes;
            peers[r].add(owner);
            peers[owner].add(r);
            pair_msgs.push((r, owner));
        }
    }
    pair_msgs.sort_unstable();
    pair_msgs.dedup();
    for (a, b) in pair_msgs {
        // One P2G message up, one velocity message down, each sent by one and received by
        // the other.
        per[a].messages_per_step += 2;
        per[b].messages_per_step += 2;
    }
    for (p, c) in per.iter_mut().zip(&peers) {
        p.peers = c.0.len();
    }
    let loads: Vec<u64> = per.iter().map(|p| p.load).collect();
    let busiest = per.iter().map(|p| p.load).max().unwrap_or(0);
    let compute_s = busiest as f64 / 4.0 / (FLUID_STEPS_PER_CORE * threads.max(1) as f64);
    let worst = |net: &Network| {
        per.iter()
            .map(|p| {
                p.messages_per_step as f64 * net.latency_s
                    + p.bytes_per_step as f64 / net.bytes_per_s
            })
            .fold(0.0, f64::max)
    };
    let networks = NETWORKS
        .iter()
        .map(|n| {
            let halo_s = worst(n);
            NetworkTime {
                network: *n,
                halo_s,
                share: halo_s / (halo_s + compute_s).max(1e-30),
            }
        })
        .collect();
    Ok(PlanReport {
        scene: scene.to_string(),
        ranks,
        particles: per.iter().map(|p| p.particles).sum(),
        grid_blocks: grid.num_blocks(),
        imbalance: imbalance(&loads),
        ghost_blocks: per.iter().map(|p| p.ghost_blocks).sum(),
        max_peers: per.iter().map(|p| p.peers).max().unwrap_or(0),
        max_bytes_per_step: per.iter().map(|p| p.bytes_per_step).max().unwrap_or(0),
        min_interior_share: per
            .iter()
            .filter(|p| p.particles > 0)
            .map(|p| p.interior_particles as f64 / p.particles as f64)
            .fold(1.0, f64::min),
        compute_s,
        threads,
        networks,
        per_rank: per,
    })
}

impl std::fmt::Display for PlanReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "scene          {}", self.scene)?;
        writeln!(f, "ranks          {}", self.ranks)?;
        writeln!(f, "particles      {}", self.particles)?;
        writeln!(f, "grid blocks    {}", self.grid_blocks)?;
        writeln!(f, "imbalance      {:.3} (max / mean load)", self.imbalance)?;
        writeln!(f, "ghost blocks   {}", self.ghost_blocks)?;
        writeln!(f, "max peers      {}", self.max_peers)?;
        writeln!(
            f,
            "max halo       {:.1} KiB per step (P2G sums + velocities; migration not included)",
            self.max_bytes_per_step as f64 / 1024.0
        )?;
        writeln!(
            f,
            "interior       {:.1}% of a rank's particles at least (their G2P overlaps the \
             velocity exchange)",
            self.min_interior_share * 100.0
        )?;
        writeln!(
            f,
            "compute        {:.3} ms per step on the busiest rank at {} threads (model)",
            self.compute_s * 1e3,
            self.threads
        )?;
        for NetworkTime {
            network: n,
            halo_s: t,
            share,
        } in &self.networks
        {
            writeln!(
                f,
                "halo on {:<10} {:.3} ms per step ({:.1}% of the step; {:.0} us, {:.2} GB/s)",
                n.name,
                t * 1e3,
                share * 100.0,
                n.latency_s * 1e6,
                n.bytes_per_s / 1e9
            )?;
        }
        if self.ranks <= 16 {
            writeln!(
                f,
                "rank  particles  interior  owned  ghosts  peers  KiB/step"
            )?;
            for (r, p) in self.per_rank.iter().enumerate() {
                writeln!(
                    f,
                    "{r:>4}  {:>9}  {:>7.1}%  {:>5}  {:>6}  {:>5}  {:>8.1}",
                    p.particles,
                    100.0 * p.interior_particles as f64 / p.particles.max(1) as f64,
                    p.owned_blocks,
                    p.ghost_blocks,
                    p.peers,
                    p.bytes_per_step as f64 / 1024.0
                )?;
            }
        }
        Ok(())
    }
}
