//! The divergence guard and the frame loop: failures stop at the step they happen, with body,
//! particle and cause; frames already written stay valid; substeps land on frame times.

use firn::material::Snapshot;
use firn::prelude::*;
use firn::sim::Face;
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    firn::run::pool(2)
}

fn falling_box(cfg: SimConfig<2>) -> Simulation<2> {
    try_falling_box(cfg).unwrap()
}

/// A neo-Hookean jelly box at rest in the unit box under `cfg`.
fn try_falling_box(cfg: SimConfig<2>) -> Result<Simulation<2>, SimError> {
    let shape = Shape::Box {
        min: Vector::<2>::new(0.4, 0.5),
        max: Vector::<2>::new(0.6, 0.7),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::zeros(); x.len()];
    let m = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("jelly", m, x, v, vol))];
    Simulation::new(cfg, bodies, pool())
}

#[test]
fn runaway_speed_stops_the_run_naming_step_body_particle_and_cause() {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.max_speed = Some(0.5);
    let mut sim = falling_box(cfg);
    let err = sim.advance_to(1.0).unwrap_err();
    match &err {
        SimError::Diverged {
            step,
            body,
            particle,
            cause,
            ..
        } => {
            assert!(*step > 0);
            assert_eq!(body, "jelly");
            assert!(*particle < sim.bodies()[0].len());
            assert!(cause.contains("runaway speed"), "{cause}");
        }
        other => panic!("expected divergence, got {other}"),
    }
    // The time stopped at the start of the failing step: 0.5 m/s under g is reached at ~0.05 s.
    assert!(sim.time() > 0.03 && sim.time() < 0.07, "{}", sim.time());
}

#[test]
fn an_unstable_explicit_step_is_caught_as_divergence_not_nan() {
    // Bypass the stable-limit check by stepping directly with 20x the stable dt.
    let cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    let mut sim = falling_box(cfg);
    let dt = 20.0 * sim.stable_dt();
    let mut failure = None;
    for _ in 0..400 {
        if let Err(e) = sim.step(dt) {
            failure = Some(e);
            break;
        }
    }
    let err = failure.expect("a 20x CFL step must diverge");
    let text = err.to_string();
    assert!(
        matches!(err, SimError::Diverged { .. } | SimError::LeftDomain { .. }),
        "{text}"
    );
    assert!(text.contains("jelly"), "{text}");
}

