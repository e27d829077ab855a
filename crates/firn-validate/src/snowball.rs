//! A 2D snowball thrown down at rough ground: how far the snow spreads and how low it sinks
//! over the impact, parameterised by its numerical settings. No closed form or experiment
//! gives these, so `firn study pareto` measures them against a run at twice its finest
//! resolution, as it does the dam break's surge.

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::Snow;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation, WallKind};
use std::sync::Arc;

/// The ball's radius (m).
pub const SNOWBALL_RADIUS: Real = 0.05;
/// Its speed towards the ground at the start (m/s), about a thrown snowball's.
pub const SNOWBALL_SPEED: Real = 4.0;
/// The gap between the ball and the ground at the start (m): a quarter of the radius, so the
/// ball strikes at the same time (3 ms in) at every resolution.
const GAP: Real = 0.25 * SNOWBALL_RADIUS;
/// The times at which the spread and the height are measured (s): every 10 ms from just after
/// the strike until the snow has stopped spreading fast (the ball's own speed would carry it
/// 0.32 m, six radii, in that time).
pub const SNOWBALL_TIMES: [f64; 8] = [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08];

/// What one snowball measured, at each of [`SNOWBALL_TIMES`].
#[derive(Clone, Debug, PartialEq)]
pub struct SnowballMeasure {
    /// `(t, s)`: the standard deviation of the particles' horizontal positions over the
    /// radius (0.5 for the round ball; it grows as the snow spreads).
    pub spread: Vec<(f64, f64)>,
    /// `(t, h)`: the particles' mean height above the ground over the radius (1 plus the gap's
    /// quarter, 1.25, for the ball at the start; it falls as the snow compacts and flattens).
    pub height: Vec<(f64, f64)>,
    /// What the run cost.
    pub cost: RunCost,
}

/// Throws a disc of Stomakhin et al. 2013's snow, its hardening capped at 5 as in
/// `scenes/snowball.toml`, of radius [`SNOWBALL_RADIUS`] straight down at
/// [`SNOWBALL_SPEED`] onto a sticky floor (rough ground), at settings `num`, and records how it
/// spreads and sinks.
pub fn snowball_run(
    num: &Numerics,
    pool: Arc<rayon::ThreadPool>,
) -> Result<SnowballMeasure, ValidateError> {
    let dx = num.dx;
    let r = SNOWBALL_RADIUS;
    let wall = 3.0 * dx;
    let cells = |extent: Real| (extent / dx).ceil() * dx;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    // Room for the snow to spread four radii to either side, and to splash up a radius.
    cfg.domain_max = [
        cells(2.0 * wall + 10.0 * r),
        cells(wall + GAP + 3.0 * r + 4.0 * dx),
    ];
    cfg.walls.faces[1][0] = Some(WallKind::Sticky);
    num.configure(&mut cfg);
    let mid = 0.5 * cfg.domain_max[0];
    let centre = Vector2::new(mid, wall + GAP + r);
    let shape = Shape::Sphere { centre, radius: r };
    let (x, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
    let v = vec![Vector2::new(0.0, -SNOWBALL_SPEED); x.len()];
    let snow = Snow::stomakhin_2013()
        .with_hardening_range(0.0, 5.0)
        .map_err(|e| ValidateError::Setup(e.to_string()))?;
    let body: AnyBody<2> = Box::new(Body::new("snowball", snow, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let seen = sim.heap_bytes();
    let (mut spread, mut height) = (Vec::new(), Vec::new());
    for t in SNOWBALL_TIMES {
        sim.advance_to(t)?;
        let (s, h) = moments(sim.bodies()[0].positions(), wall);
        spread.push((t, f64::from(s / r)));
        height.push((t, f64::from(h / r)));
    }
    Ok(SnowballMeasure {
        spread,
        height,
        cost: RunCost::of(&sim, seen),
    })
}

/// The standard deviation of the positions' x and their mean height above `floor` (every
/// particle has the same mass), summed in `f64`.
fn moments(x: &[Vector2], floor: Real) -> (Real, Real) {
    let n = x.len().max(1) as f64;
    let mean_x = x.iter().map(|p| f64::from(p.x)).sum::<f64>() / n;
    let var = x
        .iter()
        .map(|p| (f64::from(p.x) - mean_x).powi(2))
        .sum::<f64>()
        / n;
    let h = x.iter().map(|p| f64::from(p.y - floor)).sum::<f64>() / n;
    (var.sqrt() as Real, h as Real)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_round_ball_has_the_spread_and_height_of_a_disc() {
        // A fine lattice of a disc of radius 1 centred 2 above the floor: the standard
        // deviation of x over a uniform disc is r / 2, its mean height its centre's.
        let shape = Shape::Sphere {
            centre: Vector2::new(0.0, 2.0),
            radius: 1.0,
        };
        let (x, _) = sample(&shape, 0.01, 4, Sampling::Lattice, 0);
        let (s, h) = moments(&x, 0.0);
        assert!((s - 0.5).abs() < 1e-3, "spread {s}");
        assert!((h - 2.0).abs() < 1e-3, "height {h}");
    }
}
