//! The 2D granular column collapse against Lube et al. 2005's runout law, parameterised by
//! its numerical settings: the `column-collapse` case and `firn study pareto` run it.

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::Sand;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation, Transfer, WallKind};
use std::sync::Arc;

/// Lube et al. 2005's scaling of the normalised runout of a collapsing granular column of aspect
/// ratio `a = H0 / L0`: about `1.2 a` for `a < 1.8` and `1.9 a^(2/3)` above.
pub fn lube_2005_runout(a: f64) -> f64 {
    if a < 1.8 {
        1.2 * a
    } else {
        1.9 * a.powf(2.0 / 3.0)
    }
}

/// What one column collapse measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColumnMeasure {
    /// Normalised runout `(L_inf - L0) / L0` of the deposit.
    pub runout: f64,
    /// Lube et al. 2005's runout at the column's aspect ratio.
    pub reference: f64,
    /// What the run cost.
    pub cost: RunCost,
}

impl ColumnMeasure {
    /// `|runout - reference| / reference`.
    pub fn error(&self) -> f64 {
        crate::report::rel(self.runout, self.reference)
    }
}

/// Collapses a 2D plane-strain column of Klar 2016 sand with aspect ratio `a` and width `l0`
/// (m), on a rough floor against a rough wall, at settings `num`, until it is at rest, and
/// measures the front of its continuous deposit.
pub fn column_collapse_run(
    num: &Numerics,
    a: f64,
    l0: Real,
    pool: Arc<rayon::ThreadPool>,
) -> Result<ColumnMeasure, ValidateError> {
    let dx = num.dx;
    let h0 = (a as Real) * l0;
    let wall = 3.0 * dx;
    let runout = (lube_2005_runout(a) as Real + 1.0) * l0;
    let cells = |extent: Real| (extent / dx).ceil();
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.domain_max = [
        cells(wall + 1.6 * runout + 4.0 * dx) * dx,
        cells(wall + 1.2 * h0 + 4.0 * dx) * dx,
    ];
    cfg.walls.kind = WallKind::Sticky;
    num.configure(&mut cfg);
    let shape = Shape::Box {
        min: Vector2::new(wall, wall),
        max: Vector2::new(wall + l0, wall + h0),
    };
    let (x, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
    let v = vec![Vector2::zeros(); x.len()];
    let body: AnyBody<2> = Box::new(Body::new("sand", Sand::klar_2016(), x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let seen = sim.heap_bytes();
    crate::granular::settle(&mut sim, h0)?;
    // Front of the continuous deposit: columns one particle spacing wide, walked from the wall.
    let spacing = dx / (num.ppc as Real).sqrt();
    let bins = (sim.config().domain_max[0] / spacing) as usize + 2;
    let xs = sim.bodies()[0]
        .positions()
        .iter()
        .map(|p| (p.x - wall).max(0.0));
    let front = crate::granular::front(xs, spacing, bins);
    Ok(ColumnMeasure {
        runout: ((front - l0) / l0) as f64,
        reference: lube_2005_runout(a),
        cost: RunCost::of(&sim, seen),
    })
}

/// Normalised runout `(L_inf - L0) / L0` of the column of [`column_collapse_run`] at the
/// `column-collapse` case's settings: 4 particles per cell, quadratic kernel, APIC, CFL 0.5.
pub fn column_runout(
    pool: Arc<rayon::ThreadPool>,
    a: f64,
    l0: Real,
    dx: Real,
) -> Result<f64, ValidateError> {
    let num = Numerics {
        transfer: Transfer::Apic,
        ..Numerics::at(dx)
    };
    Ok(column_collapse_run(&num, a, l0, pool)?.runout)
}
