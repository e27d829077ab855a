//! The `energy` study: the energy budget over time, per transfer, of two problems of
//! `firn-validate` (`energy_problems`): an elastic collision (Sulsky, Chen and Schreyer 1994),
//! whose continuum keeps its energy, and a dam break in a tank with slip walls, whose energy can
//! only decrease. Every run records kinetic (with APIC's and MLS's affine part), elastic and
//! gravitational energy after every step; the losses use the time-centred total
//! ([`EnergyHistory::centred`]).
//!
//! Both FLIP blends are points of transfer `flip`; a point's `transfer` names its fraction
//! (`flip-0.95`, `flip-1`), so the two are told apart in the files.

use crate::chart::{Chart, Scale, Series, Style};
use crate::point::{OK, Point, Run, errors};
use crate::{Progress, StudyError, StudyOptions, StudyReport};
use firn_math::Real;
use firn_sim::Transfer;
use firn_validate::{
    COLLISION_END, DAM_END, DAM_SURGE_TIME, DAM_WIDTH, DISC_RADIUS, EnergyHistory, Numerics,
    dam_break_energy_run, elastic_collision_run,
};
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};

mod summary;

/// The study's name.
pub const NAME: &str = "energy";
/// The file of the time histories, in the output directory.
pub const HISTORY_FILE: &str = "energy_history.csv";
/// The most rows of [`HISTORY_FILE`] (and points of a chart's line) per run: a longer run
/// writes every k-th step and its last.
pub const MAX_ROWS: usize = 1000;

/// Which problem a [`Problem`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// [`COLLISION`].
    Collision,
    /// [`DAM`].
    Dam,
}

/// One of the study's problems.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Problem {
    /// Which it is.
    pub kind: Kind,
    /// Its name in the points.
    pub name: &'static str,
    /// The material it runs.
    pub material: &'static str,
    /// What [`Point::cells`] counts cells across.
    pub length_scale: &'static str,
    /// That length (m).
    pub length: f64,
    /// How long it runs (s).
    pub end: f64,
}

/// Two neo-Hookean discs colliding, no gravity, no walls touched: energy is conserved by the
/// continuum, so every loss is the numerics'.
pub const COLLISION: Problem = Problem {
    kind: Kind::Collision,
    name: "elastic-collision",
    material: "neo-hookean",
    length_scale: "a disc's diameter",
    length: 2.0 * DISC_RADIUS,
    end: COLLISION_END,
};
/// The water column collapsing in a tank with slip walls: energy can only decrease.
pub const DAM: Problem = Problem {
    kind: Kind::Dam,
    name: "dam-break",
    material: "fluid",
    length_scale: "the column's width",
    length: DAM_WIDTH,
    end: DAM_END,
};
/// The problems, in the order run.
pub const PROBLEMS: [Problem; 2] = [COLLISION, DAM];

/// A transfer of the study and its name in the points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scheme {
    /// The name in the points, the charts and the `--json` line.
    pub label: &'static str,
    /// The transfer.
    pub transfer: Transfer,
    /// Its colour in the charts.
    colour: RGBColor,
}

/// The transfers, in the order run: MLS, APIC, PIC, and FLIP at fractions 0.95 and 1.
pub const SCHEMES: [Scheme; 5] = [
    Scheme {
        label: "mls",
        transfer: Transfer::Mls,
        colour: RGBColor(30, 100, 220),
    },
    Scheme {
        label: "apic",
        transfer: Transfer::Apic,
        colour: RGBColor(230, 120, 20),
    },
    Scheme {
        label: "pic",
        transfer: Transfer::Pic,
        colour: RGBColor(40, 160, 60),
    },
    Scheme {
        label: "flip-0.95",
        transfer: Transfer::Flip { alpha: 0.95 },
        colour: RGBColor(150, 60, 200),
    },
    Scheme {
        label: "flip-1",
        transfer: Transfer::Flip { alpha: 1.0 },
        colour: RGBColor(200, 30, 90),
    },
];

