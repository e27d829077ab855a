//! The problems of the stability study, each a small 2D `Simulation` built directly: a block of
//! one material dropped onto the floor of a box (impact, then settling), and a water column
//! collapsing in the box (sloshing, then settling). One run of either at one time-step rule is a
//! [`Run`]: it records the mechanical energy every step, stops where the divergence guard fires
//! (or, if asked, where the energy leaves its budget), and keeps a time history.

use crate::StudyError;
use crate::point::settings_text;
use firn_material::{FixedCorotated, Fluid, MaterialError, NeoHookean, Sand, Snow};
use firn_math::{KernelKind, Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, ParticleTensor, SimConfig, SimError, Simulation, Transfer};
use std::sync::Arc;

/// Side of the dropped block (m).
pub(crate) const BLOCK: Real = 0.2;
/// Gap between the block's bottom and the floor at the start (m): it lands at
/// `sqrt(2 g GAP)` = 1.4 m/s after [`IMPACT`].
pub(crate) const GAP: Real = 0.1;
/// When the dropped block reaches the floor (s), `sqrt(2 GAP / g)`.
pub(crate) const IMPACT: f64 = 0.143;
/// Until this time (s) the dropped block is in free fall out of reach of the floor: 6.9 cm
/// above it, more than the widest (cubic) stencil's two cells at the coarsest dx (1/32 m).
pub(crate) const FREE_FALL: f64 = 0.08;
/// Width and height of the box (m), walls included.
const BOX: [Real; 2] = [0.5, 0.6];
/// Nodes of the wall layer on every face (the simulator's default).
const WALL_NODES: Real = 3.0;
/// Standard gravity (m/s^2), along -y.
const G: Real = 9.8;
/// Seed of the jittered sampling (every run samples the same particles).
const SEED: u64 = 7;

/// The materials of the map: the presets of the same names (`firn_scene::preset`), built with
/// the same constructors and parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Material {
    /// Weakly compressible water: Tait fluid, K = 1e5 Pa, gamma 7, 1000 kg/m^3 (c = 10 m/s).
    Water,
    /// Soft fixed-corotated jelly: E = 2e4 Pa, nu = 0.3, 1000 kg/m^3 (c = 5.2 m/s).
    Jelly,
    /// Neo-Hookean rubber, nearly incompressible: E = 1e6 Pa, nu = 0.45, 1100 kg/m^3
    /// (c = 59 m/s).
    Rubber,
    /// Stomakhin et al. 2013's snow (c = 20 m/s fresh, stiffer where compacted).
    Snow,
    /// Klar et al. 2016's sand (c = 15 m/s).
    Sand,
}

impl Material {
    /// Every material, in the map's row order.
    pub(crate) const ALL: [Material; 5] = [
        Material::Water,
        Material::Jelly,
        Material::Rubber,
        Material::Snow,
        Material::Sand,
    ];

    /// The preset's name (a point's `material`).
    pub(crate) fn name(self) -> &'static str {
        match self {
            Material::Water => "water",
            Material::Jelly => "jelly",
            Material::Rubber => "rubber",
            Material::Snow => "snow",
            Material::Sand => "sand",
        }
    }

    /// The constitutive model, as scene files name it.
    pub(crate) fn model(self) -> &'static str {
        match self {
            Material::Water => "fluid",
            Material::Jelly => "fixed-corotated",
            Material::Rubber => "neo-hookean",
            Material::Snow => "snow",
            Material::Sand => "sand",
        }
    }

    /// A body of this material with particles at `x`, at rest, each of volume `vol`.
    fn body(self, x: Vec<Vector2>, vol: Real) -> Result<AnyBody<2>, MaterialError> {
        let v = vec![Vector2::zeros(); x.len()];
        let name = self.name();
        Ok(match self {
            Material::Water => Box::new(Body::new(name, Fluid::new(1e5, 7.0, 1000.0)?, x, v, vol)),
            Material::Jelly => Box::new(Body::new(
                name,
                FixedCorotated::new(2e4, 0.3, 1000.0)?,
                x,
                v,
                vol,
            )),
            Material::Rubber => Box::new(Body::new(
                name,
                NeoHookean::new(1e6, 0.45, 1100.0)?,
                x,
                v,
                vol,
            )),
            Material::Snow => Box::new(Body::new(name, Snow::stomakhin_2013(), x, v, vol)),
            Material::Sand => Box::new(Body::new(name, Sand::klar_2016(), x, v, vol)),
        })
    }
}