#[test]
fn neo_hookean_inversion_is_reported_as_such() {
    // A uniaxial squeeze v_x = -k (x - c) stepped with k dt = 1.5 drives J = 1 - k dt below zero:
    // the neo-Hookean energy is undefined there and the guard must say so.
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.gravity = [0.0, 0.0];
    let shape = Shape::Box {
        min: Vector::<2>::new(0.3, 0.4),
        max: Vector::<2>::new(0.7, 0.6),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let k = 10.0;
    let v = x
        .iter()
        .map(|p| Vector::<2>::new(-k * (p.x - 0.5), 0.0))
        .collect();
    let m = NeoHookean::new(100.0, 0.3, 1000.0).unwrap();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("soft", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).unwrap();
    let err = sim.step(1.5 / k as f64).unwrap_err();
    match &err {
        SimError::Diverged {
            step, body, cause, ..
        } => {
            assert_eq!(*step, 0);
            assert_eq!(body, "soft");
            assert!(cause.contains("inverted"), "{cause}");
        }
        other => panic!("expected an inversion report, got {other}"),
    }
}

#[test]
fn substeps_land_exactly_on_frame_times() {
    let cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    let mut sim = falling_box(cfg);
    for frame in 1..=3 {
        let t = frame as f64 / 24.0;
        let steps = sim.advance_to(t).unwrap();
        assert!(steps >= 1);
        assert_eq!(sim.time(), t);
    }
}

#[test]
fn a_fixed_dt_is_split_evenly_to_land_on_frames() {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.fixed_dt = Some(1e-3);
    let mut sim = falling_box(cfg);
    let steps = sim.advance_to(1.0 / 24.0).unwrap();
    // 41.67 ms at <= 1 ms per step: 42 equal steps.
    assert_eq!(steps, 42);
    assert_eq!(sim.time(), 1.0 / 24.0);
}

#[test]
fn the_grid_update_touches_owned_blocks_only() {
    use firn::grid::{BlockKey, Ownership};
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.gravity = [0.0, -10.0];
    let mut sim = falling_box(cfg);
    // Own the first half of the Morton curve of the active set; the rest are ghosts.
    let n = sim.bin();
    let keys: Vec<BlockKey> = sim.grid().keys().to_vec();
    let split = keys[n / 2];
    sim.grid_mut().set_ownership(Ownership::MortonRange {
        lo: BlockKey(0),
        hi: split,
    });
    let dt = sim.stable_dt();
    sim.phase_p2g(dt);
    let before: Vec<f32> = sim.grid().data().to_vec();
    sim.phase_grid_update(dt);
    let g = sim.grid();
    let stride = g.stride();
    let (mut owned_changed, mut ghosts_same) = (0, 0);
    for s in 0..g.num_blocks() {
        let same = g.block(s) == &before[s * stride..(s + 1) * stride];
        if g.owned()[s] {
            owned_changed += usize::from(!same);
        } else {
            ghosts_same += usize::from(same);
        }
    }
    let owned = g.owned().iter().filter(|&&o| o).count();
    assert!(owned > 0 && owned < g.num_blocks());
    assert_eq!(
        ghosts_same,
        g.num_blocks() - owned,
        "ghost blocks must keep their P2G sums"
    );
    assert!(owned_changed > 0, "owned blocks with mass get velocities");
}

#[test]
fn a_failed_simulation_refuses_further_steps() {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.max_speed = Some(0.5);
    let mut sim = falling_box(cfg);
    let first = sim.advance_to(1.0).unwrap_err();
    let again = sim.step(1e-4).unwrap_err();
    assert_eq!(first, again);
    // The state stays consistent for inspection: every particle is still finite.
    assert!(
        sim.bodies()[0]
            .positions()
            .iter()
            .all(|p| p.iter().all(|c| c.is_finite()))
    );
}

#[test]
fn the_stiffest_material_present_drives_the_time_step() {
    let cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    let shape = |y: f32| Shape::Box {
        min: Vector::<2>::new(0.3, y),
        max: Vector::<2>::new(0.6, y + 0.1),
    };
    let (xa, va) = sample(&shape(0.2), cfg.dx, 4, Sampling::Lattice, 0);
    let (xb, vb) = sample(&shape(0.5), cfg.dx, 4, Sampling::Lattice, 0);
    let soft = Fluid::new(1e3, 7.0, 1000.0).unwrap();
    let stiff = NeoHookean::new(1e7, 0.3, 1000.0).unwrap();
    let c_stiff = <NeoHookean as Constitutive<2>>::wave_speed(&stiff);
    let za = vec![Vector::<2>::zeros(); xa.len()];
    let zb = vec![Vector::<2>::zeros(); xb.len()];
    let only_soft: Vec<AnyBody<2>> = vec![Box::new(Body::new(
        "water",
        soft,
        xa.clone(),
        za.clone(),
        va,
    ))];
    let both: Vec<AnyBody<2>> = vec![
        Box::new(Body::new("water", soft, xa, za, va)),
        Box::new(Body::new("steel-ish", stiff, xb, zb, vb)),
    ];
    let a = Simulation::new(cfg.clone(), only_soft, pool()).unwrap();
    let b = Simulation::new(cfg.clone(), both, pool()).unwrap();
    assert!(b.stable_dt() < a.stable_dt() / 10.0);
    let expect = cfg.cfl as f64 * cfg.dx as f64 / c_stiff as f64;
    assert!(
        (b.stable_dt() - expect).abs() < 1e-6 * expect,
        "{} vs {expect}",
        b.stable_dt()
    );
}

/// A disc of radius 0.1 m (dx = 1/64, 4 particles per cell) at the centre of the unit box,
/// thrown at `speed` m/s at the x_min wall (separate walls, gravity on), with the guard's
/// floor `floor` (`None`: the default).
fn thrown_disc<M: Snapshot<2>>(model: M, speed: f32, floor: Option<f32>) -> Simulation<2> {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    if let Some(f) = floor {
        cfg.min_volume_ratio = f;
    }
    let shape = Shape::Sphere {
        centre: Vector::<2>::new(0.5, 0.5),
        radius: 0.1,
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Jittered, 0);
    let v = vec![Vector::<2>::new(-speed, 0.0); x.len()];
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("disc", model, x, v, vol))];
    Simulation::new(cfg, bodies, pool()).unwrap()
}

