//! The `convergence` study: error of the vibrating bar's first mode against dx, for both
//! kernels and the MLS, APIC and PIC transfers, with fitted orders; and, at one dx, against
//! particles per cell and the CFL number (what sets the error's order).

use crate::chart::{Chart, Series};
use crate::fit::fitted_order;
use crate::point::{Point, finite, settings_text, wide};
use crate::{Progress, StudyError, StudyOptions, StudyReport};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{BAR_LENGTH, BarSettings, vibrating_bar_run};
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;
use serde::{Deserialize, Serialize};

/// The study's name.
pub const NAME: &str = "convergence";
/// The one problem so far.
const PROBLEM: &str = "vibrating-bar";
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
    /// The error measure (`period`, `amplitude`).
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
    /// Fitted orders of the period error, per kernel and transfer.
    pub fits: Vec<Fit>,
    /// Fitted orders of the amplitude error, per kernel and transfer.
    pub amplitude_fits: Vec<Fit>,
}

/// Every run of the study, in order, with the sweep it belongs to.
fn plan(quick: bool) -> Vec<(&'static str, BarSettings)> {
    let dxs: &[Real] = if quick {
        &[1.0, 0.5, 0.25, 0.125]
    } else {
        &[1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125]
    };
    let at = |dx: Real, ppc, kernel, transfer, cfl| BarSettings {
        dx,
        ppc,
        kernel,
        transfer,
        cfl,
        thickness: THICKNESS_CELLS * dx,
    };
    let mut runs = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            for &dx in dxs {
                runs.push(("dx", at(dx, PPC, kernel, transfer, CFL)));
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

/// Runs one point.
fn run_point(sweep: &str, s: &BarSettings, opts: &StudyOptions) -> Result<Point, StudyError> {
    let started = std::time::Instant::now();
    let settings = || {
        settings_text(
            wide(s.dx),
            s.ppc,
            &s.kernel.to_string(),
            &s.transfer.to_string(),
            wide(s.cfl),
        )
    };
    let m = vibrating_bar_run(s, opts.pool.clone()).map_err(|source| StudyError::Point {
        problem: PROBLEM.into(),
        settings: settings(),
        source: Box::new(source),
    })?;
    Ok(Point {
        study: NAME.into(),
        problem: PROBLEM.into(),
        sweep: sweep.into(),
        dx: wide(s.dx),
        cells: BAR_LENGTH / wide(s.dx),
        ppc: s.ppc,
        kernel: s.kernel.to_string(),
        transfer: s.transfer.to_string(),
        cfl: wide(s.cfl),
        period_error: finite(m.period_error()),
        amplitude_error: finite(m.amplitude_error()),
        history_error: finite(m.history_error),
        wall_s: started.elapsed().as_secs_f64(),
        particles: m.particles as u64,
        substeps: m.steps,
        particle_steps: m.particles as u64 * m.steps,
        peak_memory_bytes: m.heap_bytes as u64,
    })
}

/// The points of the dx sweep for `kernel` and `transfer`, as `(dx, error)`.
fn dx_series(
    points: &[Point],
    kernel: KernelKind,
    transfer: Transfer,
    error: fn(&Point) -> Option<f64>,
) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| {
            p.sweep == "dx" && p.kernel == kernel.to_string() && p.transfer == transfer.to_string()
        })
        .map(|p| (p.dx, error(p).unwrap_or(f64::NAN)))
        .collect()
}

