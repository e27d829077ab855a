//! The `convergence` study: error of the vibrating bar's first mode against dx, for both
//! kernels and the MLS, APIC and PIC transfers, with fitted orders; and, at one dx, against
//! particles per cell and the CFL number (what sets the error's order). With it, against dx:
//! a 2D manufactured solution with large deformation (`mms.rs`), a sand column's runout
//! (`runout.rs`) and a hydrostatic column's stress (`hydro.rs`).

use crate::chart::{Chart, Scale, Series, colour};
use crate::fit::fitted_order;
use crate::point::{OK, Point, Run, errors, wide};
use crate::{Progress, StudyError, StudyOptions, StudyReport};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{
    BAR_LENGTH, BarEnds, BarSettings, MMS_END_PERIODS, MMS_LENGTH, Numerics, vibrating_bar_run,
};
use plotters::chart::SeriesLabelPosition;
use serde::{Deserialize, Serialize};

/// The study's name.
pub const NAME: &str = "convergence";
/// The fixed-free bar (the `vibrating-bar` verification case).
const FIXED_FREE: &str = "vibrating-bar";
/// The free-free bar: the same mode without the collider's boundary condition.
const FREE_FREE: &str = "free-free-bar";
/// The fixed-free bar held by a clamped plane (mirror nodes behind it).
const CLAMPED: &str = "clamped-bar";
/// The dx of the free-free sweep (m): its period error reaches the floor set by the `f32`
/// positions near 1e-5 at dx = 0.125 m (8.8e-6 at 0.0625 m, measured), so finer points
/// measure rounding, not the discretisation.
const FREE_DXS: [Real; 4] = [1.0, 0.5, 0.25, 0.125];
/// The bar's thickness in cells: with Poisson's ratio 0 it changes no result (measured: the
/// period error at dx = 0.25 m is 1.760e-3 at 2, 4 and 8 cells), only the cost.
const THICKNESS_CELLS: Real = 4.0;
/// Particles per cell of the dx sweep.
const PPC: u32 = 4;
/// CFL number of the dx and ppc sweeps.
const CFL: Real = 0.5;
/// The dx of the particles-per-cell and CFL sweeps (m): 100 cells along the bar.
const PROBE_DX: Real = 0.25;
const KERNELS: [KernelKind; 2] = [KernelKind::Quadratic, KernelKind::Cubic];
const TRANSFERS: [Transfer; 3] = [Transfer::Mls, Transfer::Apic, Transfer::Pic];

/// The fitted order of one error measure for one kernel and transfer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// The problem.
    pub problem: String,
    /// Kernel name.
    pub kernel: String,
    /// Transfer name.
    pub transfer: String,
    /// The error measure (`period`, `amplitude`; `displacement` for the manufactured
    /// solution).
    pub measure: String,
    /// Least-squares slope of ln(error) against ln(dx); `None` if fewer than two points had a
    /// finite, positive error.
    pub order: Option<f64>,
    /// Points in the fit.
    pub points: usize,
}

/// The `--json` line of the study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceSummary {
    /// `convergence`.
    pub study: String,
    /// Fitted orders per problem, kernel and transfer: the period error of the fixed-free bar,
    /// then of the free-free bar, then of the clamped bar, then the manufactured solution's
    /// displacement error (its
    /// quick sweep runs quadratic MLS alone).
    pub fits: Vec<Fit>,
    /// Fitted orders of the amplitude error of the fixed-free bar, per kernel and transfer.
    pub amplitude_fits: Vec<Fit>,
    /// Fitted order of the hydrostatic column's stress error in dx.
    pub hydrostatic_order: Option<f64>,
}

