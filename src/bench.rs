//! `firn bench`: named throughput cases with a one-line JSON report.
//!
//! The core cases are Taichi's `mpm3d` cube: `n_grid^3 / 2` particles placed uniformly at random
//! in a cube of side 0.4 at (0.15, 0.15, 0.15) of a unit box, `dx = 1 / n_grid`, gravity 9.8,
//! quadratic MLS-MPM, f32. `snow-*` and `sand-*` use the Stomakhin 2013 and Klar 2016 presets
//! on the same cube. The `-8m` and `-64m` cases are the same cube at dx = 1/256 and 1/512; a
//! case that would not fit in the memory this machine has available is refused before
//! anything is allocated. `*-sparse` cases put the same cube in a domain of 4096^3 cells to
//! show that empty space costs nothing.

use firn_grid::BlockKey;
use firn_material::{FixedCorotated, Fluid, Sand, Snow};
use firn_math::{KernelKind, Real, Vector};
use firn_mpi::partition::cost_per_particle;
use firn_mpi::{Comm, DistributedHalo, Partition, Rebalance};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::place::particle_key;
use firn_sim::{AnyBody, Body, Lanes, SimConfig, SimError, Simulation, Transfer};
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// The names `firn bench --case` accepts.
pub const CASES: &[&str] = &[
    "fluid-131k",
    "fluid-1m",
    "corotated-131k",
    "corotated-1m",
    "snow-1m",
    "sand-1m",
    "fluid-8m",
    "fluid-64m",
    "corotated-8m",
    "snow-8m",
    "sand-8m",
    "fluid-131k-sparse",
    "fluid-2d-262k",
    "fluid-weak-131k",
];

/// One bench result, printed as a JSON line.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct BenchReport {
    /// Case name.
    pub case: String,
    /// Dimension.
    pub dim: usize,
    /// Material model.
    pub material: String,
    /// Particles.
    pub particles: usize,
    /// Grid spacing (m).
    pub dx: f32,
    /// Active grid blocks at the last step.
    pub active_blocks: usize,
    /// Worker threads.
    pub threads: usize,
    /// Timed steps.
    pub steps: u32,
    /// Seconds from the start of building the case to its particles binned, before the
    /// first step: sampling, the bodies and the first binning, which stores the particles in
    /// binned order (this rank's, in a distributed run).
    #[serde(default)]
    pub start_s: f64,
    /// Median wall time of one step (ms).
    pub ms_per_step: f64,
    /// Particles / median step time.
    pub particle_steps_per_s: f64,
    /// Peak resident memory of the process (bytes; 0 where unknown).
    pub peak_rss_bytes: u64,
    /// Bytes held by particle and grid storage (this rank's, in a distributed run).
    pub sim_heap_bytes: usize,
    /// Ranks (1 for a one-process run).
    pub ranks: usize,
    /// Per-rank figures of a distributed run (rank order); absent in one process.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub per_rank: Option<Vec<RankReport>>,
    /// Max over mean particle load of the ranks (cost-weighted), 1 in one process.
    pub imbalance: f64,
}

/// One rank's share of a distributed bench, per timed step (means, but the median).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct RankReport {
    /// Particles on the rank after the last step.
    pub particles: usize,
    /// Median wall time of a step (ms).
    pub median_step_ms: f64,
    /// Mean wall time of a step (ms).
    pub step_ms: f64,
    /// Of which: the P2G ghost exchange and fold (ms).
    pub halo_p2g_ms: f64,
    /// The velocity exchange (ms).
    pub halo_velocity_ms: f64,
    /// The max reduction of the time step and faults (ms).
    pub reduce_ms: f64,
    /// Particle migration (ms).
    pub migrate_ms: f64,
    /// The rest: P2G, grid update, G2P on this rank (ms).
    pub compute_ms: f64,
    /// Bytes sent to other ranks.
    pub bytes_sent: f64,
    /// Ghost blocks sent.
    pub ghost_blocks: f64,
    /// Particles sent to other ranks.
    pub migrated: f64,
    /// Particles whose G2P ran while the velocities travelled, in the last step
    /// ([`firn_sim::StepStats::interior_particles`]); counted before that step's migration,
    /// so it can exceed [`RankReport::particles`] by the particles that left.
    #[serde(default)]
    pub interior_particles: usize,
}

