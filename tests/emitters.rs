//! Continuous emitters: the emitted volume follows the flow rate, and runs with an emitter stay
//! bit-identical across thread counts.

use firn::scene::Scene;
use std::path::Path;

const POUR: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 0.5]
dx = 0.0078125
walls = "sticky"
[sim]
fps = 30
frames = 6
[[body]]
name = "sand"
preset = "sand"
particles_per_cell = 4
[[emitter]]
body = "sand"
min = [0.45, 0.30]
max = [0.55, 0.32]
flow_rate = 0.004
velocity = [0.0, -0.5]
stop = 0.15
"#;

fn run(threads: usize, t: f64) -> firn::sim::Simulation<2> {
    let pool = firn::run::pool(threads);
    let scene = Scene::parse(POUR, Path::new("pour.toml")).unwrap();
    let mut b = scene
        .build::<2>(POUR, Path::new("pour.toml"), pool)
        .unwrap();
    assert_eq!(b.sim.num_particles(), 0, "the body starts empty");
    b.sim.advance_to(t).unwrap();
    b.sim
}

#[test]
fn emitted_volume_follows_the_flow_rate_and_stops_on_time() {
    let sim = run(2, 0.2);
    let body = &sim.bodies()[0];
    let volume = body.len() as f64 * body.particle_volume() as f64;
    // 0.004 m^2/s for 0.15 s = 6e-4 m^2 (to within one particle per step).
    assert!((volume - 6e-4).abs() < 0.02 * 6e-4, "emitted {volume} m^2");
    // The material fell from the source: nothing is left in the source box at 0.2 s.
    assert!(body.positions().iter().all(|p| p.y < 0.30));
}

#[test]
fn emitters_are_deterministic_across_threads() {
    let a = run(1, 0.1);
    let b = run(2, 0.1);
    let bits = |s: &firn::sim::Simulation<2>| -> Vec<u32> {
        s.bodies()[0]
            .positions()
            .iter()
            .flat_map(|p| p.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
}

/// A source shaped like the octahedron of `scenes/meshes/octahedron.obj` (|x|+|y|+|z| <= 1,
/// scaled by 0.2 about (0.5, 0.5, 0.5)).
const MESH_POUR: &str = r#"
dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
dx = 0.03125
[sim]
fps = 100
frames = 1
gravity = [0.0, 0.0, 0.0]
[[body]]
name = "water"
preset = "water"
particles_per_cell = 8
[[emitter]]
body = "water"
flow_rate = 0.02
[emitter.shape]
type = "mesh"
path = "meshes/octahedron.obj"
scale = 0.2
offset = [0.5, 0.5, 0.5]
"#;

#[test]
fn a_mesh_shaped_emitter_pours_only_inside_the_mesh() {
    let path = Path::new("scenes/mesh_pour_test.toml");
    let pool = firn::run::pool(2);
    let scene = Scene::parse(MESH_POUR, path).unwrap();
    let mut b = scene.build::<3>(MESH_POUR, path, pool).unwrap();
    b.sim.advance_to(0.01).unwrap();
    let body = &b.sim.bodies()[0];
    let volume = body.len() as f64 * body.particle_volume() as f64;
    assert!(
        (volume - 2e-4).abs() < 0.02 * 2e-4,
        "emitted {volume} m^3 for 2e-4"
    );
    let c = firn::math::Vector::<3>::new(0.5, 0.5, 0.5);
    let l1 = |p: &firn::math::Vector<3>| (p - c).abs().sum();
    // Inside the octahedron (up to the small pressure-driven motion of one frame), and filling
    // it: some particles near its tips.
    assert!(body.positions().iter().all(|p| l1(p) <= 0.2 + 0.01));
    assert!(body.positions().iter().any(|p| l1(p) > 0.17));
    assert!(body.positions().iter().any(|p| (p - c).norm() < 0.03));
}

#[test]
fn an_emitter_needs_exactly_one_source() {
    let path = Path::new("scenes/mesh_pour_test.toml");
    let both = MESH_POUR.replace(
        "flow_rate = 0.02",
        "flow_rate = 0.02\nmin = [0.4, 0.4, 0.4]\nmax = [0.6, 0.6, 0.6]",
    );
    let pool = firn::run::pool(1);
    let e = Scene::parse(&both, path)
        .unwrap()
        .build::<3>(&both, path, pool.clone())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("emitter[0].shape") && e.contains("not both"),
        "{e}"
    );
    let outside = MESH_POUR.replace("offset = [0.5, 0.5, 0.5]", "offset = [0.9, 0.5, 0.5]");
    let e = Scene::parse(&outside, path)
        .unwrap()
        .build::<3>(&outside, path, pool)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("inside the domain"), "{e}");
}

/// A simulation of an empty sand body fed by one box emitter of `rate` particles per second.
fn emitting(rate: f64) -> Result<firn::sim::Simulation<2>, firn::sim::SimError> {
    use firn::sim::{AnyBody, Body, Emitter, SimConfig, Simulation};
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    cfg.emitters.push(Emitter {
        body: 0,
        min: [0.4, 0.6],
        max: [0.6, 0.7],
        inside: None,
        velocity: [0.0, 0.0],
        rate,
        start: 0.0,
        stop: f64::INFINITY,
        seed: 1,
    });
    let sand = firn::material::Sand::klar_2016();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("sand", sand, vec![], vec![], 1e-5))];
    Simulation::new(cfg, bodies, firn::run::pool(1))
}

#[test]
fn an_absurd_flow_rate_stops_with_a_typed_error_not_a_capacity_overflow() {
    use firn::sim::{MAX_EMITTED_PER_STEP, SimError};
    // Issue 13: flow_rate = 1e30 panicked with `capacity overflow`, 1e9 aborted on a 69 GB
    // allocation. Here 1e30 and 1e12 particles per second (some 1e8 in a step).
    for rate in [1e30, 1e12] {
        let mut sim = emitting(rate).unwrap();
        let dt = sim.stable_dt();
        let err = sim.step(dt).unwrap_err();
        let SimError::EmissionTooLarge {
            emitter,
            body,
            per_step,
            limit,
            ..
        } = &err
        else {
            panic!("expected EmissionTooLarge, got {err}");
        };
        assert_eq!(
            (*emitter, body.as_str(), *limit),
            (0, "sand", MAX_EMITTED_PER_STEP)
        );
        assert!(*per_step > MAX_EMITTED_PER_STEP as f64, "{err}");
        assert!(err.to_string().contains("lower its flow_rate"), "{err}");
        assert_eq!(sim.num_particles(), 0, "nothing was emitted");
        assert_eq!(sim.step(dt).unwrap_err(), err, "the run stays stopped");
    }
    // An ordinary rate still pours.
    let mut sim = emitting(1e5).unwrap();
    let dt = sim.stable_dt();
    sim.step(dt).unwrap();
    assert!(sim.num_particles() > 0);
}

#[test]
fn a_non_finite_or_negative_emitter_rate_is_refused_at_construction() {
    for rate in [f64::NAN, f64::INFINITY, -1.0] {
        let Err(err) = emitting(rate) else {
            panic!("rate {rate} was accepted");
        };
        let text = err.to_string();
        assert!(
            text.contains("emitter rate") && text.contains("emitter 0"),
            "{text}"
        );
    }
}