/// Every run of the study, in order, with the sweep it belongs to.
fn plan(quick: bool) -> Vec<(&'static str, BarSettings)> {
    let dxs: &[Real] = if quick {
        &[1.0, 0.5, 0.25, 0.125]
    } else {
        &[1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125]
    };
    let at = |dx: Real, ppc, kernel, transfer, cfl| BarSettings {
        num: Numerics {
            dx,
            ppc,
            kernel,
            transfer,
            cfl,
        },
        thickness: THICKNESS_CELLS * dx,
        ends: BarEnds::FixedFree,
    };
    let mut runs = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            for &dx in dxs {
                runs.push(("dx", at(dx, PPC, kernel, transfer, CFL)));
            }
        }
    }
    for ends in [BarEnds::FreeFree, BarEnds::Clamped] {
        for kernel in KERNELS {
            for transfer in TRANSFERS {
                for dx in FREE_DXS {
                    let s = at(dx, PPC, kernel, transfer, CFL);
                    runs.push(("dx", BarSettings { ends, ..s }));
                }
            }
        }
    }
    for kernel in KERNELS {
        for ppc in [1, 9, 16] {
            runs.push(("ppc", at(PROBE_DX, ppc, kernel, Transfer::Mls, CFL)));
        }
    }
    for cfl in [0.25, 0.125] {
        runs.push((
            "cfl",
            at(PROBE_DX, PPC, KernelKind::Quadratic, Transfer::Mls, cfl),
        ));
    }
    runs
}

/// The problem's name for a bar held by `ends`.
fn problem_of(ends: BarEnds) -> &'static str {
    match ends {
        BarEnds::FixedFree => FIXED_FREE,
        BarEnds::FreeFree => FREE_FREE,
        BarEnds::Clamped => CLAMPED,
    }
}

/// Runs one point.
fn run_point(sweep: &str, s: &BarSettings, opts: &StudyOptions) -> Result<Point, StudyError> {
    let started = std::time::Instant::now();
    let run = Run {
        study: NAME,
        problem: problem_of(s.ends),
        sweep,
        material: "fixed-corotated",
        num: s.num,
        cells: BAR_LENGTH / wide(s.num.dx),
    };
    let m = vibrating_bar_run(s, opts.pool.clone()).map_err(|e| run.failed(e))?;
    let errors = errors([
        ("period", m.period_error()),
        ("amplitude", m.amplitude_error()),
        ("history", m.history_error),
    ]);
    Ok(run.point(errors, OK, started.elapsed().as_secs_f64(), m.cost))
}

/// The points of `problem`'s dx sweep for `kernel` and `transfer`, as `(dx, error)`.
fn dx_series(
    points: &[Point],
    problem: &str,
    kernel: KernelKind,
    transfer: Transfer,
    error: &str,
) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| {
            p.problem == problem
                && p.sweep == "dx"
                && p.kernel == kernel.to_string()
                && p.transfer == transfer.to_string()
        })
        .map(|p| (p.dx, p.error(error).unwrap_or(f64::NAN)))
        .collect()
}

/// The fitted order of `measure` for every kernel and transfer that `problem` ran.
fn fits(points: &[Point], problem: &str, measure: &str) -> Vec<Fit> {
    let mut out = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            let series = dx_series(points, problem, kernel, transfer, measure);
            if series.is_empty() {
                continue;
            }
            out.push(Fit {
                problem: problem.into(),
                kernel: kernel.to_string(),
                transfer: transfer.to_string(),
                measure: measure.into(),
                order: fitted_order(&series),
                points: series.len(),
            });
        }
    }
    out
}

fn order_text(order: Option<f64>) -> String {
    order.map_or("no fit".into(), |p| format!("order {p:.2}"))
}