/// Why a bench could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// Unknown case name.
    #[error("unknown bench case `{0}`; known cases: {cases}", cases = CASES.join(", "))]
    UnknownCase(String),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The case needs more memory than this machine has available.
    #[error(
        "bench case `{case}` needs about {need} but this machine has {available} available; \
         run a smaller case"
    )]
    TooLarge {
        /// Case name.
        case: String,
        /// Estimated bytes, formatted.
        need: String,
        /// Available bytes, formatted.
        available: String,
    },
}

/// Estimated peak bytes of a cube case of `n_grid` cells per unit length whose material costs
/// `per_particle` bytes of body arrays ([`Body::bytes_per_particle`]): the particles, the
/// binning's scratch (4 bytes each), the sampling buffer (12), the grid of the blocks around
/// the cube (side 0.4 m, grown by the stencil's reach) and the P2G tiles: one wave's on
/// `threads` threads, or every block's (`None`: a bound for a rank of a distributed run, which
/// holds one wave and the tiles next to other ranks' blocks).
fn cube_bytes(n_grid: u32, per_particle: usize, threads: Option<usize>) -> f64 {
    let particles = (n_grid as f64).powi(3) / 2.0;
    let side = (0.4 * n_grid as f64 / firn_grid::BLOCK_SIDE as f64).ceil() + 3.0;
    let blocks = side.powi(3);
    let channels = 4.0;
    let held = match threads {
        Some(t) => blocks.min(firn_sim::waves::tiles_held(usize::MAX, t) as f64),
        None => blocks,
    };
    let tiles = held * firn_grid::nodes_per_tile(3) as f64 * channels * 4.0;
    let grid = 2.0 * blocks * firn_grid::nodes_per_block(3) as f64 * channels * 4.0;
    particles * (per_particle as f64 + 4.0 + 12.0) + tiles + grid
}

/// Refuse a cube case that would not fit in the available memory.
fn check_fits(
    case: &str,
    n_grid: u32,
    per_particle: usize,
    threads: Option<usize>,
) -> Result<(), BenchError> {
    fits(
        case,
        cube_bytes(n_grid, per_particle, threads),
        firn_scene::available_memory(),
    )
}

/// `Err` when `need` bytes exceed `available` (no limit when that is unknown).
fn fits(case: &str, need: f64, available: Option<f64>) -> Result<(), BenchError> {
    match available {
        Some(available) if need > available => Err(BenchError::TooLarge {
            case: case.to_string(),
            need: firn_scene::fmt_bytes(need),
            available: firn_scene::fmt_bytes(available),
        }),
        _ => Ok(()),
    }
}

/// Peak resident set size of this process (bytes), from `/proc/self/status` (Linux).
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(0)
}

fn cube<const D: usize>(n_grid: u32, domain_cells: u32) -> (SimConfig<D>, Vec<Vector<D>>, Real) {
    let dx = 1.0 / n_grid as Real;
    let mut cfg = SimConfig::<D>::unit_box(dx);
    let extent = domain_cells as Real * dx;
    cfg.domain_max = [extent; D];
    cfg.transfer = Transfer::Mls;
    cfg.kernel = KernelKind::Quadratic;
    let lo = Vector::<D>::repeat(0.15);
    let hi = Vector::<D>::repeat(0.55);
    let shape = Shape::Box { min: lo, max: hi };
    // Taichi's mpm3d: n_grid^D / 2^(D-1) particles in 3D is n_grid^3 / 4; the cases use
    // n_grid^3 / 2 (8 per cell of the cube): match that count exactly with random sampling.
    let n_particles = (n_grid as usize).pow(D as u32) / 2;
    let volume = shape.volume();
    let ppc = n_particles as Real * dx.powi(D as i32) / volume;
    let (mut x, _) = sample(&shape, dx, ppc.round() as u32, Sampling::Random, 1);
    x.truncate(n_particles);
    let pvol = volume / x.len() as Real;
    (cfg, x, pvol)
}

