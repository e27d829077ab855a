//! The `convergence` study's hydrostatic part: the settled water column's vertical stress
//! against the weight above, against dx (PIC, which damps the start-up sloshing so that the
//! column settles within the run; the equilibrium does not depend on the transfer).

use crate::chart::{Chart, Scale, Series, colour};
use crate::fit::fitted_order;
use crate::point::{OK, Point, Run, errors};
use crate::{Progress, StudyError, StudyOptions};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{Numerics, hydrostatic_run};
use plotters::chart::SeriesLabelPosition;

/// The problem's name in the points.
pub const PROBLEM: &str = "hydrostatic-column";
/// The column's height (m): cells count across it.
const HEIGHT: f64 = 0.4;

/// Cells per metre of the sweep (dx = 1 / n).
fn per_metre(quick: bool) -> &'static [f64] {
    if quick {
        &[32.0, 64.0]
    } else {
        &[32.0, 64.0, 128.0]
    }
}

/// How many runs the sweep makes.
pub fn len(quick: bool) -> usize {
    per_metre(quick).len()
}

/// Runs the sweep; `done` counts the study's points finished before it.
pub fn sweep(
    opts: &StudyOptions,
    done: usize,
    total: usize,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Vec<Point>, StudyError> {
    let mut points = Vec::new();
    for &n in per_metre(opts.quick) {
        let num = Numerics {
            transfer: Transfer::Pic,
            ..Numerics::at((1.0 / n) as Real)
        };
        let run = Run {
            study: crate::convergence::NAME,
            problem: PROBLEM,
            sweep: "dx",
            material: "fluid",
            num,
            cells: HEIGHT * n,
        };
        let started = std::time::Instant::now();
        let m = hydrostatic_run(&num, opts.pool.clone()).map_err(|e| run.failed(e))?;
        let p = run.point(
            errors([("stress", m.error)]),
            OK,
            started.elapsed().as_secs_f64(),
            m.cost,
        );
        crate::record(&mut points, p, (done, total), progress);
    }
    Ok(points)
}

/// `(dx, stress error)` of the sweep's points.
fn series(points: &[Point]) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| p.problem == PROBLEM)
        .map(|p| (p.dx, p.error("stress").unwrap_or(f64::NAN)))
        .collect()
}

/// The fitted order of the stress error in dx.
pub fn order(points: &[Point]) -> Option<f64> {
    fitted_order(&series(points))
}

/// The stress error against dx, its fitted order in the legend.
pub fn chart(points: &[Point]) -> Chart {
    let pts = series(points);
    let order = fitted_order(&pts).map_or("no fit".into(), |p| format!("order {p:.2}"));
    Chart {
        stem: "convergence_hydrostatic".into(),
        title: "Hydrostatic column: vertical stress error against dx".into(),
        x_desc: "grid spacing dx (m); column 0.4 m high".into(),
        y_desc: "max |sigma_yy - rho g depth| / (rho g H) (1)".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Log,
        series: vec![Series::line(
            format!("quadratic PIC, 4 ppc: {order}"),
            pts,
            colour(KernelKind::Quadratic, Transfer::Pic),
        )],
        legend: SeriesLabelPosition::UpperLeft,
    }
}
