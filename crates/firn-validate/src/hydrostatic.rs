//! The hydrostatic column: a 2D water column settled under gravity in a tank with slip walls,
//! its vertical stress against the weight of the water above, parameterised by its numerical
//! settings (the `hydrostatic-column` case and `firn study convergence` run it).

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::Fluid;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation, WallKind};
use std::sync::Arc;

/// What one hydrostatic column measured.
#[derive(Clone, Debug, PartialEq)]
pub struct HydrostaticMeasure {
    /// Largest `|sigma_yy - sigma_ref| / (rho g H)` over the interior one-cell layers of a
    /// central strip, each averaged over 0.5 s after 2 s of settling (3 cells at the floor
    /// and at the free surface left out); NaN if the column has no interior layer.
    pub error: f64,
    /// Measured and reference `sigma_yy` at the deepest compared layer (Pa).
    pub deepest: (f64, f64),
    /// Snapshots averaged.
    pub snapshots: usize,
    /// The reference scale of the errors: the pressure at the column's foot, `rho g H` (Pa).
    pub foot_pressure: f64,
    /// Every one-cell layer of the central strip from the floor up, the floor's and the free
    /// surface's included (the `error` leaves 3 out at each end).
    pub profile: Vec<Layer>,
    /// The lowest particle of the central strip, height above the top of the floor's wall
    /// layer in cells, averaged over the snapshots (negative: the water sank into the layer).
    pub lowest: f64,
    /// What the run cost.
    pub cost: RunCost,
}

/// One one-cell layer of the settled column, its stress averaged over the snapshots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layer {
    /// Height of the layer's bottom above the top of the floor's wall layer (cells); the
    /// lowest layer is below it when the water sank into the wall layer.
    pub height: f64,
    /// Measured mean `sigma_yy` of its particles (Pa).
    pub stress: f64,
    /// The weight of the strip's water above them per unit width, negated (Pa).
    pub reference: f64,
}

/// Settles a 0.4 m water column filling a 1 m tank with slip walls at settings `num` and
/// measures its vertical stress against the weight above, layer by layer.
pub fn hydrostatic_run(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<HydrostaticMeasure, ValidateError> {
    let dx = num.dx;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.walls.kind = WallKind::Slip;
    num.configure(&mut cfg);
    let g = 9.8;
    cfg.gravity = [0.0, -g];
    let wall = cfg.walls.thickness as Real * dx;
    let (h0, width) = (0.4, 1.0 - 2.0 * wall);
    let shape = Shape::Box {
        min: Vector2::new(wall, wall),
        max: Vector2::new(wall + width, wall + h0),
    };
    let (x, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
    let spacing = dx as f64 / f64::from(num.ppc).sqrt();
    let rho = 1000.0;
    let fluid = Fluid::new(2e5, 7.0, rho).map_err(|e| ValidateError::Setup(e.to_string()))?;
    let v = vec![Vector2::zeros(); x.len()];
    let body: AnyBody<2> = Box::new(Body::new("water", fluid, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let seen = sim.heap_bytes();
    sim.advance_to(2.0)?;
    // Average the stress over 0.5 s more, in layers of one cell.
    let layers = (1.0 / dx).ceil() as usize + 1;
    let mut sum = vec![0.0f64; layers];
    let mut count = vec![0.0f64; layers];
    let mut refs = vec![0.0f64; layers];
    let mut samples = 0;
    let mut lowest = 0.0;
    // Layers from one cell below the floor's top, where settled water sinks to.
    let below = 1.0;
    while sim.time() < 2.5 {
        let t = sim.time() + 0.02;
        sim.advance_to(t)?;
        let b = &sim.bodies()[0];
        let m = b.particle_mass() as f64;
        // A central strip, half the column wide, away from the walls' menisci.
        let (lo, hi) = b
            .positions()
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                (lo.min(p.x as f64), hi.max(p.x as f64))
            });
        let (centre, half) = (0.5 * (lo + hi), 0.25 * (hi - lo + spacing));
        let mut ys: Vec<(f64, f64)> = (0..b.len())
            .filter(|&i| (b.positions()[i].x as f64 - centre).abs() < half)
            .map(|i| (b.positions()[i].y as f64, b.cauchy(i)[(1, 1)] as f64))
            .collect();
        ys.sort_by(|a, b| b.0.total_cmp(&a.0));
        lowest += ys
            .last()
            .map_or(f64::NAN, |l| (l.0 - wall as f64) / dx as f64);
        // Reference: weight of the strip's material above each particle per unit width.
        let w = 2.0 * half;
        for (above, (y, s)) in ys.iter().enumerate() {
            let l = ((y - wall as f64) / dx as f64 + below).floor();
            if l < 0.0 || l as usize >= layers {
                continue;
            }
            let l = l as usize;
            sum[l] += s;
            refs[l] += -(above as f64 + 0.5) * m * g as f64 / w;
            count[l] += 1.0;
        }
        samples += 1;
    }
    // Compare interior layers: skip the 3 cells at the floor and the 3 at the free surface.
    let top = count.iter().rposition(|&c| c > 0.0).unwrap_or(0);
    let first = below as usize;
    let profile = (0..=top)
        .filter(|&l| count[l] > 0.0)
        .map(|l| Layer {
            height: l as f64 - below,
            stress: sum[l] / count[l],
            reference: refs[l] / count[l],
        })
        .collect();
    let mut worst: f64 = 0.0;
    let mut deepest = (f64::NAN, f64::NAN);
    let mut compared = 0;
    let pmax = rho as f64 * g as f64 * h0 as f64;
    for l in first + 3..top.saturating_sub(3) {
        if count[l] == 0.0 {
            continue;
        }
        let (s, r) = (sum[l] / count[l], refs[l] / count[l]);
        worst = worst.max((s - r).abs() / pmax);
        compared += 1;
        if l == first + 3 {
            deepest = (s, r);
        }
    }
    Ok(HydrostaticMeasure {
        // A column of fewer than 7 cells has no interior layer to compare.
        error: if compared > 0 { worst } else { f64::NAN },
        deepest,
        snapshots: samples,
        foot_pressure: pmax,
        profile,
        lowest: lowest / samples.max(1) as f64,
        cost: RunCost::of(&sim, seen),
    })
}
