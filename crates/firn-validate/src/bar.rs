//! The vibrating bar: axial vibration of a fixed-free elastic bar in its first mode, with a
//! closed-form answer (Bardenhagen 2002; the standard MPM test). One parameterised problem,
//! shared by the `vibrating-bar` verification case and `firn study convergence`.

use crate::numerics::{Numerics, RunCost};
use crate::report::{CaseReport, ValidateError, rel};
use firn_material::FixedCorotated;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, Collider, ColliderShape, ContactKind, SimConfig, Simulation};
use std::sync::Arc;

/// Young's modulus of the bar (Pa).
pub const BAR_E: f64 = 100.0;
/// Density of the bar (kg/m^3).
pub const BAR_RHO: f64 = 1.0;
/// Length of the bar (m).
pub const BAR_LENGTH: f64 = 25.0;
/// Peak initial velocity of the first mode, at the free end (m/s).
pub const BAR_V0: f64 = 0.1;

/// How the bar is held.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BarEnds {
    /// Fixed at one end by a sticky plane collider on a grid node, free at the other: the
    /// standard test, length [`BAR_LENGTH`].
    #[default]
    FixedFree,
    /// Free at both ends, twice as long, in its first free-free mode, which is antisymmetric
    /// about the centre: each half is the fixed-free bar with its fixed end held by the other
    /// half instead of a collider. It measures the discretisation of the interior and the
    /// free end without the collider's boundary condition.
    FreeFree,
    /// The fixed-free bar held by a clamped plane ([`ContactKind::Clamped`]): the nodes behind
    /// the plane mirror those in front instead of being zeroed.
    Clamped,
}

impl std::fmt::Display for BarEnds {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BarEnds::FixedFree => "fixed-free",
            BarEnds::FreeFree => "free-free",
            BarEnds::Clamped => "clamped",
        })
    }
}

/// The settings of one vibrating-bar run. The physics (E, rho, L, v0) is fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarSettings {
    /// The numerical settings.
    pub num: Numerics,
    /// Thickness of the bar across its axis (m). With Poisson's ratio 0 the plane-strain bar is
    /// exactly the 1D bar at any thickness; the thickness only sets the cost.
    pub thickness: Real,
    /// How the bar is held.
    pub ends: BarEnds,
}

impl Default for BarSettings {
    /// The `vibrating-bar` case: dx = 0.25 m, 4 particles per cell, quadratic kernel, MLS,
    /// CFL 0.5, 1 m thick (4 cells).
    fn default() -> Self {
        BarSettings {
            num: Numerics::at(0.25),
            thickness: 1.0,
            ends: BarEnds::FixedFree,
        }
    }
}

/// What one vibrating-bar run measured, against the first mode's closed form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarMeasure {
    /// Period of `v_cm` from its first to its fourth zero crossing (s); NaN if fewer crossed.
    pub period: f64,
    /// The analytic period `4 L / sqrt(E / rho)` (s).
    pub period_exact: f64,
    /// Largest `|v_cm|` over `[T/4, 2T]` (m/s).
    pub amplitude: f64,
    /// The analytic amplitude of `v_cm`, `v0 / (beta L)` (m/s).
    pub amplitude_exact: f64,
    /// RMS over the run of `v_cm(t) - v_exact(t)`, relative to the analytic amplitude.
    pub history_error: f64,
    /// Zero crossings of `v_cm` seen over the two periods.
    pub crossings: usize,
    /// What the run cost.
    pub cost: RunCost,
}

impl BarMeasure {
    /// `|T - T_exact| / T_exact`.
    pub fn period_error(&self) -> f64 {
        rel(self.period, self.period_exact)
    }

    /// `|A - A_exact| / A_exact`.
    pub fn amplitude_error(&self) -> f64 {
        rel(self.amplitude, self.amplitude_exact)
    }
}

/// The bar's simulation and the x of its fixed point (a grid node). Fixed-free: the fixed end
/// is a sticky (or clamped) plane collider at `x0`, the bar lies along x from `x0` to `x0 + L`. Free-free:
/// the bar lies from `x0 - L` to `x0 + L`. Room for the walls and kernel on every side.
fn bar_simulation(
    s: &BarSettings,
    pool: Arc<rayon::ThreadPool>,
) -> Result<(Simulation<2>, Real), ValidateError> {
    let beta = std::f64::consts::PI / (2.0 * BAR_LENGTH);
    let dx = s.num.dx;
    // Margins of 8 cells clear the 3-node walls and the widest (cubic) stencil.
    let margin = 8.0 * dx;
    let behind = match s.ends {
        BarEnds::FixedFree | BarEnds::Clamped => 0.0,
        BarEnds::FreeFree => BAR_LENGTH as Real,
    };
    let x0 = ((2.0 + behind) / dx).ceil().max(8.0 + behind / dx) * dx;
    let y0 = margin;
    let mut cfg = SimConfig::<2> {
        domain_min: [0.0, 0.0],
        domain_max: [
            x0 + BAR_LENGTH as Real + margin + 1.0,
            y0 + s.thickness + margin,
        ],
        gravity: [0.0, 0.0],
        ..SimConfig::<2>::unit_box(dx)
    };
    s.num.configure(&mut cfg);
    if s.ends != BarEnds::FreeFree {
        cfg.colliders.push(Collider {
            shape: ColliderShape::Plane {
                point: [x0, 0.0],
                normal: [1.0, 0.0],
            },
            kind: if s.ends == BarEnds::Clamped {
                ContactKind::Clamped
            } else {
                ContactKind::Sticky
            },
            friction: 0.0,
            velocity: [0.0, 0.0],
        });
    }
    let shape = Shape::Box {
        min: Vector2::new(x0 - behind, y0),
        max: Vector2::new(x0 + BAR_LENGTH as Real, y0 + s.thickness),
    };
    let (x, vol) = sample(&shape, dx, s.num.ppc, Sampling::Lattice, 0);
    let v = x
        .iter()
        .map(|p| {
            let u = (BAR_V0 * (beta * f64::from(p.x - x0)).sin()) as Real;
            Vector2::new(u, 0.0)
        })
        .collect();
    // Poisson's ratio 0: plane strain is then exactly the 1D bar.
    let m = FixedCorotated::new(BAR_E as Real, 0.0, BAR_RHO as Real)
        .map_err(|e| ValidateError::Setup(e.to_string()))?;
    let body: AnyBody<2> = Box::new(Body::new("bar", m, x, v, vol));
    Ok((Simulation::new(cfg, vec![body], pool)?, x0))
}