/// The particles of `x` that rank `rank` of `ranks` owns under the balanced partition of
/// the whole case (the weights a distributed run computes, for a body of `model`), and that
/// partition. A rank of a distributed bench builds only its share, so its memory figures are
/// its own; the positions are sampled whole first (`4 D` bytes per particle of the whole
/// case, plus 8 for the keys), and freed before the body is built.
fn cut<const D: usize>(
    cfg: &SimConfig<D>,
    x: Vec<Vector<D>>,
    model: &str,
    (rank, ranks): (usize, usize),
) -> (Vec<Vector<D>>, Partition) {
    if ranks <= 1 {
        return (x, Partition::single());
    }
    let origin = Vector::<D>::from(cfg.domain_min);
    let keys: Vec<BlockKey> = x
        .iter()
        .map(|p| particle_key(&origin, cfg.dx, cfg.kernel, p))
        .collect();
    let mut weights: std::collections::BTreeMap<BlockKey, u64> = Default::default();
    for k in &keys {
        *weights.entry(*k).or_default() += cost_per_particle(model);
    }
    let weights: Vec<(BlockKey, u64)> = weights.into_iter().collect();
    // `ranks >= 1` here, the one case `balanced` refuses.
    let part = Partition::balanced(&weights, ranks).unwrap_or_else(|_| Partition::single());
    let mine: Vec<Vector<D>> = x
        .iter()
        .zip(keys)
        .filter(|(_, k)| part.owner(*k) == rank)
        .map(|(p, _)| *p)
        .collect();
    (mine, part)
}

/// Build the whole simulation of a named case on `pool` for a run on `ranks` ranks (only the
/// weak-scaling case depends on it: 131k particles per rank in a row of cubes along x).
pub fn build_case(
    name: &str,
    pool: Arc<rayon::ThreadPool>,
    ranks: usize,
) -> Result<CaseSim, BenchError> {
    let (sim, _, _) = build_share(name, pool, (0, 1), ranks)?;
    Ok(sim)
}

