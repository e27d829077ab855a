//! The `stability` study: where explicit MPM fails. For every transfer, kernel and material it
//! finds by bisection the largest CFL number at which a block dropped onto a floor lands and
//! settles without the divergence guard firing and without its mechanical energy rising more
//! than 1% (of the initial potential energy above the floor) above where it started; then it
//! measures the known failure modes: a fixed dt just over the limit, FLIP's noise, one
//! particle per cell (its damping and its ringing), numerical fracture of a stretched bar, and
//! the kernels next to a wall.

mod bisect;
mod drop;
mod fracture;
mod map;
mod modes;
mod report;
mod ringing;
mod sampling;
mod walls;

pub use drop::mechanical_energy;

use crate::point::{OK, Point, errors};
use crate::{Progress, StudyError, StudyOptions, StudyReport};
use drop::{Run, Setup, Stop};
use firn_math::{KernelKind, Real};
use firn_sim::{SimError, Transfer};
use serde::{Deserialize, Serialize};

/// The study's name.
pub const NAME: &str = "stability";
/// The lowest CFL number tried: a run that fails even here has no limit on the map.
pub const CFL_LO: f64 = 0.05;
/// The highest CFL number tried (the adaptive step counts the wave speed, so limits near and
/// above 1 are expected).
pub const CFL_HI: f64 = 8.0;
/// The energy budget: `E(t) - E(0)` above this fraction of the reference scale (the initial
/// potential energy above the floor) fails a run.
pub const BUDGET: f64 = 0.01;
/// Particles per cell of the map.
const PPC: u32 = 4;
/// FLIP's fraction on the map: the blend a user would pick.
const FLIP_ALPHA: Real = 0.95;
/// The transfers of the map, in column order.
const TRANSFERS: [Transfer; 4] = [
    Transfer::Mls,
    Transfer::Apic,
    Transfer::Pic,
    Transfer::Flip { alpha: FLIP_ALPHA },
];
/// The kernels of the map.
const KERNELS: [KernelKind; 2] = [KernelKind::Quadratic, KernelKind::Cubic];

/// The resolution, durations and bisection width of a run of the study.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Plan {
    /// Grid spacing (m).
    dx: Real,
    /// Simulated time of the drop (s): impact at 0.14 s, then settling.
    duration: f64,
    /// Bisection's relative width: it stops when the failing CFL is within this of the passing.
    width: f64,
    /// Simulated time of the sloshing column (s).
    slosh: f64,
    /// Samples of a history.
    samples: usize,
    /// Whether this is `--quick`.
    quick: bool,
}

impl Plan {
    fn new(quick: bool) -> Plan {
        if quick {
            Plan {
                dx: 1.0 / 32.0,
                duration: 0.4,
                width: 0.05,
                slosh: 1.5,
                samples: 100,
                quick,
            }
        } else {
            Plan {
                dx: 1.0 / 64.0,
                duration: 0.6,
                width: 0.05,
                slosh: 3.0,
                samples: 200,
                quick,
            }
        }
    }
}

/// One entry of the `--json` line: the largest CFL number at which one combination passed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// Transfer name (`flip` is FLIP with alpha 0.95).
    pub transfer: String,
    /// Kernel name.
    pub kernel: String,
    /// Material (the preset's name).
    pub material: String,
    /// The largest CFL number that passed; `None` if even [`CFL_LO`] failed. Equal to
    /// [`CFL_HI`] if that passed (the limit is then at least that).
    pub cfl_max: Option<f64>,
}

/// The `--json` line of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilitySummary {
    /// `stability`.
    pub study: String,
    /// One limit per material, kernel and transfer.
    pub limits: Vec<Limit>,
}

/// The name of a transfer in points and tables: FLIP with its fraction unless it is the map's.
fn transfer_name(t: Transfer) -> String {
    match t {
        Transfer::Flip { alpha } if alpha != FLIP_ALPHA => format!("flip-{alpha}"),
        t => t.to_string(),
    }
}

/// A transfer's name in prose, tables and legends: `MLS`, `FLIP 0.95`.
fn transfer_label(t: Transfer) -> String {
    match t {
        Transfer::Flip { alpha } => format!("FLIP {alpha}"),
        t => t.to_string().to_uppercase(),
    }
}

/// Whether a run passed: it reached its end with the guard silent and the energy in budget.
fn passed(run: &Run) -> bool {
    run.stop.is_none() && run.energy_exceeded_at.is_none()
}

/// The energy's failure in words, if the run exceeded its budget.
fn energy_failure(run: &Run) -> Option<String> {
    run.energy_exceeded_at.map(|t| {
        format!(
            "energy over budget at t = {t:.3} s (peak +{:.1}%)",
            100.0 * run.energy_growth
        )
    })
}

/// What ended a run, in a few words (`guard: inverted at t = 0.351 s`, `energy over budget
/// at t = 0.131 s (peak +1.3%)`, both in order when both happened); `None` if it passed.
fn failure(run: &Run) -> Option<String> {
    let guard = match &run.stop {
        Some(Stop::Guard(e)) => Some(format!("{} at t = {:.3} s", guard_cause(e), run.time)),
        _ => None,
    };
    match (energy_failure(run), guard) {
        (Some(e), Some(g)) => Some(format!("{e}, then {g}")),
        (e, g) => e.or(g),
    }
}

