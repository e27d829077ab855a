//! Numerical fracture: an elastic bar pulled apart by two sticky grips at constant speed. The
//! continuum bar stretches evenly and never breaks (the material has no failure); an MPM bar
//! sampled too coarsely tears once its particles drift more than a stencil apart, because the
//! grid between them then carries no mass and no stress. Measured per particles per cell: the
//! widest gap in the body (the longest edge of its particles' minimum spanning tree, the link
//! length that would join every particle into one piece) against the stretch.

use super::Plan;
use super::modes::colour;
use crate::StudyError;
use crate::chart::{Chart, Scale, Series};
use crate::point::{OK, Point, Run, errors};
use firn_material::FixedCorotated;
use firn_math::{KernelKind, Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, Collider, ColliderShape, ContactKind, SimConfig, Simulation};
use firn_validate::{Numerics, RunCost};
use plotters::chart::SeriesLabelPosition;
use std::sync::Arc;

/// The problem's name (a point's `problem`).
pub(super) const PROBLEM: &str = "pulled-bar";
/// Particles per cell of the sweep (the full study adds 16).
const PPCS: [u32; 4] = [1, 4, 9, 16];
/// Grid spacing (m), in the quick study too: the bar is 16 x 4 cells.
pub(super) const DX: Real = 1.0 / 64.0;
/// Rest length and height of the bar (m).
const BAR: [Real; 2] = [0.25, 0.0625];
/// Length of each end held in a grip (m).
const GRIP: Real = 0.03125;
/// Speed of each grip (m/s), outwards: the gauge's strain rate is `2 PULL / gauge` = 1.1 / s,
/// slow against the time a wave takes to cross it (0.04 s), so the bar stretches evenly.
const PULL: Real = 0.1;
/// The domain (m): room for the grips to travel.
const DOMAIN: [Real; 2] = [1.5, 0.4];
/// Seed of the jittered sampling.
const SEED: u64 = 11;
/// The CFL number of the runs (the simulator's default).
const CFL: Real = 0.5;
/// The gap (in cells) past which the bar counts as torn: wider than the quadratic stencil
/// (3 cells), so no grid node takes mass from both sides.
pub(super) const TORN_GAP: f64 = 3.0;

/// The stretch the full (quick) run pulls the gauge to.
pub(super) fn max_stretch(plan: &Plan) -> f64 {
    if plan.quick { 1.8 } else { 3.0 }
}

/// The particles per cell the study pulls bars at.
pub(super) fn ppcs(plan: &Plan) -> &'static [u32] {
    if plan.quick { &PPCS[..3] } else { &PPCS }
}

/// The free length between the grips at rest (m).
fn gauge() -> f64 {
    f64::from(BAR[0] - 2.0 * GRIP)
}

/// One sample of a pulled bar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TearSample {
    /// Stretch of the gauge: grip separation over its rest value.
    pub stretch: f64,
    /// The widest gap in the body (cells): the longest edge of its minimum spanning tree.
    pub gap: f64,
}

/// One pulled bar.
#[derive(Clone, Debug)]
pub(super) struct Tear {
    /// Particles per cell.
    pub ppc: u32,
    /// Evenly spaced samples over the pull.
    pub history: Vec<TearSample>,
    /// The stretch at which the gap first exceeded [`TORN_GAP`], if it did.
    pub torn_at: Option<f64>,
    /// `ok`, or the guard's message if it stopped the run.
    pub outcome: String,
    /// The point of the run.
    pub point: Point,
}

/// The longest edge of the Euclidean minimum spanning tree of `x` (Prim's algorithm, `O(n^2)`,
/// a few hundred particles): the smallest link length that joins every point into one cluster.
pub(super) fn widest_gap(x: &[Vector2]) -> f64 {
    let n = x.len();
    if n < 2 {
        return 0.0;
    }
    let d2 = |a: &Vector2, b: &Vector2| {
        let (dx, dy) = (f64::from(a.x - b.x), f64::from(a.y - b.y));
        dx * dx + dy * dy
    };
    let mut best: Vec<f64> = x.iter().map(|p| d2(p, &x[0])).collect();
    let mut joined = vec![false; n];
    joined[0] = true;
    let mut longest: f64 = 0.0;
    for _ in 1..n {
        let (k, d) = best
            .iter()
            .enumerate()
            .filter(|(i, _)| !joined[*i])
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, d)| (i, *d))
            .unwrap_or((0, 0.0));
        joined[k] = true;
        longest = longest.max(d);
        for (i, b) in best.iter_mut().enumerate() {
            if !joined[i] {
                *b = b.min(d2(&x[i], &x[k]));
            }
        }
    }
    longest.sqrt()
}