/// Cells across each problem's length scale.
fn resolutions(quick: bool) -> [(Problem, &'static [f64]); 2] {
    if quick {
        [(COLLISION, &[8.0, 16.0]), (DAM, &[8.0])]
    } else {
        [
            (COLLISION, &[8.0, 16.0, 32.0, 64.0]),
            (DAM, &[8.0, 16.0, 32.0]),
        ]
    }
}

/// One run of the plan.
#[derive(Clone, Copy, Debug)]
struct Trial {
    problem: Problem,
    scheme: Scheme,
    cells: f64,
}

/// Every run of the study, in order: problem, resolution, transfer.
fn plan(quick: bool) -> Vec<Trial> {
    let mut trials = Vec::new();
    for (problem, cells) in resolutions(quick) {
        for &cells in cells {
            for scheme in SCHEMES {
                trials.push(Trial {
                    problem,
                    scheme,
                    cells,
                });
            }
        }
    }
    trials
}

/// A finished run: its point and what it recorded.
struct Outcome {
    point: Point,
    history: EnergyHistory,
}

/// The index of the first sample at or after `t`, if the run got there.
fn index_at(h: &EnergyHistory, t: f64) -> Option<usize> {
    h.samples.iter().position(|s| s.t >= t - 1e-9)
}

/// What `h` measured, relative to its initial total `E0`: `energy_loss` (`(E0 - E_end) / E0`,
/// time-centred, of a completed run), `energy_gain_max` (the largest `(E(t) - E0) / E0`,
/// time-centred; 0 if it never rose), `energy_gain_max_plain` (the same of the plain total
/// after each step), `affine_max` (the largest affine kinetic energy over `E0`) and, for the
/// dam break, `energy_loss_surge` (at [`DAM_SURGE_TIME`], before the surge reaches the far
/// wall).
fn measures(problem: &Problem, h: &EnergyHistory) -> std::collections::BTreeMap<String, f64> {
    let e0 = h.initial();
    let centred = h.centred();
    let rel = |e: f64| (e - e0) / e0;
    let completed = h.failure.is_none();
    let loss = match centred.last() {
        Some(&end) if completed => (e0 - end) / e0,
        _ => f64::NAN,
    };
    let largest = |it: &mut dyn Iterator<Item = f64>| it.fold(f64::MIN, f64::max);
    let gain = largest(&mut centred.iter().map(|&e| rel(e)));
    let plain = largest(&mut h.samples.iter().map(|s| rel(s.total())));
    let affine = largest(&mut h.samples.iter().map(|s| s.affine / e0));
    let surge = match (problem.kind, index_at(h, DAM_SURGE_TIME)) {
        (Kind::Dam, Some(i)) => (e0 - centred[i]) / e0,
        _ => f64::NAN,
    };
    errors([
        ("energy_loss", loss),
        ("energy_gain_max", gain),
        ("energy_gain_max_plain", plain),
        ("affine_max", affine),
        ("energy_loss_surge", surge),
    ])
}

/// Runs `t`.
fn run_trial(t: &Trial, opts: &StudyOptions) -> Result<Outcome, StudyError> {
    let started = std::time::Instant::now();
    let num = Numerics {
        transfer: t.scheme.transfer,
        ..Numerics::at((t.problem.length / t.cells) as Real)
    };
    let run = Run {
        study: NAME,
        problem: t.problem.name,
        sweep: "dx",
        material: t.problem.material,
        num,
        cells: t.cells,
    };
    let pool = opts.pool.clone();
    let history = match t.problem.kind {
        Kind::Collision => elastic_collision_run(&num, pool),
        Kind::Dam => dam_break_energy_run(&num, pool),
    }
    .map_err(|e| run.failed(e))?;
    let outcome = history
        .failure
        .as_ref()
        .map_or(OK.into(), |e| e.to_string());
    let wall = started.elapsed().as_secs_f64();
    let mut point = run.point(measures(&t.problem, &history), &outcome, wall, history.cost);
    point.transfer = t.scheme.label.into();
    Ok(Outcome { point, history })
}

/// The samples of `h` written and drawn: all of them up to [`MAX_ROWS`], else every k-th and
/// the last.
fn rows(h: &EnergyHistory) -> Vec<usize> {
    let n = h.samples.len();
    let stride = n.div_ceil(MAX_ROWS).max(1);
    let mut out: Vec<usize> = (0..n).step_by(stride).collect();
    if n > 0 && out.last() != Some(&(n - 1)) {
        out.push(n - 1);
    }
    out
}

/// The columns of [`HISTORY_FILE`].
pub const HISTORY_COLUMNS: [&str; 12] = [
    "problem",
    "cells",
    "transfer",
    "step",
    "t",
    "kinetic",
    "affine",
    "elastic",
    "gravity",
    "total",
    "centred",
    "centred_relative",
];

/// [`HISTORY_FILE`]: per run (problem, cells, transfer) its samples of [`rows`], energies in
/// J (`kinetic` without, `total` and `centred` with the affine part; `centred_relative` is
/// `centred / E0`), numbers as their shortest round-trip decimals.
fn history_csv(runs: &[Outcome]) -> Result<Vec<u8>, StudyError> {
    let failed = |source| StudyError::Csv {
        path: HISTORY_FILE.into(),
        source,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(HISTORY_COLUMNS).map_err(failed)?;
    for r in runs {
        let h = &r.history;
        let (centred, e0) = (h.centred(), h.initial());
        for i in rows(h) {
            let s = &h.samples[i];
            let numbers = [
                s.t,
                s.kinetic,
                s.affine,
                s.elastic,
                s.gravity,
                s.total(),
                centred[i],
                centred[i] / e0,
            ];
            let fixed = [
                r.point.problem.clone(),
                r.point.cells.to_string(),
                r.point.transfer.clone(),
                i.to_string(),
            ];
            let record = fixed
                .into_iter()
                .chain(numbers.iter().map(|x| x.to_string()));
            w.write_record(record).map_err(failed)?;
        }
    }
    w.into_inner()
        .map_err(|e| failed(csv::Error::from(e.into_error())))
}

/// The finest resolution `problem` ran at.
fn finest(runs: &[Outcome], problem: &Problem) -> f64 {
    runs.iter()
        .filter(|r| r.point.problem == problem.name)
        .map(|r| r.point.cells)
        .fold(0.0, f64::max)
}

/// `(t, value(sample i) / E0)` over the rows of `h`.
fn curve(h: &EnergyHistory, value: impl Fn(usize) -> f64) -> Vec<(f64, f64)> {
    let e0 = h.initial();
    rows(h)
        .into_iter()
        .map(|i| (h.samples[i].t, value(i) / e0))
        .collect()
}

/// The time-centred total over `E0` of every transfer at `problem`'s finest resolution.
fn total_chart(problem: &Problem, runs: &[Outcome]) -> Chart {
    let cells = finest(runs, problem);
    let series = runs
        .iter()
        .filter(|r| r.point.problem == problem.name && r.point.cells == cells)
        .map(|r| {
            let scheme = SCHEMES.iter().find(|s| s.label == r.point.transfer);
            let centred = r.history.centred();
            let loss = r.point.error("energy_loss");
            Series {
                label: format!(
                    "{}: loss {}",
                    r.point.transfer.to_uppercase(),
                    loss.map_or("-".into(), |l| format!("{:.1}%", 100.0 * l))
                ),
                points: curve(&r.history, |i| centred[i]),
                colour: scheme.map_or(RGBColor(0, 0, 0), |s| s.colour),
                style: Style::Path,
                labels: Vec::new(),
            }
        })
        .collect();
    Chart {
        stem: format!("energy_{}", problem.name),
        title: format!(
            "{}: total energy over time ({cells} cells across {})",
            problem.name, problem.length_scale
        ),
        x_desc: "time (s)".into(),
        y_desc: "time-centred total energy / initial (1)".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series,
        legend: SeriesLabelPosition::LowerLeft,
    }
}

/// Kinetic, elastic, gravitational and total energy over `E0` of MLS at `problem`'s finest
/// resolution.
fn budget_chart(problem: &Problem, runs: &[Outcome]) -> Option<Chart> {
    let cells = finest(runs, problem);
    let r = runs.iter().find(|r| {
        r.point.problem == problem.name && r.point.cells == cells && r.point.transfer == "mls"
    })?;
    let h = &r.history;
    let centred = h.centred();
    let s = &h.samples;
    let mut parts = vec![
        (
            "kinetic (with affine)",
            curve(h, |i| s[i].moving()),
            RGBColor(220, 60, 30),
        ),
        (
            "elastic (stored)",
            curve(h, |i| s[i].elastic),
            RGBColor(30, 100, 220),
        ),
    ];
    if problem.kind == Kind::Dam {
        let floor = curve(h, |i| s[i].gravity);
        parts.push(("gravitational", floor, RGBColor(40, 160, 60)));
    }
    parts.push((
        "total (time-centred)",
        curve(h, |i| centred[i]),
        RGBColor(0, 0, 0),
    ));
    let series = parts
        .into_iter()
        .map(|(label, points, colour)| Series {
            label: label.into(),
            points,
            colour,
            style: Style::Path,
            labels: Vec::new(),
        })
        .collect();
    Some(Chart {
        stem: format!("energy_budget_{}", problem.name),
        title: format!("{}: energy budget of MLS ({cells} cells)", problem.name),
        x_desc: "time (s)".into(),
        y_desc: "energy / initial total (1)".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series,
        legend: match problem.kind {
            Kind::Collision => SeriesLabelPosition::MiddleLeft,
            Kind::Dam => SeriesLabelPosition::UpperRight,
        },
    })
}

/// One run's loss, as the `--json` line lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Loss {
    /// The problem.
    pub problem: String,
    /// Cells across the problem's length scale.
    pub cells: f64,
    /// The transfer ([`Scheme::label`]).
    pub transfer: String,
    /// `(E0 - E_end) / E0`, time-centred; `None` if the run stopped early.
    pub energy_loss: Option<f64>,
}

/// The `--json` line of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnergySummary {
    /// `energy`.
    pub study: String,
    /// Every run's loss, in the order run.
    pub losses: Vec<Loss>,
}