/// The guard's cause in one or two words.
fn guard_cause(e: &SimError) -> String {
    match e {
        SimError::Diverged { cause, .. } => {
            let kind = [
                ("inverted", "inverted"),
                ("collapsed", "collapsed"),
                ("NaN", "NaN"),
                ("runaway", "runaway speed"),
            ]
            .iter()
            .find(|(key, _)| cause.contains(key))
            .map_or("diverged", |(_, kind)| kind);
            format!("guard: {kind}")
        }
        SimError::LeftDomain { .. } => "guard: left the domain".into(),
        _ => "guard: other".into(),
    }
}

/// The window of the flight after a dropped block's first bounce (s): the energy it kept is the
/// largest `E(t)` here.
const REBOUND: (f64, f64) = (0.25, 0.45);

/// The energy a dropped block kept after its first bounce, the largest `E(t) - E(0)` over
/// [`REBOUND`] relative to the scale; `None` without a history over that window.
fn rebound(run: &Run) -> Option<f64> {
    run.history
        .iter()
        .filter(|s| (REBOUND.0..=REBOUND.1).contains(&s.t))
        .map(|s| s.energy)
        .reduce(f64::max)
}

/// The mean of `f` over the samples of a dropped block's flight after its first bounce
/// ([`REBOUND`]); NaN without samples there.
fn flight_mean(run: &Run, f: impl Fn(&drop::Sample) -> f64) -> f64 {
    let v: Vec<f64> = run
        .history
        .iter()
        .filter(|s| (REBOUND.0..=REBOUND.1).contains(&s.t))
        .map(f)
        .collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The point of `run` of `setup` in `sweep`.
fn point(setup: &Setup, sweep: &str, run: &Run) -> Point {
    // The guard's whole message (what a user sees), after the energy's failure if it came first.
    let outcome = match (&run.stop, passed(run)) {
        (_, true) => OK.to_string(),
        (Some(Stop::Guard(e)), _) => match energy_failure(run) {
            Some(energy) => format!("{energy}, then {e}"),
            None => e.to_string(),
        },
        _ => failure(run).unwrap_or_default(),
    };
    // Late kinetic energy, noise and the rebound are measured on the sampled histories only
    // (NaN, and so absent, otherwise).
    let (bounce, flight_strain, flight_velocity) = match setup.problem {
        drop::Problem::Drop => (
            rebound(run).unwrap_or(f64::NAN),
            flight_mean(run, |s| s.strain_noise),
            flight_mean(run, |s| s.noise),
        ),
        drop::Problem::Slosh => (f64::NAN, f64::NAN, f64::NAN),
    };
    let errors = errors([
        ("energy_growth", run.energy_growth),
        ("late_kinetic", run.late_kinetic),
        ("late_noise", run.late_noise),
        ("rebound_energy", bounce),
        ("flight_strain_noise", flight_strain),
        ("flight_noise", flight_velocity),
    ]);
    Point {
        study: NAME.into(),
        problem: setup.problem.name().into(),
        sweep: sweep.into(),
        material: setup.material.name().into(),
        dx: f64::from(setup.dx),
        cells: f64::from(drop::BLOCK / setup.dx),
        ppc: setup.ppc,
        kernel: setup.kernel.to_string(),
        transfer: transfer_name(setup.transfer),
        flip_alpha: crate::point::flip_alpha(setup.transfer),
        cfl: setup.stepping.cfl(),
        errors,
        outcome,
        wall_s: run.wall_s,
        particles: run.particles as u64,
        substeps: run.steps,
        particle_steps: run.particles as u64 * run.steps,
        peak_memory_bytes: run.heap_bytes as u64,
    }
}

/// The points so far and the progress display.
struct Tally<'a> {
    points: Vec<Point>,
    progress: &'a mut dyn FnMut(Progress<'_>),
    opts: &'a StudyOptions,
}

impl Tally<'_> {
    /// Records `p` and reports it, with `remaining` runs at most still to come after it.
    fn record(&mut self, p: Point, remaining: usize) {
        self.points.push(p);
        let done = self.points.len();
        if let Some(p) = self.points.last() {
            (self.progress)(Progress {
                done,
                total: done + remaining,
                point: p,
            });
        }
    }

    /// Runs `setup`, records its point in `sweep` and reports it, with `remaining` runs at
    /// most still to come after it.
    fn run(
        &mut self,
        setup: &Setup,
        watch: drop::Watch,
        sweep: &str,
        remaining: usize,
    ) -> Result<Run, StudyError> {
        let run = drop::run(setup, watch, self.opts.pool.clone())?;
        self.record(point(setup, sweep, &run), remaining);
        Ok(run)
    }
}

/// Runs the study, reporting each finished run to `progress`.
pub fn run(
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    let plan = Plan::new(opts.quick);
    let mut tally = Tally {
        points: Vec::new(),
        progress,
        opts,
    };
    let modes_runs = modes::runs(&plan);
    let cfl_map = map::run(&plan, &mut tally, sampling::runs(&plan) + modes_runs)?;
    let sampled = sampling::run(&plan, &mut tally, modes_runs)?;
    let failures = modes::run(&plan, &cfl_map, &mut tally)?;
    let summary = StabilitySummary {
        study: NAME.into(),
        limits: cfl_map.limits(),
    };
    let line = serde_json::to_string(&summary).map_err(|source| StudyError::Json {
        path: "<summary line>".into(),
        source,
    })?;
    let mut charts = failures.charts();
    charts.extend(sampled.charts());
    let markdown = report::markdown(&plan, &cfl_map, &failures, &sampled, &tally.points);
    Ok(StudyReport {
        study: NAME.into(),
        points: tally.points,
        summary: line,
        markdown,
        charts,
        heatmaps: vec![map::heatmap(&cfl_map)],
        extra_files: Vec::new(),
    })
}
