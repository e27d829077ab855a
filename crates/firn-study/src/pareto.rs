//! The `pareto` study: error against wall time over dx, particles per cell, kernel, transfer
//! and CFL for four problems of different kinds (an elastic bar's vibration, a granular
//! column's runout, a dam break's surge front, a snowball's spread on impact), and the front
//! of settings no other point beats on both.

use crate::chart::{Chart, Scale, Series, Style, colour};
use crate::point::{OK, Point, Run, errors};
use crate::{Progress, StudyError, StudyOptions, StudyReport};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{
    BAR_LENGTH, BarEnds, BarSettings, Numerics, SNOWBALL_RADIUS, column_collapse_run,
    dam_break_run, snowball_run, vibrating_bar_run,
};
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};

/// The study's name.
pub const NAME: &str = "pareto";

/// Which problem a [`Problem`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// [`BAR`].
    Bar,
    /// [`COLLAPSE`].
    Collapse,
    /// [`DAM`].
    Dam,
    /// [`SNOWBALL`].
    Snowball,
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
    /// The error the front is drawn over.
    pub error: &'static str,
    /// What [`Point::cells`] counts cells across.
    pub length_scale: &'static str,
    /// That length (m).
    pub length: f64,
    /// What a user must know to read its error, where its measure has no converged answer
    /// (empty where it has one).
    pub caveat: &'static str,
}

/// The fixed-free vibrating bar: period error of the first mode (elastic, dynamic).
pub const BAR: Problem = Problem {
    kind: Kind::Bar,
    name: "vibrating-bar",
    material: "fixed-corotated",
    error: "period",
    length_scale: "the bar's length",
    length: BAR_LENGTH,
    caveat: "",
};
/// The aspect ratio 2 sand column: runout against Lube et al. 2005 (granular).
pub const COLLAPSE: Problem = Problem {
    kind: Kind::Collapse,
    name: "column-collapse",
    material: "sand",
    error: "runout",
    length_scale: "the column's height",
    length: COLUMN_A * COLUMN_L0,
    caveat: "",
};
/// The n^2 = 2 water column: surge front against a converged run (fluid).
pub const DAM: Problem = Problem {
    kind: Kind::Dam,
    name: "dam-break",
    material: "fluid",
    error: "front",
    length_scale: "the column's width",
    length: 0.1,
    caveat: "",
};
/// A snowball thrown down at rough ground: its spread over the impact against a converged run
/// (snow).
pub const SNOWBALL: Problem = Problem {
    kind: Kind::Snowball,
    name: "snowball",
    material: "snow",
    error: "spread",
    length_scale: "the ball's diameter",
    length: 2.0 * SNOWBALL_RADIUS as f64,
    caveat: "a breaking snowball's spread does not converge with dx (docs/accuracy.md): the \
             error is the distance from the study's finest run, 128 cells across, not from a \
             converged answer",
};
/// The problems, in the order run.
pub const PROBLEMS: [Problem; 4] = [BAR, COLLAPSE, DAM, SNOWBALL];

/// The column's aspect ratio: past Lube's break at 1.8, where the runout law bends.
const COLUMN_A: f64 = 2.0;
/// The column's width (m), as in the `column-collapse` case.
const COLUMN_L0: f64 = 0.08;

/// One run of the plan.
#[derive(Clone, Copy, Debug)]
struct Trial {
    problem: Problem,
    sweep: &'static str,
    num: Numerics,
    /// Cells across the problem's length scale.
    cells: f64,
}

/// The FLIP fraction of the study's FLIP runs (the one a user would pick), and the one
/// `firn study advise` writes with `transfer = "flip"`.
pub const FLIP_ALPHA: Real = 0.95;

/// The (kernel, transfer) pairs of every dx sweep.
fn schemes() -> [(KernelKind, Transfer); 5] {
    [
        (KernelKind::Quadratic, Transfer::Mls),
        (KernelKind::Quadratic, Transfer::Apic),
        (KernelKind::Quadratic, Transfer::Pic),
        (KernelKind::Quadratic, Transfer::Flip { alpha: FLIP_ALPHA }),
        (KernelKind::Cubic, Transfer::Mls),
    ]
}

