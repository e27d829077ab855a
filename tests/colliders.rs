//! Colliders: Coulomb friction stops a sliding block at the predicted distance; a moving sticky
//! collider carries material with it, and one driven into a wall pushes it out of the domain
//! with a report that says so.

use firn::prelude::*;
use firn::sim::Face;
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    firn::run::pool(2)
}

/// A stiff block sliding at 1 m/s on a floor plane with friction `mu`; returns its mean x
/// velocity and x displacement after `t` seconds.
fn slide(mu: f32, t: f64) -> (f32, f32) {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    cfg.colliders.push(Collider {
        shape: ColliderShape::Plane {
            point: [0.0, 0.2],
            normal: [0.0, 1.0],
        },
        kind: ContactKind::Separate,
        friction: mu,
        velocity: [0.0, 0.0],
    });
    let shape = Shape::Box {
        min: Vector::<2>::new(0.1, 0.2),
        max: Vector::<2>::new(0.25, 0.3),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::new(1.0, 0.0); x.len()];
    let m = FixedCorotated::new(1e5, 0.3, 1000.0).unwrap();
    let x0 = x.iter().map(|p| p.x).sum::<f32>() / x.len() as f32;
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("block", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).unwrap();
    sim.advance_to(t).unwrap();
    let b = &sim.bodies()[0];
    let n = b.len() as f32;
    let vx = b.velocities().iter().map(|v| v.x).sum::<f32>() / n;
    let xm = b.positions().iter().map(|p| p.x).sum::<f32>() / n;
    (vx, xm - x0)
}

#[test]
fn friction_stops_a_sliding_block_near_the_coulomb_distance() {
    let (v_free, d_free) = slide(0.0, 0.4);
    assert!(v_free > 0.9, "frictionless block slowed to {v_free}");
    assert!(d_free > 0.36, "frictionless block moved only {d_free}");
    // mu = 0.5: stops after v / (mu g) = 0.20 s, at v^2 / (2 mu g) = 0.102 m.
    let (v_rough, d_rough) = slide(0.5, 0.4);
    assert!(
        v_rough.abs() < 0.05,
        "rough block still moving at {v_rough}"
    );
    assert!(
        (d_rough - 0.102).abs() < 0.03,
        "rough block slid {d_rough} m, expected ~0.10 m"
    );
}

#[test]
fn a_moving_sticky_collider_carries_material_along() {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    cfg.gravity = [0.0, 0.0];
    // A sticky plate moving up at 0.5 m/s under a jelly block.
    cfg.colliders.push(Collider {
        shape: ColliderShape::Box {
            min: [0.2, 0.1],
            max: [0.8, 0.2],
        },
        kind: ContactKind::Sticky,
        friction: 0.0,
        velocity: [0.0, 0.5],
    });
    let shape = Shape::Box {
        min: Vector::<2>::new(0.3, 0.2),
        max: Vector::<2>::new(0.7, 0.35),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::zeros(); x.len()];
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("jelly", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).unwrap();
    sim.advance_to(0.4).unwrap();
    let b = &sim.bodies()[0];
    let vy = b.velocities().iter().map(|v| v.y).sum::<f32>() / b.len() as f32;
    let lowest = b.positions().iter().map(|p| p.y).fold(f32::MAX, f32::min);
    assert!(
        (vy - 0.5).abs() < 0.1,
        "body moves at {vy} m/s, the plate at 0.5"
    );
    // The plate's top is now at 0.2 + 0.5 * 0.4 = 0.4 m; nothing is left below it.
    assert!(lowest > 0.37, "lowest particle at {lowest}");
}

#[test]
fn a_collider_driven_through_a_sticky_wall_is_named_as_the_cause_of_leaving_the_domain() {
    // Issue 13: a particle pushed through sticky walls by a collider was told to "enlarge the
    // domain or add walls/colliders". A sticky box holding a jelly block moves down at 1 m/s
    // into the floor's wall layer, where it overrides the wall.
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.gravity = [0.0, 0.0];
    cfg.walls.kind = WallKind::Sticky;
    cfg.colliders.push(Collider {
        shape: ColliderShape::Box {
            min: [0.3, 0.15],
            max: [0.7, 0.35],
        },
        kind: ContactKind::Sticky,
        friction: 0.0,
        velocity: [0.0, -1.0],
    });
    let shape = Shape::Box {
        min: Vector::<2>::new(0.4, 0.2),
        max: Vector::<2>::new(0.6, 0.3),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::new(0.0, -1.0); x.len()];
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("jelly", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).unwrap();
    let err = sim.advance_to(0.4).unwrap_err();
    let text = err.to_string();
    let SimError::LeftDomain { face, wall, .. } = &err else {
        panic!("expected a left-domain report, got {text}");
    };
    assert_eq!((*face, *wall), (Face::YMin, WallKind::Sticky), "{text}");
    assert!(text.contains("collider"), "{text}");
    assert!(!text.contains("enlarge the domain"), "{text}");
}
