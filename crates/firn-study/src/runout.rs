//! The `convergence` study's granular part: does the runout of a collapsing sand column
//! converge as dx shrinks? An aspect-ratio-2 column (Lube et al. 2005's regime past its break
//! at 1.8) down to 80 cells over its height, with APIC (the `column-collapse` case's scheme)
//! and MLS.

use crate::chart::{Chart, Scale, Series, Style, colour};
use crate::point::{OK, Point, Run, errors};
use crate::{Progress, StudyError, StudyOptions};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{Numerics, column_collapse_run, lube_2005_runout};
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;

/// The problem's name in the points.
pub const PROBLEM: &str = "column-collapse";
/// The column's aspect ratio `H0 / L0`.
const ASPECT: f64 = 2.0;
/// The column's width (m).
const WIDTH: f64 = 0.08;
const TRANSFERS: [Transfer; 2] = [Transfer::Apic, Transfer::Mls];

/// Cells over the column's height of the sweep.
fn cells(quick: bool) -> &'static [f64] {
    if quick {
        &[10.0, 20.0]
    } else {
        &[10.0, 20.0, 40.0, 80.0]
    }
}

/// How many runs the sweep makes.
pub fn len(quick: bool) -> usize {
    cells(quick).len() * TRANSFERS.len()
}

/// A measured runout: `(transfer, cells, (L - L0) / L0)`.
pub type Runout = (Transfer, f64, f64);

/// Runs the sweep; `done` counts the study's points finished before it.
pub fn sweep(
    opts: &StudyOptions,
    done: usize,
    total: usize,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<(Vec<Point>, Vec<Runout>), StudyError> {
    let (mut points, mut runouts) = (Vec::new(), Vec::new());
    for transfer in TRANSFERS {
        for &n in cells(opts.quick) {
            let num = Numerics {
                transfer,
                kernel: KernelKind::Quadratic,
                ..Numerics::at((ASPECT * WIDTH / n) as Real)
            };
            let run = Run {
                study: crate::convergence::NAME,
                problem: PROBLEM,
                sweep: "dx",
                material: "sand",
                num,
                cells: n,
            };
            let started = std::time::Instant::now();
            let m = column_collapse_run(&num, ASPECT, WIDTH as Real, opts.pool.clone())
                .map_err(|e| run.failed(e))?;
            let p = run.point(
                errors([("runout", m.error())]),
                OK,
                started.elapsed().as_secs_f64(),
                m.cost,
            );
            crate::record(&mut points, p, (done, total), progress);
            runouts.push((transfer, n, m.runout));
        }
    }
    Ok((points, runouts))
}

/// The normalised runout against cells over the height, with Lube et al. 2005's value.
pub fn chart(runouts: &[Runout]) -> Chart {
    let mut series: Vec<Series> = TRANSFERS
        .iter()
        .map(|&t| {
            let pts = runouts
                .iter()
                .filter(|r| r.0 == t)
                .map(|r| (r.1, r.2))
                .collect();
            Series::line(
                format!("quadratic {}, 4 ppc", t.to_string().to_uppercase()),
                pts,
                colour(KernelKind::Quadratic, t),
            )
        })
        .collect();
    let span = runouts
        .iter()
        .map(|r| r.1)
        .fold((f64::MAX, 0.0f64), |(lo, hi), c| (lo.min(c), hi.max(c)));
    let lube = lube_2005_runout(ASPECT);
    series.push(Series {
        label: format!("Lube et al. 2005: {lube:.2}"),
        points: vec![(span.0, lube), (span.1, lube)],
        colour: RGBColor(0, 0, 0),
        style: Style::Path,
        labels: Vec::new(),
    });
    Chart {
        stem: "convergence_runout".into(),
        title: format!("Sand column, aspect ratio {ASPECT}: runout against resolution"),
        x_desc: "cells over the column's height (1)".into(),
        y_desc: "normalised runout (L - L0) / L0 (1)".into(),
        x_scale: Scale::Log,
        y_scale: Scale::Linear,
        series,
        legend: SeriesLabelPosition::LowerRight,
    }
}

/// The sweep's section of `summary.md`.
pub fn markdown(runouts: &[Runout]) -> String {
    let mut s = format!(
        "\n## Granular runout against resolution\n\nAspect ratio {ASPECT}, width {WIDTH} m, Klar \
         2016 sand on a rough floor; Lube et al. 2005: {:.3}.\n\n| transfer | cells over the height \
         | runout (L - L0) / L0 |\n|---|---|---|\n",
        lube_2005_runout(ASPECT)
    );
    for (t, n, r) in runouts {
        s += &format!("| {t} | {n} | {r:.3} |\n");
    }
    s
}