/// Cells across each problem's length scale of its dx sweeps.
fn resolutions(quick: bool) -> [(Problem, Vec<f64>); 4] {
    let bar = vec![25.0, 50.0, 100.0, 200.0];
    if quick {
        [
            (BAR, bar),
            (COLLAPSE, vec![10.0, 20.0]),
            (DAM, vec![8.0, 16.0]),
            (SNOWBALL, vec![8.0, 16.0]),
        ]
    } else {
        [
            (BAR, bar),
            (COLLAPSE, vec![10.0, 20.0, 40.0]),
            (DAM, vec![8.0, 16.0, 32.0]),
            (SNOWBALL, vec![8.0, 16.0, 32.0]),
        ]
    }
}

/// The problems measured against a run of their own (no closed form or experiment gives
/// their measure).
const REFERENCED: [Problem; 2] = [DAM, SNOWBALL];

/// Cells across the length scale of a problem's reference run: twice the finest of its sweep
/// (`--quick`: of the full sweep); the snowball's, whose spread does not converge, four times.
fn reference_cells(problem: &Problem, quick: bool) -> f64 {
    match (problem.kind, quick) {
        (_, true) => 32.0,
        (Kind::Snowball, false) => 128.0,
        _ => 64.0,
    }
}

/// Every run of the study, in order; the reference runs come first.
fn plan(quick: bool) -> (Vec<Trial>, Vec<Trial>) {
    let at = |problem: Problem, cells: f64| Numerics::at((problem.length / cells) as Real);
    let mut trials = Vec::new();
    for (problem, cells) in resolutions(quick) {
        for (kernel, transfer) in schemes() {
            for &n in &cells {
                let num = Numerics {
                    kernel,
                    transfer,
                    ..at(problem, n)
                };
                trials.push(Trial {
                    problem,
                    sweep: "dx",
                    num,
                    cells: n,
                });
            }
        }
        // Particles per cell and CFL number at the second resolution, quadratic MLS.
        let base = at(problem, cells[1]);
        for ppc in [1, 9] {
            let num = Numerics { ppc, ..base };
            trials.push(Trial {
                problem,
                sweep: "ppc",
                num,
                cells: cells[1],
            });
        }
        for cfl in [0.25, 0.9] {
            let num = Numerics { cfl, ..base };
            trials.push(Trial {
                problem,
                sweep: "cfl",
                num,
                cells: cells[1],
            });
        }
    }
    let references = REFERENCED
        .iter()
        .map(|&problem| Trial {
            problem,
            sweep: "reference",
            num: at(problem, reference_cells(&problem, quick)),
            cells: reference_cells(&problem, quick),
        })
        .collect();
    (references, trials)
}

/// What a problem measured over time, to hold a run against its reference: the dam break's
/// front `(T, Z)`; the snowball's spread and height `(t, s / R)`, `(t, h / R)`.
type Histories = Vec<Vec<(f64, f64)>>;

/// Runs `t`; `reference` is the histories of its problem's reference run, if it has one and
/// it has run.
fn run_trial(
    t: &Trial,
    opts: &StudyOptions,
    reference: Option<&Histories>,
) -> Result<(Point, Histories), StudyError> {
    let started = std::time::Instant::now();
    let run = Run {
        study: NAME,
        problem: t.problem.name,
        sweep: t.sweep,
        material: t.problem.material,
        num: t.num,
        cells: t.cells,
    };
    let pool = opts.pool.clone();
    let against = |i: usize, h: &[(f64, f64)]| {
        reference
            .and_then(|r| r.get(i))
            .map_or(f64::NAN, |r| rms_relative(h, r))
    };
    let (errors, cost, histories) = match t.problem.kind {
        Kind::Bar => {
            let s = BarSettings {
                num: t.num,
                thickness: 4.0 * t.num.dx,
                ends: BarEnds::FixedFree,
            };
            let m = vibrating_bar_run(&s, pool).map_err(|e| run.failed(e))?;
            let e = errors([("period", m.period_error()), ("history", m.history_error)]);
            (e, m.cost, Vec::new())
        }
        Kind::Collapse => {
            let m = column_collapse_run(&t.num, COLUMN_A, COLUMN_L0 as Real, pool)
                .map_err(|e| run.failed(e))?;
            (errors([("runout", m.error())]), m.cost, Vec::new())
        }
        Kind::Dam => {
            let m = dam_break_run(&t.num, pool).map_err(|e| run.failed(e))?;
            let e = errors([
                ("front", against(0, &m.front)),
                ("front_experiment", m.error),
            ]);
            (e, m.cost, vec![m.front])
        }
        Kind::Snowball => {
            let m = snowball_run(&t.num, pool).map_err(|e| run.failed(e))?;
            let e = errors([
                ("spread", against(0, &m.spread)),
                ("height", against(1, &m.height)),
            ]);
            (e, m.cost, vec![m.spread, m.height])
        }
    };
    let wall = started.elapsed().as_secs_f64();
    Ok((run.point(errors, OK, wall, cost), histories))
}