/// What is simulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Problem {
    /// A [`BLOCK`]-sided square dropped from [`GAP`] above the floor, centred in the box.
    Drop,
    /// A water column as wide as the block and 1.5 times as tall against the left wall,
    /// released at rest: it collapses, sloshes across the box and settles.
    Slosh,
}

impl Problem {
    /// The problem's name (a point's `problem`).
    pub(crate) fn name(self) -> &'static str {
        match self {
            Problem::Drop => "drop",
            Problem::Slosh => "slosh",
        }
    }
}

/// How a run chooses its time step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Stepping {
    /// Adaptive, `dt = cfl dx / (c + |v|max)` (the simulator's rule), at any CFL number: the
    /// study steps the simulation itself, so the configuration's (0, 1] does not bound it.
    Cfl(f64),
    /// A fixed `dt = cfl dx / c` with `c` the material's wave speed at rest: the rule of a
    /// user who picks one dt for the scene.
    FixedCfl(f64),
}

impl Stepping {
    /// The CFL number.
    pub(crate) fn cfl(self) -> f64 {
        match self {
            Stepping::Cfl(c) | Stepping::FixedCfl(c) => c,
        }
    }
}

/// The settings of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Setup {
    /// The problem.
    pub problem: Problem,
    /// The material.
    pub material: Material,
    /// Transfer scheme.
    pub transfer: Transfer,
    /// Interpolation kernel.
    pub kernel: KernelKind,
    /// Grid spacing (m).
    pub dx: Real,
    /// Particles per cell.
    pub ppc: u32,
    /// Simulated time (s).
    pub duration: f64,
    /// The time-step rule.
    pub stepping: Stepping,
}

impl Setup {
    /// The settings in words.
    pub(crate) fn settings(&self) -> String {
        settings_text(
            f64::from(self.dx),
            self.ppc,
            &self.kernel.to_string(),
            &self.transfer.to_string(),
            self.stepping.cfl(),
        )
    }

    /// The study's error for a run of these settings that could not be set up.
    fn error(&self, source: firn_validate::ValidateError) -> StudyError {
        StudyError::Point {
            problem: self.problem.name().into(),
            settings: self.settings(),
            source: Box::new(source),
        }
    }

    /// The height of the floor: the top of the bottom wall layer (m).
    fn floor(&self) -> Real {
        WALL_NODES * self.dx
    }

    /// The simulation at t = 0.
    pub(crate) fn build(&self, pool: Arc<rayon::ThreadPool>) -> Result<Simulation<2>, StudyError> {
        let floor = self.floor();
        let shape = match self.problem {
            Problem::Drop => {
                let x0 = 0.5 * (BOX[0] - BLOCK);
                Shape::Box {
                    min: Vector2::new(x0, floor + GAP),
                    max: Vector2::new(x0 + BLOCK, floor + GAP + BLOCK),
                }
            }
            Problem::Slosh => Shape::Box {
                min: Vector2::new(floor, floor),
                max: Vector2::new(floor + BLOCK, floor + 1.5 * BLOCK),
            },
        };
        let (x, vol) = sample(&shape, self.dx, self.ppc, Sampling::Jittered, SEED);
        let body = self
            .material
            .body(x, vol)
            .map_err(|e| self.error(firn_validate::ValidateError::Setup(e.to_string())))?;
        let cfg = SimConfig::<2> {
            domain_max: BOX,
            transfer: self.transfer,
            kernel: self.kernel,
            // The study takes every step itself (`dt = cfl * stable_dt()`), so the
            // configuration's CFL is 1 and `stable_dt` is `dx / (c + |v|max)`.
            cfl: 1.0,
            ..SimConfig::<2>::unit_box(self.dx)
        };
        Simulation::new(cfg, vec![body], pool).map_err(|e| self.error(e.into()))
    }
}