/// Runs the bar for two periods of its first mode with settings `s` and measures `v_cm(t)`:
/// `v_cm = v0 / (beta L) cos(omega t)`, `beta = pi / (2 L)`, `omega = beta sqrt(E / rho)`.
pub fn vibrating_bar_run(
    s: &BarSettings,
    pool: Arc<rayon::ThreadPool>,
) -> Result<BarMeasure, ValidateError> {
    let beta = std::f64::consts::PI / (2.0 * BAR_LENGTH);
    let (mut sim, x0) = bar_simulation(s, pool)?;
    let omega = beta * (BAR_E / BAR_RHO).sqrt();
    let period_exact = 2.0 * std::f64::consts::PI / omega;
    let amplitude_exact = BAR_V0 / (beta * BAR_LENGTH);
    // The centre of mass velocity of the part of length L beyond the fixed point (the whole
    // bar when fixed-free; the free-free bar's centre moves by under 1e-3 dx, so no particle
    // crosses it).
    let vcm = |sim: &Simulation<2>| {
        let b = &sim.bodies()[0];
        let (sum, n) = b
            .positions()
            .iter()
            .zip(b.velocities())
            .filter(|(x, _)| x.x > x0)
            .fold((0.0, 0usize), |(s, n), (_, v)| (s + f64::from(v.x), n + 1));
        sum / n.max(1) as f64
    };
    let (mut t_prev, mut v_prev) = (0.0, vcm(&sim));
    let mut crossings = Vec::new();
    // Amplitude from the extrema after the first quarter period (t = 0 is the initial condition):
    // attained at T/2, T, 3T/2, 2T; damping would lower it.
    let mut peak: f64 = 0.0;
    let (mut sq, mut samples) = (0.0, 0usize);
    let mut heap_bytes = sim.heap_bytes();
    let end = 2.0 * period_exact;
    while sim.time() < end {
        let dt = sim.stable_dt();
        sim.step(dt)?;
        if sim.steps() == 1 {
            heap_bytes = heap_bytes.max(sim.heap_bytes());
        }
        let (t, v) = (sim.time(), vcm(&sim));
        if t >= 0.25 * period_exact {
            peak = peak.max(v.abs());
        }
        sq += (v - amplitude_exact * (omega * t).cos()).powi(2);
        samples += 1;
        if v_prev.signum() != v.signum() && v_prev != 0.0 {
            crossings.push(t_prev + (t - t_prev) * v_prev.abs() / (v_prev.abs() + v.abs()));
        }
        (t_prev, v_prev) = (t, v);
    }
    // Crossings at T/4, 3T/4, 5T/4, 7T/4: period from first to fourth (1.5 periods).
    let period = if crossings.len() >= 4 {
        (crossings[3] - crossings[0]) / 1.5
    } else {
        f64::NAN
    };
    Ok(BarMeasure {
        period,
        period_exact,
        amplitude: peak,
        amplitude_exact,
        history_error: (sq / samples.max(1) as f64).sqrt() / amplitude_exact,
        crossings: crossings.len(),
        cost: RunCost::of(&sim, heap_bytes),
    })
}

/// The `vibrating-bar` case: the period of `v_cm` within 1% and its amplitude within 2%, at
/// [`BarSettings::default`].
pub(crate) fn vibrating_bar(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let m = vibrating_bar_run(&BarSettings::default(), pool)?;
    let amp_err = m.amplitude_error();
    let mut r = CaseReport::new(
        "vibrating-bar",
        "period (s); amplitude of v_cm checked too",
        m.period,
        m.period_exact,
        m.period_error(),
        0.01,
        format!(
            "v_cm amplitude {:.5} vs {:.5} (rel. error {amp_err:.2e}, tol 2e-2); {} zero crossings",
            m.amplitude, m.amplitude_exact, m.crossings
        ),
    );
    r.pass = r.pass && amp_err <= 0.02;
    Ok(r)
}
