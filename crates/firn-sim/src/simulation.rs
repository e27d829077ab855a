//! The simulation: bodies, the shared sparse grid, time, and the step loop.

use crate::body::{AnyBody, ParticleTensor};
use crate::config::{SimConfig, Transfer};
use crate::error::SimError;
use crate::transfer::StepCtx;
use firn_grid::SparseGrid;
use firn_math::{Matrix, Real, Vector};
use std::sync::Arc;

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepStats {
    /// Time step taken (s).
    pub dt: f64,
    /// Active grid blocks (owned and ghost).
    pub active_blocks: usize,
    /// Fastest particle speed after the step (m/s).
    pub max_speed: Real,
    /// This rank's particles whose G2P read no ghost block: in a distributed step they are
    /// advanced while the owners' velocities travel ([`crate::Simulation::step_with`]); in
    /// one process, all of them.
    pub interior_particles: usize,
}

/// A running MPM simulation in dimension `D`.
pub struct Simulation<const D: usize> {
    pub(crate) config: SimConfig<D>,
    pub(crate) bodies: Vec<AnyBody<D>>,
    pub(crate) grid: SparseGrid<D>,
    pub(crate) pool: Arc<rayon::ThreadPool>,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) max_speed: Real,
    /// Fastest wave speed seen on the particles in the last G2P (hardening materials).
    pub(crate) max_wave: Real,
    pub(crate) runaway: Real,
    /// The error that stopped the run; later steps return it again.
    pub(crate) failed: Option<SimError>,
    /// Fractional particles owed by each emitter.
    pub(crate) emit_debt: Vec<f64>,
    /// The id the next created particle gets: the bodies' particles are numbered
    /// consecutively in body order at construction, emitted ones continue from there, and an
    /// id is never reused.
    pub(crate) next_id: u32,
    pub(crate) binned: bool,
    /// The last P2G's waves, kept while the particle blocks stay.
    pub(crate) wave_plan: crate::waves::KeptPlan,
}

impl<const D: usize> Simulation<D> {
    /// A simulation of `bodies` under `config`, run on `pool` (the caller picks the threads).
    ///
    /// Checks the configuration (positive dx, at least `2 * wall thickness + 2` cells per axis,
    /// a fixed dt under the stable limit, every particle's stencil inside the domain).
    /// Renumbers the particles so ids run `0..n` over all bodies in body order.
    pub fn new(
        config: SimConfig<D>,
        mut bodies: Vec<AnyBody<D>>,
        pool: Arc<rayon::ThreadPool>,
    ) -> Result<Self, SimError> {
        let next_id = number_bodies(&mut bodies)?;
        let max_speed = pool.install(|| bodies.iter().map(|b| b.max_speed()).fold(0.0, Real::max));
        Self::with_ids(config, bodies, pool, next_id, max_speed)
    }