/// The share of rank `share.0` of `share.1` of the case [`build_case`] builds for `ranks`
/// ranks, the partition it belongs to ([`Partition::single`] for one share), and the whole
/// case's particle count.
pub(crate) fn build_share(
    name: &str,
    pool: Arc<rayon::ThreadPool>,
    share: (usize, usize),
    ranks: usize,
) -> Result<(CaseSim, Partition, usize), BenchError> {
    let fluid = Fluid::new(400.0, 1.0, 1.0).map_err(|_| BenchError::UnknownCase(name.into()))?;
    let corot =
        FixedCorotated::new(400.0, 0.2, 1.0).map_err(|_| BenchError::UnknownCase(name.into()))?;
    // One process holds one wave of P2G tiles; a rank of a distributed run also those next to
    // other ranks' blocks, bounded here by every tile.
    let threads = (ranks == 1).then(|| pool.current_num_threads());
    let make3 = |n_grid: u32, cells: u32, material: &str| -> Result<_, BenchError> {
        let per_particle = match material {
            "corotated" => Body::<3, FixedCorotated>::bytes_per_particle(),
            "snow" => Body::<3, Snow>::bytes_per_particle(),
            "sand" => Body::<3, Sand>::bytes_per_particle(),
            _ => Body::<3, Fluid>::bytes_per_particle(),
        };
        check_fits(name, n_grid, per_particle, threads)?;
        let (cfg, x, pvol) = cube::<3>(n_grid, cells);
        let total = x.len();
        let model = match material {
            "corotated" => "fixed-corotated",
            m => m,
        };
        let (x, part) = cut(&cfg, x, model, share);
        let v = vec![Vector::<3>::zeros(); x.len()];
        let body: AnyBody<3> = match material {
            "corotated" => Box::new(Body::new("cube", corot, x, v, pvol)),
            "snow" => Box::new(Body::new("cube", Snow::stomakhin_2013(), x, v, pvol)),
            "sand" => Box::new(Body::new("cube", Sand::klar_2016(), x, v, pvol)),
            _ => Box::new(Body::new("cube", fluid, x, v, pvol)),
        };
        let sim = Simulation::new(cfg, vec![body], pool.clone())?;
        Ok((CaseSim::D3(sim), part, total))
    };
    match name {
        "fluid-131k" => make3(64, 64, "fluid"),
        "fluid-1m" => make3(128, 128, "fluid"),
        "corotated-131k" => make3(64, 64, "corotated"),
        "corotated-1m" => make3(128, 128, "corotated"),
        "snow-1m" => make3(128, 128, "snow"),
        "sand-1m" => make3(128, 128, "sand"),
        "fluid-8m" => make3(256, 256, "fluid"),
        "fluid-64m" => make3(512, 512, "fluid"),
        "corotated-8m" => make3(256, 256, "corotated"),
        "snow-8m" => make3(256, 256, "snow"),
        "sand-8m" => make3(256, 256, "sand"),
        "fluid-131k-sparse" => make3(64, 4096, "fluid"),
        "fluid-weak-131k" => {
            let (mut cfg, x, pvol) = cube::<3>(64, 64);
            // One cube per rank, 0.5 m apart along x.
            cfg.domain_max[0] = 0.5 * ranks as Real + 0.2;
            let mut xs = Vec::with_capacity(x.len() * ranks);
            for r in 0..ranks {
                xs.extend(
                    x.iter()
                        .map(|p| p + Vector::<3>::new(0.5 * r as Real, 0.0, 0.0)),
                );
            }
            let total = xs.len();
            let (xs, part) = cut(&cfg, xs, "fluid", share);
            let v = vec![Vector::<3>::zeros(); xs.len()];
            let body: AnyBody<3> = Box::new(Body::new("cubes", fluid, xs, v, pvol));
            let sim = Simulation::new(cfg, vec![body], pool.clone())?;
            Ok((CaseSim::D3(sim), part, total))
        }
        "fluid-2d-262k" => {
            let (cfg, x, pvol) = cube::<2>(724, 724);
            let total = x.len();
            let (x, part) = cut(&cfg, x, "fluid", share);
            let v = vec![Vector::<2>::zeros(); x.len()];
            let body: AnyBody<2> = Box::new(Body::new("square", fluid, x, v, pvol));
            let sim = Simulation::new(cfg, vec![body], pool.clone())?;
            Ok((CaseSim::D2(sim), part, total))
        }
        other => Err(BenchError::UnknownCase(other.to_string())),
    }
}

/// A bench simulation of either dimension.
pub enum CaseSim {
    /// 2D case.
    D2(Simulation<2>),
    /// 3D case.
    D3(Simulation<3>),
}

impl CaseSim {
    /// Choose the scatter and gather kernels ([`Simulation::set_lanes`]).
    pub fn set_lanes(&mut self, lanes: Lanes) {
        match self {
            CaseSim::D2(s) => s.set_lanes(lanes),
            CaseSim::D3(s) => s.set_lanes(lanes),
        }
    }
}

/// The median of timings (the upper one of an even count; NaN for none).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The lowest and highest of `v`.
pub(crate) fn span(v: &[f64]) -> [f64; 2] {
    [
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ]
}

