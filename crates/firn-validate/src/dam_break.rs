//! The 2D dam break: the surge front of a collapsing water column against Martin and Moyce's
//! 1952 measurements, parameterised by its numerical settings (`firn study pareto` runs it).

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::Fluid;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation, WallKind};
use std::sync::Arc;

/// Martin and Moyce 1952 (Phil. Trans. R. Soc. A 244, 312-324), Fig. 3: the surge front of a
/// water column of width `a` = 2.25 in. and height 2 `a` (`n^2 = 2`), as
/// `(T, Z) = (t sqrt(2 g / a), z / a)`, `z` the front's distance from the back wall; the
/// points up to Z = 7, as digitised in PySPH's dam-break examples.
pub const MARTIN_MOYCE_1952: [(f64, f64); 7] = [
    (0.832, 1.217),
    (1.219, 1.474),
    (1.997, 2.292),
    (2.547, 2.995),
    (3.345, 4.134),
    (4.034, 4.944),
    (4.418, 5.881),
];

/// The column's width `a` (m); its height is `2 a`.
pub(crate) const WIDTH: Real = 0.1;
/// Bulk modulus of the water (Pa): a sound speed of 10 m/s, 5 times the surge's speed, as in
/// `scenes/dam_break_2d.toml`.
const BULK: Real = 1.0e5;

/// What one dam break measured.
#[derive(Clone, Debug, PartialEq)]
pub struct DamBreakMeasure {
    /// `(T, Z)` of the simulated front at each of [`MARTIN_MOYCE_1952`]'s times.
    pub front: Vec<(f64, f64)>,
    /// RMS over those times of `(Z - Z_measured) / Z_measured`.
    pub error: f64,
    /// What the run cost.
    pub cost: RunCost,
}

/// The dam break's tank at settings `num`, the column at rest against its back wall: a water
/// column of width [`WIDTH`] and height `2 WIDTH` on the floor of a tank with slip walls,
/// long enough for the surge to pass Martin and Moyce's last point; also the walls' thickness
/// (m), where the tank's floor and back wall stand.
pub(crate) fn dam_break_tank(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<(Simulation<2>, Real), ValidateError> {
    let dx = num.dx;
    let wall = 3.0 * dx;
    let a = WIDTH;
    let reach = MARTIN_MOYCE_1952[MARTIN_MOYCE_1952.len() - 1].1 as Real * a;
    let cells = |extent: Real| (extent / dx).ceil() * dx;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.domain_max = [
        cells(wall + 1.3 * reach + 4.0 * dx),
        cells(wall + 2.4 * a + 4.0 * dx),
    ];
    cfg.walls.kind = WallKind::Slip;
    num.configure(&mut cfg);
    let shape = Shape::Box {
        min: Vector2::new(wall, wall),
        max: Vector2::new(wall + a, wall + 2.0 * a),
    };
    let (x, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
    let v = vec![Vector2::zeros(); x.len()];
    let water = Fluid::new(BULK, 7.0, 1000.0).map_err(|e| ValidateError::Setup(e.to_string()))?;
    let body: AnyBody<2> = Box::new(Body::new("water", water, x, v, vol));
    Ok((Simulation::new(cfg, vec![body], pool)?, wall))
}

/// Collapses a water column of width 0.1 m and height 0.2 m against the back wall of a tank
/// with slip walls, at settings `num`, and tracks its surge front over Martin and Moyce's
/// times.
pub fn dam_break_run(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<DamBreakMeasure, ValidateError> {
    let (mut sim, wall) = dam_break_tank(num, pool)?;
    let (dx, a) = (num.dx, WIDTH);
    let seen = sim.heap_bytes();
    let time_scale = (2.0 * 9.8 / f64::from(a)).sqrt();
    let spacing = dx / (num.ppc as Real).sqrt();
    let bins = (sim.config().domain_max[0] / spacing) as usize + 2;
    let (mut front, mut sq) = (Vec::new(), 0.0);
    for (t_ref, z_ref) in MARTIN_MOYCE_1952 {
        sim.advance_to(t_ref / time_scale)?;
        let xs = sim.bodies()[0]
            .positions()
            .iter()
            .map(|p| (p.x - wall).max(0.0));
        let z = f64::from(crate::granular::front(xs, spacing, bins) / a);
        sq += ((z - z_ref) / z_ref).powi(2);
        front.push((t_ref, z));
    }
    Ok(DamBreakMeasure {
        error: (sq / front.len() as f64).sqrt(),
        front,
        cost: RunCost::of(&sim, seen),
    })
}