/// Runs the study, reporting each finished point to `progress`.
pub fn run(
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    let trials = plan(opts.quick);
    let mut runs: Vec<Outcome> = Vec::with_capacity(trials.len());
    for t in &trials {
        let r = run_trial(t, opts)?;
        progress(Progress {
            done: runs.len() + 1,
            total: trials.len(),
            point: &r.point,
        });
        runs.push(r);
    }
    let mut charts = Vec::new();
    for problem in PROBLEMS {
        charts.push(total_chart(&problem, &runs));
        charts.extend(budget_chart(&problem, &runs));
    }
    let summary = EnergySummary {
        study: NAME.into(),
        losses: runs
            .iter()
            .map(|r| Loss {
                problem: r.point.problem.clone(),
                cells: r.point.cells,
                transfer: r.point.transfer.clone(),
                energy_loss: r.point.error("energy_loss"),
            })
            .collect(),
    };
    let line = serde_json::to_string(&summary).map_err(|source| StudyError::Json {
        path: "<summary line>".into(),
        source,
    })?;
    let history = history_csv(&runs)?;
    let points: Vec<Point> = runs.into_iter().map(|r| r.point).collect();
    Ok(StudyReport {
        study: NAME.into(),
        markdown: summary::markdown(&points, opts.quick),
        points,
        summary: line,
        charts,
        heatmaps: Vec::new(),
        extra_files: vec![(HISTORY_FILE.into(), history)],
    })
}