/// Median step time, blocks, and (distributed) this rank's report, over `steps` timed steps
/// after two warm-up steps (first binning and arena growth happen there).
fn time_steps<const D: usize>(
    sim: &mut Simulation<D>,
    steps: u32,
    mut halo: Option<&mut DistributedHalo<Box<dyn Comm>>>,
) -> Result<(f64, usize, Option<RankReport>), SimError> {
    let step = |sim: &mut Simulation<D>, halo: &mut Option<&mut DistributedHalo<Box<dyn Comm>>>| {
        let dt = sim.stable_dt();
        match halo {
            Some(h) => sim.step_with(dt, &mut **h),
            None => sim.step(dt),
        }
    };
    for _ in 0..2 {
        step(sim, &mut halo)?;
    }
    let before = halo.as_mut().map(|h| (h.stats(), h.comm().traffic()));
    let mut times = Vec::with_capacity(steps as usize);
    let (mut blocks, mut interior) = (0, 0);
    for _ in 0..steps {
        let t0 = Instant::now();
        let s = step(sim, &mut halo)?;
        times.push(t0.elapsed().as_secs_f64());
        blocks = s.active_blocks;
        interior = s.interior_particles;
    }
    let total: f64 = times.iter().sum();
    let median = median(times);
    let report = halo.zip(before).map(|(h, (s0, t0))| {
        let (s1, t1) = (h.stats(), h.comm().traffic());
        let per = |d: std::time::Duration| 1e3 * d.as_secs_f64() / steps.max(1) as f64;
        let p2g = per(s1.p2g - s0.p2g);
        let vel = per(s1.velocities - s0.velocities);
        let reduce = per(s1.reduce - s0.reduce);
        let migrate = per(s1.migrate - s0.migrate);
        let step_ms = 1e3 * total / steps.max(1) as f64;
        let n = steps.max(1) as f64;
        RankReport {
            particles: sim.num_particles(),
            median_step_ms: median * 1e3,
            step_ms,
            halo_p2g_ms: p2g,
            halo_velocity_ms: vel,
            reduce_ms: reduce,
            migrate_ms: migrate,
            compute_ms: step_ms - p2g - vel - reduce - migrate,
            bytes_sent: (t1.bytes_sent - t0.bytes_sent) as f64 / n,
            ghost_blocks: (s1.ghost_blocks - s0.ghost_blocks) as f64 / n,
            migrated: (s1.migrated - s0.migrated) as f64 / n,
            interior_particles: interior,
        }
    });
    Ok((median, blocks, report))
}

/// How a bench runs a case, beyond its name, steps and threads: what `firn bench` lets a user
/// switch, to time one choice against the other.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Knobs {
    /// The MLS-MPM scatter and gather kernels.
    pub lanes: Lanes,
    /// A distributed run overlaps its halo exchanges with interior work
    /// ([`DistributedHalo::set_overlap`]).
    pub overlap: bool,
}

impl Default for Knobs {
    fn default() -> Self {
        Knobs {
            lanes: Lanes::Vector,
            overlap: true,
        }
    }
}

/// Run a case for `steps` timed steps on `threads` workers.
pub fn run_case(name: &str, steps: u32, threads: usize) -> Result<BenchReport, BenchError> {
    run_case_with(name, steps, threads, Knobs::default(), None)
}

/// [`run_case`] as one rank of a distributed run over `comm`: every rank builds only its
/// share of the balanced partition of the case and times the same steps; rank 0's report
/// holds every rank's figures, the others' only their own.
pub fn run_case_with(
    name: &str,
    steps: u32,
    threads: usize,
    knobs: Knobs,
    comm: Option<Box<dyn Comm>>,
) -> Result<BenchReport, BenchError> {
    let pool = crate::run::pool(threads);
    let threads = pool.current_num_threads();
    let share = comm.as_ref().map_or((0, 1), |c| (c.rank(), c.size()));
    let start = Instant::now();
    let (mut sim, part, total) = build_share(name, pool, share, share.1)?;
    sim.set_lanes(knobs.lanes);
    let comm = comm.map(|c| (c, part));
    let run = (steps, threads, total, start);
    match sim {
        CaseSim::D2(s) => bench_sim(name, s, run, knobs, comm),
        CaseSim::D3(s) => bench_sim(name, s, run, knobs, comm),
    }
}

