//! Using firn as a library: build a 2D scene in code, step it, and read the particles back.
//!
//! Run with `cargo run --release --example library`.

use firn::prelude::*;
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Parallelism is explicit: the caller owns the thread pool.
    let pool = Arc::new(ThreadPoolBuilder::new().num_threads(2).build()?);

    // A unit box, dx = 1/64 m, gravity along -y, MLS-MPM with the quadratic kernel.
    let mut config = SimConfig::<2>::unit_box(1.0 / 64.0);
    config.colliders.push(Collider {
        shape: ColliderShape::Plane {
            point: [0.0, 0.2],
            normal: [0.0, 1.0],
        },
        kind: ContactKind::Separate,
        friction: 0.5,
        velocity: [0.0, 0.0],
    });

    // A jelly disc: sample the shape, then give the body a material and initial velocity.
    let shape = Shape::Sphere {
        centre: Vector::<2>::new(0.5, 0.6),
        radius: 0.12,
    };
    let (positions, particle_volume) = sample(&shape, config.dx, 4, Sampling::Jittered, 7);
    let velocities = vec![Vector::<2>::new(0.5, 0.0); positions.len()];
    let jelly = FixedCorotated::new(2.0e4, 0.3, 1000.0)?;
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new(
        "jelly",
        jelly,
        positions,
        velocities,
        particle_volume,
    ))];

    let mut sim = Simulation::new(config, bodies, pool)?;
    println!(
        "{} particles, stable dt {:.2e} s",
        sim.num_particles(),
        sim.stable_dt()
    );
    for frame in 1..=24 {
        let steps = sim.advance_to(frame as f64 / 24.0)?;
        let body = &sim.bodies()[0];
        let lowest = body
            .positions()
            .iter()
            .map(|p| p.y)
            .fold(f32::MAX, f32::min);
        println!(
            "frame {frame:2}: t = {:.3} s, {steps} steps, lowest particle y = {lowest:.3} m",
            sim.time()
        );
    }
    Ok(())
}
