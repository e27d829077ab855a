//! The cubic kernel next to walls: the settled water column of the convergence study
//! ([`firn_validate::hydrostatic_run`]: 0.4 m of water in a 1 m tank with slip walls, PIC, 4
//! particles per cell on a lattice, settled for 2 s and averaged over 0.5 s more), its
//! vertical stress layer by layer from the floor up against the weight of the water above,
//! with the quadratic and the cubic kernel. The cubic stencil reaches two cells, the
//! quadratic's one and a half: the wall's nodes act on more of the water.

use super::Plan;
use super::modes::colour;
use crate::StudyError;
use crate::chart::{Chart, Scale, Series};
use crate::point::{OK, Point, Run, errors};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{HydrostaticMeasure, Numerics, hydrostatic_run};
use plotters::chart::SeriesLabelPosition;
use std::sync::Arc;

/// The problem's name (a point's `problem`).
const PROBLEM: &str = "hydrostatic-column";
/// The column's height (m): cells count across it.
const HEIGHT: f64 = 0.4;
/// The kernels compared.
const KERNELS: [KernelKind; 2] = [KernelKind::Quadratic, KernelKind::Cubic];

/// Cells per metre of the runs (dx = 1 / n).
fn per_metre(plan: &Plan) -> &'static [u32] {
    if plan.quick { &[16] } else { &[32, 64] }
}

/// How many runs [`run`] makes.
pub(super) fn runs(plan: &Plan) -> usize {
    KERNELS.len() * per_metre(plan).len()
}

/// One settled column.
#[derive(Clone, Debug)]
pub(super) struct WallRun {
    /// The kernel.
    pub kernel: KernelKind,
    /// Cells per metre.
    pub per_metre: u32,
    /// What it measured.
    pub measure: HydrostaticMeasure,
}

impl WallRun {
    /// `(sigma_yy - reference) / (rho g H)` of the layer whose bottom is `height` cells above
    /// the floor's top (-1: the cell inside the wall layer), if it holds particles.
    pub(super) fn error_at(&self, height: f64) -> Option<f64> {
        self.measure
            .profile
            .iter()
            .find(|l| l.height == height)
            .map(|l| (l.stress - l.reference) / self.measure.foot_pressure)
    }

    /// The mean `|error|` of the two layers at the floor (the cell inside the wall layer and
    /// the first above it).
    pub(super) fn floor_error(&self) -> f64 {
        let e: Vec<f64> = [-1.0, 0.0]
            .iter()
            .filter_map(|&h| self.error_at(h))
            .collect();
        e.iter().map(|e| e.abs()).sum::<f64>() / e.len().max(1) as f64
    }
}

/// Settles the column with each kernel at each resolution of the plan, handing each point to
/// `record` as it finishes.
pub(super) fn run(
    plan: &Plan,
    pool: &Arc<rayon::ThreadPool>,
    record: &mut dyn FnMut(Point),
) -> Result<Vec<WallRun>, StudyError> {
    let mut out = Vec::new();
    for &n in per_metre(plan) {
        for kernel in KERNELS {
            let num = Numerics {
                transfer: Transfer::Pic,
                kernel,
                ..Numerics::at(1.0 / n as Real)
            };
            let run = Run {
                study: super::NAME,
                problem: PROBLEM,
                sweep: "wall",
                material: "fluid",
                num,
                cells: HEIGHT * f64::from(n),
            };
            let started = std::time::Instant::now();
            let measure = hydrostatic_run(&num, pool.clone()).map_err(|e| run.failed(e))?;
            let w = WallRun {
                kernel,
                per_metre: n,
                measure,
            };
            let at = |h| w.error_at(h).unwrap_or(f64::NAN);
            let p = run.point(
                errors([
                    ("floor_stress", w.floor_error()),
                    ("interior_stress", w.measure.error),
                    ("wall_layer_stress", at(-1.0)),
                    ("first_cell_stress", at(0.0)),
                    ("second_cell_stress", at(1.0)),
                    ("third_cell_stress", at(2.0)),
                    ("lowest_particle", w.measure.lowest),
                ]),
                OK,
                started.elapsed().as_secs_f64(),
                w.measure.cost,
            );
            record(p);
            out.push(w);
        }
    }
    Ok(out)
}

/// `|error|` of every layer against its height above the floor, per kernel and resolution.
pub(super) fn chart(walls: &[WallRun]) -> Chart {
    let series = walls
        .iter()
        .enumerate()
        .map(|(k, w)| {
            let points = w
                .measure
                .profile
                .iter()
                .map(|l| {
                    let e = (l.stress - l.reference) / w.measure.foot_pressure;
                    (l.height + 0.5, e.abs())
                })
                .collect();
            Series::line(
                format!("{}, dx = 1/{} m", w.kernel, w.per_metre),
                points,
                colour(k),
            )
        })
        .collect();
    Chart {
        stem: "stability_wall_stress".into(),
        title: "Settled water column: vertical stress error by height (PIC, 4 ppc)".into(),
        x_desc: "height of the layer's middle above the floor's wall layer (cells)".into(),
        y_desc: "|sigma_yy - weight above| / (rho g H) (1)".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        series,
        legend: SeriesLabelPosition::UpperRight,
    }
}

/// The summary's paragraph on the kernels next to walls.
pub(super) fn paragraph(walls: &[WallRun]) -> String {
    let each: Vec<String> = walls
        .iter()
        .map(|w| {
            let at = |h| w.error_at(h).map_or("-".into(), |e| format!("{e:+.3}"));
            let interior = if w.measure.error.is_finite() {
                format!("{:.4} at most in the interior", w.measure.error)
            } else {
                "no interior layer".into()
            };
            format!(
                "{} at dx = 1/{}: {}, {}, {}, {} in the layers from the one inside the wall \
                 layer up, {interior}, lowest particle {:+.2} cells",
                w.kernel,
                w.per_metre,
                at(-1.0),
                at(0.0),
                at(1.0),
                at(2.0),
                w.measure.lowest,
            )
        })
        .collect();
    let ratios: Vec<String> = walls
        .iter()
        .filter(|w| w.kernel == KernelKind::Cubic)
        .filter_map(|c| {
            let q = walls
                .iter()
                .find(|q| q.kernel == KernelKind::Quadratic && q.per_metre == c.per_metre)?;
            Some(format!(
                "{:.2} times the quadratic's at dx = 1/{}",
                c.floor_error() / q.floor_error(),
                c.per_metre
            ))
        })
        .collect();
    format!(
        "- **The kernels next to a wall** (`stability_wall_stress`): the settled water column \
         of the convergence study ({HEIGHT} m of water, slip walls, PIC, 4 ppc), its vertical \
         stress in one-cell layers of a central strip against the weight of the water above, \
         relative to the pressure at its foot: {}. The particles within a cell of the floor \
         carry the wall's reaction: their stress is wrong by a large fraction of the foot \
         pressure with either kernel, and the cubic's error there (mean of the two layers) is \
         {}. What to do: read pressures and contact forces off particles \
         at least 2 cells (3 with the cubic kernel) from a wall, and prefer the quadratic \
         kernel where the load on a wall matters.\n",
        each.join("; "),
        ratios.join(", "),
    )
}