fn bench_sim<const D: usize>(
    name: &str,
    mut sim: Simulation<D>,
    (steps, threads, total_particles, start): (u32, usize, usize, Instant),
    knobs: Knobs,
    comm: Option<(Box<dyn Comm>, Partition)>,
) -> Result<BenchReport, BenchError> {
    let material = sim.bodies()[0].model_name();
    let mut halo = match comm {
        Some((c, part)) => {
            let mut h = DistributedHalo::new(c, part, Rebalance::Never, &mut sim)?;
            h.set_overlap(knobs.overlap);
            Some(h)
        }
        None => None,
    };
    sim.bin();
    let start_s = start.elapsed().as_secs_f64();
    let (median, blocks, mine) = time_steps(&mut sim, steps, halo.as_mut())?;
    let (ranks, per_rank, imbalance, median) = match (halo.as_mut(), mine) {
        (Some(h), Some(mine)) => {
            let imbalance = h.imbalance(sim.bodies());
            let all = h
                .comm()
                .all_gather(serde_json::to_vec(&mine).unwrap_or_default());
            let reports: Vec<RankReport> = all
                .iter()
                .filter_map(|b| serde_json::from_slice::<RankReport>(b).ok())
                .collect();
            // The job's step time is the slowest rank's (they meet at every exchange).
            let median = [median]
                .into_iter()
                .chain(reports.iter().map(|r| r.median_step_ms / 1e3))
                .fold(0.0, f64::max);
            (h.comm().size(), Some(reports), imbalance, median)
        }
        _ => (1, None, 1.0, median),
    };
    Ok(BenchReport {
        case: name.to_string(),
        dim: D,
        material: material.to_string(),
        particles: total_particles,
        dx: sim.config().dx,
        active_blocks: blocks,
        threads,
        steps,
        start_s,
        ms_per_step: median * 1e3,
        particle_steps_per_s: total_particles as f64 / median,
        peak_rss_bytes: peak_rss_bytes(),
        sim_heap_bytes: sim.heap_bytes(),
        ranks,
        per_rank,
        imbalance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rank_of_a_distributed_bench_builds_and_holds_only_its_share() {
        // Against a plain one-process run, which holds one wave of P2G tiles; a rank holds one
        // wave too, plus the tiles of its particle blocks next to the other rank's blocks,
        // which its halo reads after the fold (`firn-sim/src/kept.rs`).
        let one = run_case_with("fluid-1m", 1, 1, Knobs::default(), None).unwrap();
        let reports = firn_mpi::local::run(2, |c| {
            run_case_with("fluid-1m", 1, 1, Knobs::default(), Some(Box::new(c))).unwrap()
        });
        let reports: Vec<BenchReport> = reports.into_iter().map(|r| r.unwrap()).collect();
        let per = reports[0].per_rank.as_ref().unwrap();
        assert_eq!(reports[0].particles, one.particles);
        assert_eq!(
            per.iter().map(|r| r.particles).sum::<usize>(),
            one.particles
        );
        let mut heaps = 0.0;
        for (r, p) in reports.iter().zip(per) {
            // About half the particles each (the cut balances blocks), and about half the
            // heap (0.48 and 0.55 on 2026-12-24): the share was built alone, not cut from a
            // whole build, and migration does not double the arrays' capacity.
            let share = p.particles as f64 / one.particles as f64;
            let heap = r.sim_heap_bytes as f64 / one.sim_heap_bytes as f64;
            assert!((0.4..0.6).contains(&share), "{share}");
            assert!(heap < 0.6, "rank heap {heap} of one process's");
            heaps += heap;
        }
        // Both ranks together: 1.03 of one process (2026-12-24); 1.20 when each rank kept
        // every particle block's tile, as before its halo read only the boundary's.
        assert!(
            heaps < 1.1,
            "the ranks' heaps add up to {heaps} of one process's"
        );
    }

    #[test]
    fn a_case_larger_than_the_available_memory_is_refused_before_it_allocates() {
        // fluid-64m's plan: 64M particles of 73 + 16 bytes (x, v, C, the state, the id, the
        // move code and the order, each once), plus its grid and one wave of tiles on 2
        // threads: 6.3e9 bytes; with every block's tiles (a distributed run), 7.6e9.
        let need = cube_bytes(512, Body::<3, Fluid>::bytes_per_particle(), Some(2));
        assert!((6.0e9..6.8e9).contains(&need), "{need}");
        let all = cube_bytes(512, Body::<3, Fluid>::bytes_per_particle(), None);
        assert!((7.2e9..8.2e9).contains(&all), "{all}");
        let e = fits("fluid-64m", need, Some(5.0 * (1u64 << 30) as f64)).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("fluid-64m") && text.contains("5.0 GiB"),
            "{text}"
        );
        assert!(fits("fluid-64m", need, Some(2.0 * need)).is_ok());
        assert!(fits("fluid-64m", need, None).is_ok());
    }
}