/// The soft jelly of issue 13: fixed-corotated, E = 1e5 Pa, nu = 0.3 (wave speed 11.6 m/s).
fn jelly() -> FixedCorotated {
    FixedCorotated::new(1e5, 0.3, 1000.0).unwrap()
}

/// Runs `sim` for four frames at 24 fps and returns the collapse it must stop with: asserts
/// a `Diverged` error naming the disc, a collapse and a supersonic impact, within frame 1.
fn assert_stops_as_a_supersonic_collapse(mut sim: Simulation<2>) -> String {
    let err = sim.advance_to(4.0 / 24.0).unwrap_err();
    let SimError::Diverged {
        body,
        particle,
        cause,
        ..
    } = &err
    else {
        panic!("expected a collapse, got {err}");
    };
    assert_eq!(body, "disc");
    assert!(*particle < sim.bodies()[0].len());
    assert!(cause.contains("collapsed"), "{cause}");
    assert!(cause.contains("supersonic"), "{cause}");
    assert!(
        sim.time() < 1.0 / 24.0,
        "stopped only at t = {}",
        sim.time()
    );
    err.to_string()
}

#[test]
fn a_supersonic_jelly_disc_stops_as_a_collapse_instead_of_becoming_a_line() {
    // Issue 13: at 50 m/s this disc used to be a line by frame 1 (J down to 1.5e-11) and
    // inverted everywhere by frame 4, and the run exited 0.
    let text = assert_stops_as_a_supersonic_collapse(thrown_disc(jelly(), 50.0, None));
    assert!(text.contains("step "), "{text}");
    assert!(text.contains("11.6 m/s"), "the wave speed: {text}");
    assert!(text.contains("lower the impact speed"), "{text}");
}

#[test]
fn a_supersonic_concrete_disc_stops_as_a_collapse() {
    // The `concrete` preset (wave speed 118 m/s) at 500 m/s.
    let concrete = firn::material::Fracture::new(3e7, 0.2, 2400.0, 3e4, 100.0, 1.0 / 64.0).unwrap();
    assert_stops_as_a_supersonic_collapse(thrown_disc(concrete, 500.0, None));
}

#[test]
fn a_supersonic_sand_disc_stops_as_a_collapse() {
    // Klar 2016 sand (wave speed 14.7 m/s) at 300 m/s.
    let sand = firn::material::Sand::klar_2016();
    assert_stops_as_a_supersonic_collapse(thrown_disc(sand, 300.0, None));
}

#[test]
fn a_zero_volume_floor_lets_a_collapse_go_on_until_inversion() {
    let mut floored = thrown_disc(jelly(), 50.0, None);
    floored.advance_to(4.0 / 24.0).unwrap_err();
    let mut off = thrown_disc(jelly(), 50.0, Some(0.0));
    match off.advance_to(4.0 / 24.0) {
        Ok(_) => {}
        Err(SimError::Diverged { cause, .. }) => {
            assert!(cause.contains("inverted"), "{cause}");
            assert!(off.steps() > floored.steps());
        }
        Err(e) => panic!("expected at most an inversion, got {e}"),
    }
}