fn fits(points: &[Point], measure: &str, error: fn(&Point) -> Option<f64>) -> Vec<Fit> {
    let mut out = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            let series = dx_series(points, kernel, transfer, error);
            out.push(Fit {
                problem: PROBLEM.into(),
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

/// A colour per (kernel, transfer): blue, orange, green for MLS, APIC, PIC; darker for cubic.
fn colour(kernel: KernelKind, transfer: Transfer) -> RGBColor {
    let base = match transfer {
        Transfer::Apic => (230, 120, 20),
        Transfer::Pic => (40, 160, 60),
        _ => (30, 100, 220),
    };
    match kernel {
        KernelKind::Quadratic => RGBColor(base.0, base.1, base.2),
        KernelKind::Cubic => RGBColor(base.0 / 2, base.1 / 2, base.2 / 2),
    }
}

fn order_text(order: Option<f64>) -> String {
    order.map_or("no fit".into(), |p| format!("order {p:.2}"))
}

/// The error-against-dx chart of one measure, the fitted order of each line in its legend.
fn dx_chart(
    points: &[Point],
    measure: &str,
    error: fn(&Point) -> Option<f64>,
    legend: SeriesLabelPosition,
) -> Chart {
    let mut series = Vec::new();
    for kernel in KERNELS {
        for transfer in TRANSFERS {
            let pts = dx_series(points, kernel, transfer, error);
            let label = format!(
                "{kernel} {}: {}",
                transfer.to_string().to_uppercase(),
                order_text(fitted_order(&pts))
            );
            series.push(Series {
                label,
                points: pts,
                colour: colour(kernel, transfer),
            });
        }
    }
    Chart {
        stem: format!("convergence_{measure}"),
        title: format!("Vibrating bar: {measure} error of the first mode against dx"),
        x_desc: "grid spacing dx (m); bar length 25 m".into(),
        y_desc: format!("relative {measure} error (1)"),
        series,
        legend,
    }
}

/// Period error against particles per cell at dx = [`PROBE_DX`], MLS.
fn ppc_chart(points: &[Point]) -> Chart {
    let series = KERNELS
        .iter()
        .map(|&kernel| Series {
            label: format!("{kernel} MLS, dx = {PROBE_DX} m"),
            points: points
                .iter()
                .filter(|p| {
                    p.dx == wide(PROBE_DX)
                        && p.cfl == wide(CFL)
                        && p.kernel == kernel.to_string()
                        && p.transfer == "mls"
                })
                .map(|p| (f64::from(p.ppc), p.period_error.unwrap_or(f64::NAN)))
                .collect(),
            colour: colour(kernel, Transfer::Mls),
        })
        .collect();
    Chart {
        stem: "convergence_ppc".into(),
        title: "Vibrating bar: period error against particles per cell".into(),
        x_desc: "particles per cell (1)".into(),
        y_desc: "relative period error (1)".into(),
        series,
        legend: SeriesLabelPosition::LowerRight,
    }
}

fn cell(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| format!("{x:.3e}"))
}

/// The study's `summary.md`.
fn markdown(points: &[Point], summary: &ConvergenceSummary, quick: bool) -> String {
    let mut s = format!(
        "# convergence{}\n\nVibrating bar (fixed-free, E = 100 Pa, rho = 1 kg/m^3, L = 25 m, v0 = 0.1 m/s), \
         first mode for two periods; {THICKNESS_CELLS} cells thick, {PPC} particles per cell and CFL {CFL} \
         unless the sweep varies them. Errors are relative to the closed form: period from the zero crossings \
         of the centre-of-mass velocity, amplitude from its extrema, history the RMS of its difference.\n\n\
         ## Fitted orders (least squares of ln error against ln dx)\n\n\
         | kernel | transfer | period | amplitude |\n|---|---|---|---|\n",
        if quick { " (--quick)" } else { "" }
    );
    for (f, a) in summary.fits.iter().zip(&summary.amplitude_fits) {
        s += &format!(
            "| {} | {} | {} | {} |\n",
            f.kernel,
            f.transfer,
            f.order.map_or("-".into(), |p| format!("{p:.2}")),
            a.order.map_or("-".into(), |p| format!("{p:.2}"))
        );
    }
    s += "\n## Points\n\n| sweep | dx (m) | ppc | kernel | transfer | cfl | period error | amplitude error \
          | history error | particles | steps | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for p in points {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
            p.sweep,
            p.dx,
            p.ppc,
            p.kernel,
            p.transfer,
            p.cfl,
            cell(p.period_error),
            cell(p.amplitude_error),
            cell(p.history_error),
            p.particles,
            p.substeps,
            p.wall_s
        );
    }
    s += "\nCharts: `convergence_period`, `convergence_amplitude`, `convergence_ppc` (`.png`, `.svg`); \
          every point in `points.csv` and `points.json`.\n";
    s
}

/// Runs the study, reporting each finished point to `progress`.
pub fn run(
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    let runs = plan(opts.quick);
    let mut points = Vec::with_capacity(runs.len());
    for (i, (sweep, s)) in runs.iter().enumerate() {
        let p = run_point(sweep, s, opts)?;
        progress(Progress {
            done: i + 1,
            total: runs.len(),
            point: &p,
        });
        points.push(p);
    }
    let summary = ConvergenceSummary {
        study: NAME.into(),
        fits: fits(&points, "period", |p| p.period_error),
        amplitude_fits: fits(&points, "amplitude", |p| p.amplitude_error),
    };
    let charts = vec![
        dx_chart(
            &points,
            "period",
            |p| p.period_error,
            SeriesLabelPosition::UpperLeft,
        ),
        dx_chart(
            &points,
            "amplitude",
            |p| p.amplitude_error,
            SeriesLabelPosition::LowerLeft,
        ),
        ppc_chart(&points),
    ];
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
    })
}