/// Kinetic plus gravitational potential energy of every particle (J per metre of depth in 2D):
/// `KE - sum m g . x`, in f64, with the potential's zero at the origin. Stored elastic energy is
/// left out, so this is a lower bound of the total mechanical energy, which no physical run
/// raises: where it exceeds the initial total (all potential, the block at rest and
/// undeformed), the run has made energy.
///
/// The simulator measures only the kinetic part today (`Diagnostics::kinetic_energy`). Switch
/// to `Diagnostics::total_energy` (with the gravitational and elastic parts) once it lands:
/// the elastic part makes the bound tighter, so the limits could only fall.
pub fn mechanical_energy<const D: usize>(sim: &Simulation<D>) -> f64 {
    let g = sim.config().gravity;
    let potential: f64 = sim
        .bodies()
        .iter()
        .map(|b| {
            let m = f64::from(b.particle_mass());
            let height: f64 = b
                .positions()
                .iter()
                .map(|x| {
                    (0..D)
                        .map(|a| f64::from(g[a]) * f64::from(x[a]))
                        .sum::<f64>()
                })
                .sum();
            -m * height
        })
        .sum();
    sim.diagnostics().kinetic_energy + potential
}

/// The energy's reference scale of a run (J per metre): the initial potential energy above
/// the floor, `M g (y_cm - y_floor)`, never near zero since every problem starts above it.
fn energy_scale(sim: &Simulation<2>, floor: Real) -> f64 {
    sim.bodies()
        .iter()
        .map(|b| {
            let m = f64::from(b.particle_mass());
            let h: f64 = b.positions().iter().map(|x| f64::from(x.y - floor)).sum();
            m * f64::from(G) * h
        })
        .sum()
}

/// Particle-scale noise of a per-particle quantity: the RMS over the particles (of equal mass)
/// of the norm of each particle's `values` minus the mean of the other particles' in the 3x3
/// cells around its own. A smooth field adds about its gradient times dx; particle-scale noise
/// (FLIP's, the null space's) adds its full size.
fn neighbour_noise<const K: usize>(x: &[Vector2], values: &[[f64; K]], dx: Real) -> f64 {
    let mut cells: std::collections::HashMap<(i32, i32), ([f64; K], usize)> =
        std::collections::HashMap::new();
    let cell = |x: &Vector2| ((x.x / dx).floor() as i32, (x.y / dx).floor() as i32);
    for (x, v) in x.iter().zip(values) {
        let e = cells.entry(cell(x)).or_insert(([0.0; K], 0));
        for (s, v) in e.0.iter_mut().zip(v) {
            *s += v;
        }
        e.1 += 1;
    }
    let (mut sum, mut n) = (0.0, 0usize);
    for (x, v) in x.iter().zip(values) {
        let (i, j) = cell(x);
        let (mut s, mut k) = (v.map(|c| -c), 0usize);
        for di in -1..=1 {
            for dj in -1..=1 {
                if let Some((c, m)) = cells.get(&(i + di, j + dj)) {
                    for (s, c) in s.iter_mut().zip(c) {
                        *s += c;
                    }
                    k += m;
                }
            }
        }
        if k > 1 {
            let k = (k - 1) as f64;
            sum += v
                .iter()
                .zip(&s)
                .map(|(v, s)| (v - s / k).powi(2))
                .sum::<f64>();
            n += 1;
        }
    }
    (sum / n.max(1) as f64).sqrt()
}