#[test]
fn a_slow_collapse_is_not_called_supersonic() {
    // The same disc at 10 m/s, below its wave speed, is crushed to J < 1e-2 all the same (a
    // soft material under a hard impact): the advice is the step and the stiffness.
    let mut sim = thrown_disc(jelly(), 10.0, None);
    let err = sim.advance_to(4.0 / 24.0).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("collapsed") && !text.contains("supersonic"),
        "{text}"
    );
    assert!(text.contains("stiffer material"), "{text}");
}

#[test]
fn the_volume_floor_does_not_trip_on_the_jelly_drop_scene() {
    // scenes/jelly_drop.toml reaches its smallest J (0.17, the ball on the sticky sphere) at
    // t = 0.29 s; run it past that.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jelly_drop.toml");
    let src = std::fs::read_to_string(&path).unwrap();
    let scene = Scene::parse(&src, &path).unwrap();
    let mut built = scene.build::<3>(&src, &path, pool()).unwrap();
    let mut smallest = Real::INFINITY;
    for k in 1..=160 {
        built.sim.advance_to(k as f64 / 480.0).unwrap();
        for b in built.sim.bodies() {
            smallest = (0..b.len())
                .map(|i| b.volume_ratio(i))
                .fold(smallest, Real::min);
        }
    }
    assert!(
        smallest < 0.3,
        "the impact must compress: min J = {smallest}"
    );
}

#[test]
fn a_fixed_dt_equal_to_the_stable_limit_is_allowed_and_one_above_it_shows_the_excess() {
    // Issue 13: "dt = 1.563e-3 s exceeds the stable limit 1.563e-3 s" printed two equal
    // numbers for a dt 0.03% above the limit.
    let cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    let limit = falling_box(cfg.clone()).stable_dt();
    let at = SimConfig {
        fixed_dt: Some(limit),
        ..cfg.clone()
    };
    assert!(try_falling_box(at).is_ok(), "dt = the limit is allowed");
    let above = SimConfig {
        fixed_dt: Some(limit * (1.0 + 3.2e-4)),
        ..cfg
    };
    let text = try_falling_box(above).err().expect("refused").to_string();
    let number = |after: &str| {
        let rest = &text[text.find(after).unwrap() + after.len()..];
        rest[..rest.find(' ').unwrap()].to_string()
    };
    assert_ne!(number("dt = "), number("stable limit "), "{text}");
    assert!(text.contains("by 0.032%"), "{text}");
}

#[test]
fn a_particle_that_jumps_the_wall_layer_in_one_step_is_told_about_the_step() {
    // A block moving down at 1 m/s just above the floor's wall layer, stepped with 100 ms: it
    // jumps the three wall nodes (0.094 m) in one step. There are walls but no colliders.
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 32.0);
    cfg.gravity = [0.0, 0.0];
    cfg.walls.kind = WallKind::Sticky;
    let shape = Shape::Box {
        min: Vector::<2>::new(0.4, 0.12),
        max: Vector::<2>::new(0.6, 0.2),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::new(0.0, -1.0); x.len()];
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("block", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).unwrap();
    let err = sim.step(0.1).unwrap_err();
    let text = err.to_string();
    let SimError::LeftDomain {
        body, face, wall, ..
    } = &err
    else {
        panic!("expected a left-domain report, got {text}");
    };
    assert_eq!(
        (body.as_str(), *face, *wall),
        ("block", Face::YMin, WallKind::Sticky)
    );
    assert!(text.contains("through the y_min wall (sticky)"), "{text}");
    assert!(text.contains("step too long"), "{text}");
    assert!(!text.contains("collider"), "there is none: {text}");
    assert!(!text.contains("enlarge the domain"), "{text}");
}
