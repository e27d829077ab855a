//! Energy budgets over time of two problems, parameterised by their numerical settings
//! (`firn study energy` runs them): two elastic discs colliding without gravity or walls
//! (Sulsky, Chen and Schreyer 1994), whose continuum keeps its energy, and a dam break in a
//! tank with slip walls, whose energy can only decrease.
//!
//! Every step records the kinetic energy (with the affine part of APIC and MLS), the stored
//! energy of the material and the gravitational energy above the tank's floor, so a study can
//! form the time-centred total ([`EnergyHistory::centred`]).

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::NeoHookean;
use firn_math::{Kernel, KernelKind, Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, SimError, Simulation};
use std::sync::Arc;

/// Radius of each disc of the collision (m), as in Sulsky, Chen and Schreyer 1994.
pub const DISC_RADIUS: f64 = 0.2;
/// Speed of each disc along each axis before the collision (m/s): `(0.1, 0.1)` and
/// `(-0.1, -0.1)`.
pub const DISC_SPEED: f64 = 0.1;
/// Young's modulus of the discs (Pa).
pub const DISC_E: f64 = 1000.0;
/// Poisson's ratio of the discs.
pub const DISC_NU: f64 = 0.3;
/// Density of the discs (kg/m^3).
pub const DISC_RHO: f64 = 1000.0;
/// How long the collision runs (s): the discs touch at 1.08 s (their grid stencils meet a
/// little before: the energy exchange starts near 0.9 s), part again by about 2.1 s and travel
/// apart, still vibrating, to the end.
pub const COLLISION_END: f64 = 3.0;
/// Room around the unit square of Sulsky's discs (m): the discs' centres start 0.25 m from
/// its corners and come back no further, so no particle reaches the walls' nodes (3 nodes,
/// at most 0.15 m at the coarsest dx of 0.05 m).
const COLLISION_MARGIN: Real = 0.5;

/// The dam break's column width `a` (m); its height is `2 a` (`dam_break_run`'s geometry).
pub const DAM_WIDTH: f64 = crate::dam_break::WIDTH as f64;
/// How long the dam break runs (s): the surge reaches the far wall at about 0.4 s, runs up it
/// and has fallen back onto the floor by 1 s.
pub const DAM_END: f64 = 1.0;
/// A time at which the surge still runs over the dry floor, before it reaches the far wall
/// (s): Martin and Moyce's `T = 4.034` (`t sqrt(2 g / a)`), where their front is at 4.9 `a`
/// and the simulated ones lead it by under a third, short of the far wall at 7.7 `a`.
pub const DAM_SURGE_TIME: f64 = 4.034 / 14.0;

/// The energies of one instant (J), summed in `f64` over every particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergySample {
    /// Simulated time (s).
    pub t: f64,
    /// `1/2 m |v|^2` of the particles' velocities
    /// ([`firn_sim::Diagnostics::kinetic_energy`]).
    pub kinetic: f64,
    /// The kinetic energy of APIC's and MLS's affine velocity field, `1/2 m D_s |C|^2` (zero
    /// for PIC and FLIP, which keep no `C`): the particle's share of the energy P2G puts on
    /// the grid, which the diagnostics leave out.
    pub affine: f64,
    /// Stored (elastic) energy of the material ([`firn_sim::Diagnostics::elastic_energy`]).
    pub elastic: f64,
    /// Gravitational energy `m g (y - y_floor)` above the problem's floor (zero without
    /// gravity).
    pub gravity: f64,
}

impl EnergySample {
    /// The kinetic energy with the affine part (J).
    pub fn moving(&self) -> f64 {
        self.kinetic + self.affine
    }

    /// The energy the stresses and gravity can give back (J): elastic + gravitational.
    pub fn potential(&self) -> f64 {
        self.elastic + self.gravity
    }

    /// Kinetic (with the affine part) + elastic + gravitational (J), as it is after a step.
    pub fn total(&self) -> f64 {
        self.moving() + self.potential()
    }
}

/// What one run recorded: the energies at the start and after every step.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyHistory {
    /// The start, then one sample after each step.
    pub samples: Vec<EnergySample>,
    /// What the run cost.
    pub cost: RunCost,
    /// What stopped the run before its end time, if anything (the samples end before it).
    pub failure: Option<SimError>,
}

impl EnergyHistory {
    /// The total energy at the start (J).
    pub fn initial(&self) -> f64 {
        self.samples.first().map_or(f64::NAN, EnergySample::total)
    }

    /// The time-centred total of every sample (J): `K(v^n) + (U^(n-1) + U^n) / 2`, the kinetic
    /// energy after the step plus the mean of the potential energy before and after it (the
    /// start's plain total first). The stepper is symplectic Euler, whose plain total after a
    /// step swings by about `+-omega dt / 2` of the energy exchanged; the centred one does not.
    pub fn centred(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.samples.len());
        for (i, s) in self.samples.iter().enumerate() {
            out.push(match i {
                0 => s.total(),
                _ => s.moving() + 0.5 * (s.potential() + self.samples[i - 1].potential()),
            });
        }
        out
    }
}