/// Velocity noise (m/s) of the first body: [`neighbour_noise`] of the particle velocities.
pub(crate) fn velocity_noise(sim: &Simulation<2>) -> f64 {
    let b = &sim.bodies()[0];
    let v: Vec<[f64; 2]> = b
        .velocities()
        .iter()
        .map(|v| [f64::from(v.x), f64::from(v.y)])
        .collect();
    neighbour_noise(b.positions(), &v, sim.config().dx)
}

/// Strain noise (1) of the first body: [`neighbour_noise`] of the particles' Hencky strains
/// (the three components `xx`, `yy` and `xy`, the last counted twice as in the Frobenius
/// norm): the particle-scale pattern of deformation the grid cannot see, the null space.
pub(crate) fn strain_noise(sim: &Simulation<2>) -> f64 {
    let b = &sim.bodies()[0];
    let mut strains = Vec::new();
    b.tensors(ParticleTensor::HenckyStrain, &mut strains);
    let e: Vec<[f64; 3]> = strains
        .iter()
        .map(|e| {
            let xy = std::f64::consts::SQRT_2 * f64::from(e[(0, 1)]);
            [f64::from(e[(0, 0)]), f64::from(e[(1, 1)]), xy]
        })
        .collect();
    neighbour_noise(b.positions(), &e, sim.config().dx)
}

/// One sample of a run's history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Sample {
    /// Time (s).
    pub t: f64,
    /// `(E(t) - E(0)) / scale`: the energy's growth relative to [`energy_scale`].
    pub energy: f64,
    /// Kinetic energy relative to the scale.
    pub kinetic: f64,
    /// Fastest particle speed (m/s).
    pub max_speed: f64,
    /// [`velocity_noise`] (m/s).
    pub noise: f64,
    /// [`strain_noise`] (1).
    pub strain_noise: f64,
}

/// Why a run stopped before its end.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Stop {
    /// The divergence guard fired: `step` returned this error.
    Guard(SimError),
    /// The energy rose above the watch's `stop_above`.
    Energy,
}

/// What one run measured.
#[derive(Clone, Debug)]
pub(crate) struct Run {
    /// The largest `(E(t) - E(0)) / scale` of the run (up to where it stopped).
    pub energy_growth: f64,
    /// The time the energy first rose above the budget, if it did.
    pub energy_exceeded_at: Option<f64>,
    /// Why it stopped early, if it did.
    pub stop: Option<Stop>,
    /// Simulated time reached (s).
    pub time: f64,
    /// Particles.
    pub particles: usize,
    /// The fastest wave speed of the material at rest (m/s).
    pub wave_speed: f64,
    /// Steps taken.
    pub steps: u64,
    /// Largest heap footprint seen (bytes).
    pub heap_bytes: usize,
    /// Wall time (s).
    pub wall_s: f64,
    /// `samples` evenly spaced samples, if asked (plus the last state).
    pub history: Vec<Sample>,
    /// Kinetic energy over the last fifth of the run, relative to the scale (mean of the
    /// samples there; NaN if none).
    pub late_kinetic: f64,
    /// Velocity noise over the last fifth of the run (mean of the samples there; NaN if none).
    pub late_noise: f64,
}

impl Run {
    /// When the run failed (s): where its energy first left the budget, or else where the
    /// guard stopped it; `None` if neither happened.
    pub(crate) fn failed_at(&self) -> Option<f64> {
        self.energy_exceeded_at
            .or_else(|| self.stop.as_ref().map(|_| self.time))
    }
}

/// How a run is watched.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Watch {
    /// The energy budget: growth above this fraction of the scale fails the run.
    pub budget: f64,
    /// Stop at the first step whose growth exceeds this (the budget for a bisection trial,
    /// which needs no more; higher to watch a failure develop; infinite: never).
    pub stop_above: f64,
    /// Samples of the history (0: none).
    pub samples: usize,
}