/// The error-against-dx chart of one measure of `problem`, the fitted order of each line in
/// its legend (a line for every kernel and transfer that `problem` ran).
fn dx_chart(points: &[Point], problem: &str, measure: &str, legend: SeriesLabelPosition) -> Chart {
    let mut series = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            let pts = dx_series(points, problem, kernel, transfer, measure);
            if pts.is_empty() {
                continue;
            }
            let label = format!(
                "{kernel} {}: {}",
                transfer.to_string().to_uppercase(),
                order_text(fitted_order(&pts))
            );
            series.push(Series::line(label, pts, colour(kernel, transfer)));
        }
    }
    let (stem, title, x_desc) = match problem {
        crate::mms::PROBLEM => (
            "convergence_mms".into(),
            format!(
                "2D manufactured solution, stretches 0.68-1.32: {measure} error at t = {MMS_END_PERIODS} T"
            ),
            format!("grid spacing dx (m); neo-Hookean square of side {MMS_LENGTH} m"),
        ),
        FREE_FREE => (
            format!("convergence_{measure}_free"),
            format!("Free-free bar: {measure} error of the first mode against dx"),
            "grid spacing dx (m); bar length 50 m, each half 25 m".into(),
        ),
        CLAMPED => (
            format!("convergence_{measure}_clamped"),
            format!("Clamped bar (mirror nodes and images): {measure} error against dx"),
            "grid spacing dx (m); bar length 25 m".into(),
        ),
        _ => (
            format!("convergence_{measure}"),
            format!("Fixed-free bar: {measure} error of the first mode against dx"),
            "grid spacing dx (m); bar length 25 m".into(),
        ),
    };
    let y_desc = match problem {
        crate::mms::PROBLEM => format!("RMS {measure} error / amplitude (1)"),
        _ => format!("relative {measure} error (1)"),
    };
    Chart {
        stem,
        title,
        x_desc,
        y_desc,
        x_scale: Scale::Log,
        y_scale: Scale::Log,
        series,
        legend,
    }
}

/// Period error against particles per cell at dx = [`PROBE_DX`], MLS.
fn ppc_chart(points: &[Point]) -> Chart {
    let series = KERNELS
        .iter()
        .map(|&kernel| {
            let label = format!("{kernel} MLS, dx = {PROBE_DX} m");
            let pts = points
                .iter()
                .filter(|p| {
                    p.problem == FIXED_FREE
                        && p.dx == wide(PROBE_DX)
                        && p.cfl == wide(CFL)
                        && p.kernel == kernel.to_string()
                        && p.transfer == "mls"
                })
                .map(|p| (f64::from(p.ppc), p.error("period").unwrap_or(f64::NAN)))
                .collect();
            Series::line(label, pts, colour(kernel, Transfer::Mls))
        })
        .collect();
    Chart {
        stem: "convergence_ppc".into(),
        title: "Vibrating bar: period error against particles per cell".into(),
        x_desc: "particles per cell (1)".into(),
        y_desc: "relative period error (1)".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Log,
        series,
        legend: SeriesLabelPosition::LowerRight,
    }
}

/// A measured value for a markdown table, `-` where it was not measured.
pub(crate) fn cell(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| format!("{x:.3e}"))
}