/// RMS over matching times of `(Z - Z_ref) / Z_ref` (of any measure over time).
fn rms_relative(front: &[(f64, f64)], reference: &[(f64, f64)]) -> f64 {
    let sq: f64 = front
        .iter()
        .zip(reference)
        .map(|(z, r)| ((z.1 - r.1) / r.1).powi(2))
        .sum();
    (sq / front.len().max(1) as f64).sqrt()
}

/// The indices of the points of `points` that no other beats on both `error` and wall time
/// (a point beats another when it is no worse on both and better on one), in order of wall
/// time. Points without `error` take no part.
pub fn pareto_front(points: &[&Point], error: &str) -> Vec<usize> {
    let scored: Vec<(usize, f64, f64)> = points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.error(error).map(|e| (i, p.wall_s, e)))
        .collect();
    let beats = |a: &(usize, f64, f64), b: &(usize, f64, f64)| {
        a.1 <= b.1 && a.2 <= b.2 && (a.1 < b.1 || a.2 < b.2)
    };
    let mut front: Vec<(usize, f64, f64)> = scored
        .iter()
        .filter(|b| !scored.iter().any(|a| beats(a, b)))
        .copied()
        .collect();
    front.sort_by(|a, b| a.1.total_cmp(&b.1));
    front.into_iter().map(|f| f.0).collect()
}

/// A point of the front, as the `--json` line lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrontPoint {
    /// The problem.
    pub problem: String,
    /// The settings in words.
    pub settings: String,
    /// Its error (the problem's measure, relative).
    pub error: f64,
    /// Its wall time (s).
    pub wall_s: f64,
    /// Cells across the problem's length scale.
    pub cells: f64,
    /// Particles per cell.
    pub ppc: u32,
    /// Kernel.
    pub kernel: String,
    /// Transfer.
    pub transfer: String,
    /// CFL number.
    pub cfl: f64,
}

/// The `--json` line of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParetoSummary {
    /// `pareto`.
    pub study: String,
    /// The problems' names.
    pub problems: Vec<String>,
    /// The front of every problem, each in order of wall time.
    pub front: Vec<FrontPoint>,
}

/// A short label of a front point: `200 cells, q MLS, 4 ppc, cfl 0.5`.
fn short(p: &Point) -> String {
    let k = if p.kernel == "cubic" { "c" } else { "q" };
    format!(
        "{} cells {k} {} {}ppc cfl {}",
        p.cells,
        p.transfer.to_uppercase(),
        p.ppc,
        p.cfl
    )
}

/// The chart of one problem: every point by scheme, the front ringed and labelled.
fn chart(problem: &Problem, points: &[&Point], front: &[usize]) -> Chart {
    let mut series: Vec<Series> = schemes()
        .iter()
        .map(|&(kernel, transfer)| {
            let pts = points
                .iter()
                .filter(|p| p.kernel == kernel.to_string() && p.transfer == transfer.to_string())
                .filter_map(|p| p.error(problem.error).map(|e| (p.wall_s, e)))
                .collect();
            Series {
                label: format!("{kernel} {}", transfer.to_string().to_uppercase()),
                points: pts,
                colour: colour(kernel, transfer),
                style: Style::Markers,
                labels: Vec::new(),
            }
        })
        .collect();
    let on_front: Vec<&Point> = front.iter().map(|&i| points[i]).collect();
    series.push(Series {
        label: "Pareto front".into(),
        points: on_front
            .iter()
            .filter_map(|p| p.error(problem.error).map(|e| (p.wall_s, e)))
            .collect(),
        colour: RGBColor(200, 30, 30),
        style: Style::Rings,
        labels: on_front.iter().map(|p| short(p)).collect(),
    });
    Chart {
        stem: format!("pareto_{}", problem.name),
        title: format!(
            "{}: {} error against wall time",
            problem.name, problem.error
        ),
        x_desc: "wall time of the run (s), 2 threads".into(),
        y_desc: format!("relative {} error (1)", problem.error),
        x_scale: Scale::Log,
        y_scale: Scale::Log,
        series,
        legend: SeriesLabelPosition::UpperRight,
    }
}