/// Runs `setup` on `pool` until its duration, the guard, or (if asked) the energy stops it.
pub(crate) fn run(
    setup: &Setup,
    watch: Watch,
    pool: Arc<rayon::ThreadPool>,
) -> Result<Run, StudyError> {
    let started = std::time::Instant::now();
    let mut sim = setup.build(pool)?;
    let e0 = mechanical_energy(&sim);
    let scale = energy_scale(&sim, setup.floor());
    let fixed_dt = match setup.stepping {
        Stepping::FixedCfl(k) => Some(k * f64::from(setup.dx) / f64::from(sim.wave_speed())),
        Stepping::Cfl(_) => None,
    };
    let mut out = Run {
        energy_growth: 0.0,
        energy_exceeded_at: None,
        stop: None,
        time: 0.0,
        particles: sim.num_particles(),
        wave_speed: f64::from(sim.wave_speed()),
        steps: 0,
        heap_bytes: sim.heap_bytes(),
        wall_s: 0.0,
        history: Vec::new(),
        late_kinetic: 0.0,
        late_noise: 0.0,
    };
    let every = setup.duration / watch.samples.max(1) as f64;
    let late_from = 0.8 * setup.duration;
    let (mut next_sample, mut late) = (0.0, (0.0, 0.0, 0usize));
    let sample = |sim: &Simulation<2>, e: f64, out: &mut Run, late: &mut (f64, f64, usize)| {
        let max_speed = sim
            .bodies()
            .iter()
            .map(|b| f64::from(b.max_speed()))
            .fold(0.0, f64::max);
        let s = Sample {
            t: sim.time(),
            energy: (e - e0) / scale,
            kinetic: sim.diagnostics().kinetic_energy / scale,
            max_speed,
            noise: velocity_noise(sim),
            strain_noise: strain_noise(sim),
        };
        if s.t >= late_from {
            late.0 += s.kinetic;
            late.1 += s.noise;
            late.2 += 1;
        }
        out.history.push(s);
        out.heap_bytes = out.heap_bytes.max(sim.heap_bytes());
    };
    let mut e = e0;
    loop {
        if watch.samples > 0 && sim.time() >= next_sample - 1e-12 {
            sample(&sim, e, &mut out, &mut late);
            next_sample += every;
        }
        if sim.time() >= setup.duration {
            break;
        }
        let dt = match (fixed_dt, setup.stepping) {
            (Some(dt), _) => dt,
            (None, s) => s.cfl() * sim.stable_dt(),
        };
        let dt = dt.min(setup.duration - sim.time());
        if let Err(err) = sim.step(dt) {
            out.stop = Some(Stop::Guard(err));
            break;
        }
        e = mechanical_energy(&sim);
        let growth = (e - e0) / scale;
        out.energy_growth = out.energy_growth.max(growth);
        if growth > watch.budget && out.energy_exceeded_at.is_none() {
            out.energy_exceeded_at = Some(sim.time());
        }
        if growth > watch.stop_above {
            out.stop = Some(Stop::Energy);
            break;
        }
        // The last step lands on the duration exactly.
        if setup.duration - sim.time() < 1e-9 * setup.duration {
            break;
        }
    }
    if watch.samples > 0 && out.history.last().is_none_or(|s| s.t < sim.time()) {
        sample(&sim, e, &mut out, &mut late);
    }
    out.time = sim.time();
    out.steps = sim.steps();
    out.heap_bytes = out.heap_bytes.max(sim.heap_bytes());
    // Not measured (NaN) when no sample fell in the last fifth: unsampled, or stopped early.
    let n = late.2 as f64;
    (out.late_kinetic, out.late_noise) = if late.2 > 0 {
        (late.0 / n, late.1 / n)
    } else {
        (f64::NAN, f64::NAN)
    };
    out.wall_s = started.elapsed().as_secs_f64();
    Ok(out)
}