/// The energies of `sim` now, the gravitational one above `floor` (m).
fn measure(sim: &Simulation<2>, floor: f64) -> EnergySample {
    let d = sim.diagnostics();
    let dx = f64::from(sim.config().dx);
    let dinv = match sim.config().kernel {
        KernelKind::Quadratic => firn_math::Quadratic::DINV,
        KernelKind::Cubic => firn_math::Cubic::DINV,
    };
    // D_s = dx^2 / DINV: sum_i w_ip (x_i - x_p)(x_i - x_p)^T = D_s I for B-splines.
    let ds = dx * dx / f64::from(dinv);
    let (mut affine, mut mass) = (0.0, 0.0);
    for b in sim.bodies() {
        let m = f64::from(b.particle_mass());
        mass += m * b.len() as f64;
        let c2: f64 = b
            .affine()
            .iter()
            .map(|c| c.iter().map(|&a| f64::from(a).powi(2)).sum::<f64>())
            .sum();
        affine += 0.5 * m * ds * c2;
    }
    let g = -f64::from(sim.config().gravity[1]);
    EnergySample {
        t: sim.time(),
        kinetic: d.kinetic_energy,
        affine,
        elastic: d.elastic_energy,
        gravity: d.gravitational_energy - mass * g * floor,
    }
}

/// Steps `sim` at its stable step (the last one shortened to land on `end`) and records the
/// energies after every step; a failed step ends the record.
fn record(mut sim: Simulation<2>, end: f64, floor: f64) -> EnergyHistory {
    let mut heap = sim.heap_bytes();
    let mut samples = vec![measure(&sim, floor)];
    let mut failure = None;
    while sim.time() < end * (1.0 - 1e-12) {
        let dt = sim.stable_dt().min(end - sim.time());
        if let Err(e) = sim.step(dt) {
            failure = Some(e);
            break;
        }
        if sim.steps() == 1 {
            heap = heap.max(sim.heap_bytes());
        }
        samples.push(measure(&sim, floor));
    }
    EnergyHistory {
        samples,
        cost: RunCost::of(&sim, heap),
        failure,
    }
}

/// Sulsky, Chen and Schreyer's 1994 collision at settings `num`: two neo-Hookean discs of
/// radius [`DISC_RADIUS`] centred at (0.25, 0.25) and (0.75, 0.75) of a unit square, moving
/// toward each other at [`DISC_SPEED`] along each axis, no gravity; the square sits
/// `0.5 m` inside the domain's walls, which nothing reaches. Runs for [`COLLISION_END`].
pub fn elastic_collision_run(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<EnergyHistory, ValidateError> {
    let dx = num.dx;
    let side = ((1.0 + 2.0 * COLLISION_MARGIN) / dx).ceil() * dx;
    let mut cfg = SimConfig::<2> {
        domain_max: [side, side],
        gravity: [0.0, 0.0],
        ..SimConfig::<2>::unit_box(dx)
    };
    num.configure(&mut cfg);
    let (mut x, mut v) = (Vec::new(), Vec::new());
    let mut volume = 0.0;
    for (at, sign) in [(0.25, 1.0), (0.75, -1.0)] {
        let centre = Vector2::repeat(COLLISION_MARGIN + at);
        let shape = Shape::Sphere {
            centre,
            radius: DISC_RADIUS as Real,
        };
        let (xs, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
        let speed = Vector2::repeat(sign * DISC_SPEED as Real);
        v.extend(std::iter::repeat_n(speed, xs.len()));
        x.extend(xs);
        volume = vol;
    }
    let m = NeoHookean::new(DISC_E as Real, DISC_NU as Real, DISC_RHO as Real)
        .map_err(|e| ValidateError::Setup(e.to_string()))?;
    let body: AnyBody<2> = Box::new(Body::new("discs", m, x, v, volume));
    let sim = Simulation::new(cfg, vec![body], pool)?;
    Ok(record(sim, COLLISION_END, 0.0))
}

/// The dam break at settings `num`: `dam_break_run`'s water column (width [`DAM_WIDTH`],
/// height twice that, Tait water of sound speed 10 m/s) collapsing against the back wall of
/// the same tank with slip walls, run for [`DAM_END`]; the gravitational energy is measured
/// above the tank's floor.
pub fn dam_break_energy_run(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<EnergyHistory, ValidateError> {
    let (sim, wall) = crate::dam_break::dam_break_tank(num, pool)?;
    Ok(record(sim, DAM_END, f64::from(wall)))
}