/// The study's `summary.md`.
fn markdown(points: &[Point], summary: &ParetoSummary, quick: bool) -> String {
    let mut s = format!(
        "# pareto{}\n\nError against wall time. Problems: the fixed-free vibrating bar (period of \
         the first mode against the closed form), an aspect-ratio-{COLUMN_A} sand column (runout \
         against Lube et al. 2005), a dam break (surge front, RMS over Martin and Moyce's times, \
         against a run at twice the finest resolution; `front_experiment` is against Martin and \
         Moyce 1952), a snowball thrown down at rough ground (the snow's horizontal spread, and \
         its mean height, RMS over 10 ms steps of the impact, against a run at four times the finest \
         resolution; neither converges, see docs/accuracy.md). Cells count across the problem's length scale.\n",
        if quick { " (--quick)" } else { "" }
    );
    for problem in PROBLEMS {
        s += &format!(
            "\n## {}: the front ({} error; cells across {})\n\n| settings | cells | error | wall (s) |\n|---|---|---|---|\n",
            problem.name, problem.error, problem.length_scale
        );
        for f in summary.front.iter().filter(|f| f.problem == problem.name) {
            s += &format!(
                "| {} | {} | {:.3e} | {:.2} |\n",
                f.settings, f.cells, f.error, f.wall_s
            );
        }
    }
    s += "\n## Points\n\n| problem | sweep | cells | ppc | kernel | transfer | cfl | errors | particle-steps | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for p in points {
        let errors: Vec<String> = p
            .errors
            .iter()
            .map(|(n, e)| format!("{n} {e:.3e}"))
            .collect();
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
            p.problem,
            p.sweep,
            p.cells,
            p.ppc,
            p.kernel,
            p.transfer,
            p.cfl,
            errors.join(", "),
            p.particle_steps,
            p.wall_s
        );
    }
    s
}

/// Runs the study, reporting each finished point to `progress`.
pub fn run(
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    let (references, trials) = plan(opts.quick);
    let total = trials.len() + references.len();
    let mut points = Vec::with_capacity(total);
    let mut measured: Vec<(Kind, Histories)> = Vec::new();
    // The references run first: each problem's sweep is measured against its own.
    for t in references.iter().chain(&trials) {
        let reference = measured
            .iter()
            .find(|(k, _)| *k == t.problem.kind)
            .map(|(_, h)| h);
        let (p, h) = run_trial(t, opts, reference)?;
        progress(Progress {
            done: points.len() + 1,
            total,
            point: &p,
        });
        points.push(p);
        if t.sweep == "reference" {
            measured.push((t.problem.kind, h));
        }
    }
    let mut front = Vec::new();
    let mut charts = Vec::new();
    for problem in PROBLEMS {
        let mine: Vec<&Point> = points
            .iter()
            .filter(|p| p.problem == problem.name && p.sweep != "reference")
            .collect();
        let idx = pareto_front(&mine, problem.error);
        for &i in &idx {
            let p = mine[i];
            front.push(FrontPoint {
                problem: problem.name.into(),
                settings: p.settings(),
                error: p.error(problem.error).unwrap_or(f64::NAN),
                wall_s: p.wall_s,
                cells: p.cells,
                ppc: p.ppc,
                kernel: p.kernel.clone(),
                transfer: p.transfer.clone(),
                cfl: p.cfl,
            });
        }
        charts.push(chart(&problem, &mine, &idx));
    }
    let summary = ParetoSummary {
        study: NAME.into(),
        problems: PROBLEMS.iter().map(|p| p.name.to_string()).collect(),
        front,
    };
    let markdown = markdown(&points, &summary, opts.quick);
    let line = serde_json::to_string(&summary).map_err(|source| StudyError::Json {
        path: "<summary line>".into(),
        source,
    })?;
    Ok(StudyReport {
        study: NAME.into(),
        points,
        summary: line,
        markdown,
        charts,
        heatmaps: Vec::new(),
        extra_files: Vec::new(),
    })
}