/// The bar at rest between its grips, at `ppc` particles per cell.
fn build(ppc: u32, pool: Arc<rayon::ThreadPool>) -> Result<Simulation<2>, StudyError> {
    let dx = DX;
    let lo = Vector2::new(0.5 * (DOMAIN[0] - BAR[0]), 0.5 * (DOMAIN[1] - BAR[1]));
    let hi = lo + Vector2::new(BAR[0], BAR[1]);
    let (x, vol) = sample(
        &Shape::Box { min: lo, max: hi },
        dx,
        ppc,
        Sampling::Jittered,
        SEED,
    );
    let failed = |e: String| StudyError::Point {
        problem: PROBLEM.into(),
        settings: format!("dx {dx} m, {ppc} ppc"),
        source: Box::new(firn_validate::ValidateError::Setup(e)),
    };
    let jelly = FixedCorotated::new(2e4, 0.3, 1000.0).map_err(|e| failed(e.to_string()))?;
    let v = vec![Vector2::zeros(); x.len()];
    let body: AnyBody<2> = Box::new(Body::new("jelly", jelly, x, v, vol));
    // Each grip reaches two cells past the bar on its three outer sides.
    let margin = 2.0 * dx;
    let grip = |from: Real, to: Real, speed: Real| Collider {
        shape: ColliderShape::Box {
            min: [from, lo.y - margin],
            max: [to, hi.y + margin],
        },
        kind: ContactKind::Sticky,
        friction: 0.0,
        velocity: [speed, 0.0],
    };
    let cfg = SimConfig::<2> {
        domain_max: DOMAIN,
        gravity: [0.0, 0.0],
        kernel: KernelKind::Quadratic,
        transfer: firn_sim::Transfer::Mls,
        cfl: CFL,
        colliders: vec![
            grip(lo.x - margin, lo.x + GRIP, -PULL),
            grip(hi.x - GRIP, hi.x + margin, PULL),
        ],
        ..SimConfig::<2>::unit_box(dx)
    };
    Simulation::new(cfg, vec![body], pool).map_err(|e| failed(e.to_string()))
}

/// Pulls the bar at `ppc` particles per cell to the plan's stretch.
pub(super) fn run(plan: &Plan, ppc: u32, pool: Arc<rayon::ThreadPool>) -> Result<Tear, StudyError> {
    let started = std::time::Instant::now();
    let mut sim = build(ppc, pool)?;
    let mut heap = sim.heap_bytes();
    let dx = f64::from(DX);
    let duration = (max_stretch(plan) - 1.0) * gauge() / (2.0 * f64::from(PULL));
    let mut history = Vec::new();
    let mut outcome = OK.to_string();
    for k in 0..=plan.samples {
        let t = duration * k as f64 / plan.samples as f64;
        if let Err(e) = sim.advance_to(t) {
            outcome = e.to_string();
            break;
        }
        heap = heap.max(sim.heap_bytes());
        history.push(TearSample {
            stretch: 1.0 + 2.0 * f64::from(PULL) * sim.time() / gauge(),
            gap: widest_gap(sim.bodies()[0].positions()) / dx,
        });
    }
    let torn_at = history.iter().find(|s| s.gap > TORN_GAP).map(|s| s.stretch);
    let last = history.last().copied();
    let run = Run {
        study: super::NAME,
        problem: PROBLEM,
        sweep: "fracture",
        material: "fixed-corotated",
        num: Numerics {
            ppc,
            ..Numerics::at(DX)
        },
        cells: f64::from(BAR[0] / DX),
    };
    let point = run.point(
        errors([
            ("final_gap", last.map_or(f64::NAN, |s| s.gap)),
            ("final_stretch", last.map_or(f64::NAN, |s| s.stretch)),
            ("tear_stretch", torn_at.unwrap_or(f64::NAN)),
        ]),
        &outcome,
        started.elapsed().as_secs_f64(),
        RunCost::of(&sim, heap),
    );
    Ok(Tear {
        ppc,
        history,
        torn_at,
        outcome,
        point,
    })
}