/// The study's `summary.md`.
fn markdown(points: &[Point], summary: &ConvergenceSummary, quick: bool) -> String {
    let mut s = format!(
        "# convergence{}\n\nVibrating bar (E = 100 Pa, rho = 1 kg/m^3, L = 25 m, v0 = 0.1 m/s), \
         first mode for two periods, fixed-free (a sticky plane collider), free-free (length 2 L, \
         its centre held by symmetry) and clamped (a clamped plane collider: mirror nodes and images); {THICKNESS_CELLS} cells thick, {PPC} particles per cell and CFL {CFL} \
         unless the sweep varies them. Errors are relative to the closed form: period from the zero crossings \
         of the centre-of-mass velocity, amplitude from its extrema, history the RMS of its difference.\n\n\
         ## Fitted orders (least squares of ln error against ln dx)\n\n\
         | problem | kernel | transfer | period | amplitude |\n|---|---|---|---|---|\n",
        if quick { " (--quick)" } else { "" }
    );
    let amplitude = |f: &Fit| {
        summary
            .amplitude_fits
            .iter()
            .find(|a| a.problem == f.problem && a.kernel == f.kernel && a.transfer == f.transfer)
            .and_then(|a| a.order)
    };
    for f in summary.fits.iter().filter(|f| f.measure == "period") {
        s += &format!(
            "| {} | {} | {} | {} | {} |\n",
            f.problem,
            f.kernel,
            f.transfer,
            f.order.map_or("-".into(), |p| format!("{p:.2}")),
            amplitude(f).map_or("-".into(), |p| format!("{p:.2}"))
        );
    }
    s += &format!(
        "\nHydrostatic column (0.4 m of water, slip walls, quadratic PIC, 4 ppc; the largest \
         stress error over interior one-cell layers): fitted order {}.\n",
        summary
            .hydrostatic_order
            .map_or("-".into(), |p| format!("{p:.2}"))
    );
    s += "\n## Points\n\n| problem | sweep | dx (m) | ppc | kernel | transfer | cfl | period error | amplitude error \
          | history error | particles | steps | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    // The manufactured solution's points have their own table (`mms::markdown`).
    for p in points.iter().filter(|p| p.problem != crate::mms::PROBLEM) {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
            p.problem,
            p.sweep,
            p.dx,
            p.ppc,
            p.kernel,
            p.transfer,
            p.cfl,
            cell(p.error("period")),
            cell(p.error("amplitude")),
            cell(p.error("history")),
            p.particles,
            p.substeps,
            p.wall_s
        );
    }
    s += "\nCharts: `convergence_period`, `convergence_period_free`, `convergence_period_clamped`, \
          `convergence_amplitude`, `convergence_ppc`, \
          `convergence_mms`, `convergence_runout`, `convergence_hydrostatic` (`.png`, `.svg`); every point in \
          `points.csv` and `points.json`.\n";
    s
}

/// Runs the study, reporting each finished point to `progress`.
pub fn run(
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    let runs = plan(opts.quick);
    let total = runs.len()
        + crate::mms::len(opts.quick)
        + crate::runout::len(opts.quick)
        + crate::hydro::len(opts.quick);
    let mut points = Vec::with_capacity(total);
    for (i, (sweep, s)) in runs.iter().enumerate() {
        let p = run_point(sweep, s, opts)?;
        progress(Progress {
            done: i + 1,
            total,
            point: &p,
        });
        points.push(p);
    }
    let manufactured = crate::mms::sweep(opts, points.len(), total, progress)?;
    points.extend(manufactured);
    let (granular, runouts) = crate::runout::sweep(opts, points.len(), total, progress)?;
    points.extend(granular);
    let hydrostatic = crate::hydro::sweep(opts, points.len(), total, progress)?;
    points.extend(hydrostatic);
    let summary = ConvergenceSummary {
        study: NAME.into(),
        fits: [FIXED_FREE, FREE_FREE, CLAMPED]
            .iter()
            .flat_map(|problem| fits(&points, problem, "period"))
            .chain(fits(&points, crate::mms::PROBLEM, crate::mms::MEASURE))
            .collect(),
        amplitude_fits: fits(&points, FIXED_FREE, "amplitude"),
        hydrostatic_order: crate::hydro::order(&points),
    };
    let charts = vec![
        dx_chart(
            &points,
            FIXED_FREE,
            "period",
            SeriesLabelPosition::UpperLeft,
        ),
        dx_chart(&points, FREE_FREE, "period", SeriesLabelPosition::UpperLeft),
        dx_chart(&points, CLAMPED, "period", SeriesLabelPosition::UpperLeft),
        dx_chart(
            &points,
            FIXED_FREE,
            "amplitude",
            SeriesLabelPosition::LowerLeft,
        ),
        ppc_chart(&points),
        dx_chart(
            &points,
            crate::mms::PROBLEM,
            crate::mms::MEASURE,
            SeriesLabelPosition::LowerRight,
        ),
        crate::runout::chart(&runouts),
        crate::hydro::chart(&points),
    ];
    let markdown = markdown(&points, &summary, opts.quick)
        + &crate::mms::markdown(&points, &summary.fits)
        + &crate::runout::markdown(&runouts);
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
        extra_files: Vec::new(),
        heatmaps: Vec::new(),
    })
}