    /// As [`Simulation::new`] for bodies that already carry their ids, with `next_id` the id
    /// the next created particle gets and `max_speed` the fastest initial particle speed of the
    /// whole scene: one rank of a distributed run built with only its own particles
    /// (`Scene::build_part`) starts exactly as the whole scene would.
    pub fn with_ids(
        config: SimConfig<D>,
        bodies: Vec<AnyBody<D>>,
        pool: Arc<rayon::ThreadPool>,
        next_id: u32,
        max_speed: Real,
    ) -> Result<Self, SimError> {
        config.check()?;
        let cells = config.cells();
        let channels = config.transfer.channels(D).count();
        let n_emitters = config.emitters.len();
        let mut sim = Simulation {
            grid: SparseGrid::new(channels),
            bodies,
            pool,
            time: 0.0,
            steps: 0,
            max_speed: 0.0,
            max_wave: 0.0,
            runaway: 0.0,
            failed: None,
            emit_debt: vec![0.0; n_emitters],
            next_id,
            binned: false,
            wave_plan: Default::default(),
            config,
        };
        // Every particle must start inside the domain, clear of the stencil's reach.
        let origin = Vector::<D>::from(sim.config.domain_min);
        for b in &sim.bodies {
            for (i, x) in b.positions().iter().enumerate() {
                crate::place::check_start(
                    &origin,
                    sim.config.dx,
                    cells,
                    sim.config.kernel,
                    (b.name(), i),
                    x,
                )?;
            }
        }
        sim.max_speed = max_speed;
        sim.runaway = sim.config.max_speed.unwrap_or_else(|| {
            let extent = (0..D)
                .map(|a| sim.config.domain_max[a] - sim.config.domain_min[a])
                .fold(0.0, Real::max);
            let g = Vector::<D>::from(sim.config.gravity).norm();
            100.0 * sim.wave_speed().max(sim.max_speed).max((g * extent).sqrt())
        });
        if let Some(dt) = sim.config.fixed_dt {
            let limit = sim.stable_dt();
            if !(dt > 0.0 && dt <= limit) {
                return Err(SimError::DtTooLarge {
                    dt,
                    limit,
                    cfl: sim.config.cfl,
                    dx: sim.config.dx,
                    wave_speed: sim.wave_speed(),
                    max_speed: sim.max_speed,
                });
            }
        }
        Ok(sim)
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig<D> {
        &self.config
    }

    /// Run the next steps on `pool`. A step gives the same bits on any number of threads, so
    /// this changes only how fast the run goes (`firn bench --scaling` alternates two pools
    /// step by step to time one against the other under the same load).
    pub fn set_pool(&mut self, pool: Arc<rayon::ThreadPool>) {
        self.pool = pool;
    }

    /// Choose the scatter and gather kernels ([`SimConfig::lanes`]); the state is untouched.
    pub fn set_lanes(&mut self, lanes: crate::Lanes) {
        self.config.lanes = lanes;
    }

    /// The bodies.
    pub fn bodies(&self) -> &[AnyBody<D>] {
        &self.bodies
    }

    /// The bodies, mutable (set velocities before running, for instance).
    pub fn bodies_mut(&mut self) -> &mut [AnyBody<D>] {
        &mut self.bodies
    }

    /// The sparse grid as of the last step.
    pub fn grid(&self) -> &SparseGrid<D> {
        &self.grid
    }

    /// The sparse grid, mutable: set its [`firn_grid::Ownership`] (a distributed run owns a
    /// Morton range) or add ghost contributions between the step phases.
    pub fn grid_mut(&mut self) -> &mut SparseGrid<D> {
        &mut self.grid
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Total particle count.
    pub fn num_particles(&self) -> usize {
        self.bodies.iter().map(|b| b.len()).sum()
    }

    /// Fastest material wave speed `c` (m/s): the stiffest material drives the time step.
    pub fn wave_speed(&self) -> Real {
        self.bodies
            .iter()
            .map(|b| b.wave_speed())
            .fold(0.0, Real::max)
    }

    /// The adaptive step `cfl dx / (c + |v|max)` (s) for the current state.
    pub fn stable_dt(&self) -> f64 {
        let c = self.wave_speed().max(self.max_wave);
        let emitted = self
            .config
            .emitters
            .iter()
            .map(|e| Vector::<D>::from(e.velocity).norm())
            .fold(0.0, Real::max);
        let denom = (c + self.max_speed.max(emitted)).max(1e-12) as f64;
        self.config.cfl as f64 * self.config.dx as f64 / denom
    }

    /// Speed (m/s) above which a particle is called runaway by the divergence guard.
    pub fn runaway_speed(&self) -> Real {
        self.runaway
    }

    /// `kind` of every particle, body by body in stored order (the rows of the output files),
    /// computed on the simulation's pool.
    pub fn particle_tensors(&self, kind: ParticleTensor) -> Vec<Matrix<D>> {
        let mut out = Vec::with_capacity(self.num_particles());
        self.pool.install(|| {
            for b in &self.bodies {
                b.tensors(kind, &mut out);
            }
        });
        out
    }

    /// The per-particle scalars the bodies' models export beyond `J`, each once, in body
    /// order (the columns of a multi-material PLY file).
    pub fn output_columns(&self) -> Vec<firn_material::Column> {
        let mut cols: Vec<firn_material::Column> = Vec::new();
        for c in self.bodies.iter().flat_map(|b| b.columns()) {
            if !cols.iter().any(|k| k.name == c.name) {
                cols.push(*c);
            }
        }
        cols
    }

    /// Bytes held by particles and grid (for memory reports).
    pub fn heap_bytes(&self) -> usize {
        self.grid.heap_bytes() + self.bodies.iter().map(|b| b.heap_bytes()).sum::<usize>()
    }

    pub(crate) fn step_ctx(&self, dt: f64) -> StepCtx<D> {
        let cells = self.config.cells();
        // A particle is inside while its whole stencil lies on domain nodes 0 ..= cells.
        let reach = (self.config.kernel.width() as Real - 1.0) * 0.5;
        let mut hi = Vector::<D>::zeros();
        for a in 0..D {
            hi[a] = cells[a] as Real - reach;
        }
        StepCtx {
            origin: Vector::<D>::from(self.config.domain_min),
            dx: self.config.dx,
            inv_dx: 1.0 / self.config.dx,
            dt: dt as Real,
            transfer: self.config.transfer,
            lo: reach,
            hi,
            max_speed: self.runaway,
            min_volume_ratio: self.config.min_volume_ratio,
            lanes: self.config.lanes,
            mirrors: self.mirrors(),
        }
    }

    /// The mirrors of the clamped planes ([`crate::clamp`]).
    pub(crate) fn mirrors(&self) -> crate::clamp::Mirrors {
        crate::clamp::Mirrors::of(
            &self.config.walls,
            &self.config.cells(),
            &self.config.colliders,
            &self.config.domain_min,
            self.config.dx,
        )
    }
}

/// Number the particles `0..n` over all bodies in body order; returns `n`.
fn number_bodies<const D: usize>(bodies: &mut [AnyBody<D>]) -> Result<u32, SimError> {
    let mut next_id = 0u32;
    for b in bodies.iter_mut() {
        let first = next_id;
        next_id = u32::try_from(b.len())
            .ok()
            .and_then(|n| next_id.checked_add(n))
            .ok_or_else(|| SimError::Config {
                field: "body",
                value: format!("`{}` ({} particles)", b.name(), b.len()),
                reason: format!(
                    "the bodies hold more than {} particles, the most that get distinct ids",
                    u32::MAX
                ),
            })?;
        b.number_from(first);
    }
    Ok(next_id)
}

impl<const D: usize> SimConfig<D> {
    /// The checks [`Simulation::new`] makes of the configuration alone (positive dx, a cfl in
    /// (0, 1], a domain with extent, FLIP's alpha in [0, 1], a volume-ratio floor in [0, 1),
    /// finite emitter rates >= 0, clamped colliders that have a mirror (`clamp.rs`), walls at
    /// least the stencil wide, at least
    /// `2 * wall thickness + 2` cells per axis).
    pub fn check(&self) -> Result<(), SimError> {
        let config = self;
        if !(config.dx.is_finite() && config.dx > 0.0) {
            return Err(SimError::Config {
                field: "dx",
                value: config.dx.to_string(),
                reason: "must be a finite length > 0".into(),
            });
        }
        if !(config.cfl > 0.0 && config.cfl <= 1.0) {
            return Err(SimError::Config {
                field: "cfl",
                value: config.cfl.to_string(),
                reason: "must be in (0, 1]".into(),
            });
        }
        for a in 0..D {
            // Also refuses NaN bounds.
            if config.domain_max[a].partial_cmp(&config.domain_min[a])
                != Some(std::cmp::Ordering::Greater)
            {
                return Err(SimError::Config {
                    field: "domain",
                    value: format!("{:?} .. {:?}", config.domain_min, config.domain_max),
                    reason: "max must exceed min on every axis".into(),
                });
            }
        }
        if let Transfer::Flip { alpha } = config.transfer
            && !(0.0..=1.0).contains(&alpha)
        {
            return Err(SimError::Config {
                field: "flip_alpha",
                value: alpha.to_string(),
                reason: "must be in [0, 1]".into(),
            });
        }
        if !(0.0..1.0).contains(&config.min_volume_ratio) {
            return Err(SimError::Config {
                field: "min_volume_ratio",
                value: config.min_volume_ratio.to_string(),
                reason: "must be in [0, 1) (0 turns the floor off)".into(),
            });
        }
        for (k, e) in config.emitters.iter().enumerate() {
            if !(e.rate.is_finite() && e.rate >= 0.0) {
                return Err(SimError::Config {
                    field: "emitter rate",
                    value: format!("{} (emitter {k})", e.rate),
                    reason: "must be a finite number of particles per second >= 0; lower the \
                             emitter's flow_rate"
                        .into(),
                });
            }
        }
        crate::clamp::check(config)?;
        if config.walls.thickness < 3 {
            return Err(SimError::Config {
                field: "wall_thickness",
                value: config.walls.thickness.to_string(),
                reason: "must be at least 3 nodes (the stencil width); thinner walls let \
                         material reach the edge of the grid"
                    .into(),
            });
        }
        let min_cells = 2 * config.walls.thickness as i32 + 2;
        let cells = config.cells();
        if cells.iter().any(|&n| n < min_cells) {
            return Err(SimError::Config {
                field: "dx",
                value: config.dx.to_string(),
                reason: format!(
                    "the domain is only {cells:?} cells; it needs at least {min_cells} per axis"
                ),
            });
        }
        Ok(())
    }
}