/// The widest gap against the stretch per particles per cell, with the tear threshold.
pub(super) fn chart(tears: &[Tear]) -> Chart {
    let mut series: Vec<Series> = tears
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let torn = t
                .torn_at
                .map_or("held".into(), |s| format!("torn at stretch {s:.2}"));
            let points = t.history.iter().map(|s| (s.stretch, s.gap)).collect();
            Series::path(format!("{} per cell: {torn}", t.ppc), points, colour(k))
        })
        .collect();
    let end = tears
        .iter()
        .filter_map(|t| t.history.last())
        .map(|s| s.stretch)
        .fold(1.0, f64::max);
    series.push(Series::path(
        format!("torn: {TORN_GAP} cells, no node shared"),
        vec![(1.0, TORN_GAP), (end, TORN_GAP)],
        plotters::style::RGBColor(0, 0, 0),
    ));
    Chart {
        stem: "stability_fracture".into(),
        title: "Jelly bar pulled apart: the widest gap between its particles (MLS, quadratic)"
            .into(),
        x_desc: "stretch of the gauge (grip separation / rest separation)".into(),
        y_desc: "widest gap in the body (cells): longest spanning-tree edge".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        series,
        legend: SeriesLabelPosition::LowerRight,
    }
}

/// The summary's paragraph on numerical fracture.
pub(super) fn paragraph(plan: &Plan, tears: &[Tear]) -> String {
    let each: Vec<String> = tears
        .iter()
        .map(|t| {
            let at = t
                .torn_at
                .map_or(format!("held to {:.2}", max_stretch(plan)), |s| {
                    format!("tore at {s:.2}")
                });
            let failed = if t.outcome == OK {
                String::new()
            } else {
                format!(" (then the guard: {})", t.outcome)
            };
            format!("{} ppc {at}{failed}", t.ppc)
        })
        .collect();
    format!(
        "- **Numerical fracture** (`stability_fracture`): a fixed-corotated jelly bar (E = 20 \
         kPa, {} x {} m, dx = 1/{} m) held {GRIP} m deep at each end by a sticky box collider \
         and pulled apart at {PULL} m/s per grip, no gravity, MLS quadratic, cfl {CFL}, \
         jittered sampling. The material has no failure: a continuum bar stretches evenly. \
         The widest gap in the body (the longest edge of the particles' minimum spanning tree) \
         counts as a tear above {TORN_GAP} cells, where no grid node takes mass from both \
         sides. Up to a stretch of {:.1}: {}. A tear grows with the grips' travel: the two \
         pieces relax and the grid carries no force across the gap. What to do: keep a body's stretch under the tear \
         stretch of its sampling above, or sample it more finely; stretched far enough, it \
         tears at every sampling tried here.\n",
        BAR[0],
        BAR[1],
        (1.0 / DX).round(),
        max_stretch(plan),
        each.join(", "),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_widest_gap_is_the_longest_spanning_tree_edge() {
        // A row of points 1 apart and a second row 5 beyond it: the tree's longest edge is 5.
        let mut x: Vec<Vector2> = (0..4).map(|i| Vector2::new(i as Real, 0.0)).collect();
        x.extend((0..3).map(|i| Vector2::new(8.0 + i as Real, 0.0)));
        assert!((widest_gap(&x) - 5.0).abs() < 1e-6);
        // A square lattice of spacing 0.5 is joined at 0.5.
        let grid: Vec<Vector2> = (0..25)
            .map(|i| Vector2::new(0.5 * (i % 5) as Real, 0.5 * (i / 5) as Real))
            .collect();
        assert!((widest_gap(&grid) - 0.5).abs() < 1e-6);
        assert_eq!(widest_gap(&grid[..1]), 0.0);
    }
}
