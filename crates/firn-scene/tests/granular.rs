//! Granular scene fields and presets: cohesion is validated, and a cohesive bank stands where
//! dry sand slumps (`scenes/soil_cut_2d.toml`, run at half its resolution), and the volume
//! correction keeps a dilated sand layer from settling at a larger volume.

use firn_scene::{Scene, SceneError};
use std::path::Path;
use std::sync::Arc;

const SOIL_CUT: &str = include_str!("../../../scenes/soil_cut_2d.toml");

fn pool() -> Arc<rayon::ThreadPool> {
    Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool"),
    )
}

fn build(src: &str) -> Result<firn_scene::BuiltScene<2>, SceneError> {
    let path = Path::new("scenes/soil_cut_2d.toml");
    Scene::parse(src, path)?.build::<2>(src, path, pool())
}

#[test]
fn a_negative_cohesion_names_file_line_and_field() {
    let src = SOIL_CUT.replacen(
        "preset = \"soil\"\nparticles_per_cell = 4",
        "particles_per_cell = 4\n[body.material]\nmodel = \"sand\"\ncohesion = -10.0",
        1,
    );
    let msg = build(&src).err().expect("refused").to_string();
    assert!(msg.contains("scenes/soil_cut_2d.toml:21:"), "{msg}");
    assert!(msg.contains("body[0].material.cohesion"), "{msg}");
    assert!(msg.contains("-10"), "{msg}");
}

/// Front (largest distance from the bank's wall, m) and height (m) of a body's particles.
fn front_and_height(b: &dyn firn_sim::BodyDyn<2>, wall_x: f32) -> (f32, f32) {
    b.positions().iter().fold((0.0f32, 0.0f32), |(f, h), p| {
        (f.max((p.x - wall_x).abs()), h.max(p.y))
    })
}

#[test]
fn a_cohesive_bank_stands_where_sand_slumps() {
    let src = SOIL_CUT
        .replace("dx = 0.0078125", "dx = 0.015625")
        .replace("wall_thickness = 8", "wall_thickness = 4");
    let mut built = build(&src).expect("the scene builds");
    let sim = &mut built.sim;
    let before = [
        front_and_height(sim.bodies()[0].as_ref(), 0.0),
        front_and_height(sim.bodies()[1].as_ref(), 1.5),
    ];
    sim.advance_to(0.8).expect("the run succeeds");
    let soil = front_and_height(sim.bodies()[0].as_ref(), 0.0);
    let sand = front_and_height(sim.bodies()[1].as_ref(), 1.5);
    let dx = 0.015625;
    // The soil's face and crest move by less than 1.5 cells (elastic sag and ringing, about
    // 1 cm: the bank is released under gravity with no damping) ...
    assert!(
        soil.0 - before[0].0 < 1.5 * dx,
        "soil face {soil:?} from {:?}",
        before[0]
    );
    assert!(
        before[0].1 - soil.1 < 1.5 * dx,
        "soil crest {soil:?} from {:?}",
        before[0]
    );
    // ... while the sand runs out by more than half the bank height and loses height.
    assert!(
        sand.0 - before[1].0 > 0.2,
        "sand front {sand:?} from {:?}",
        before[1]
    );
    assert!(
        before[1].1 - sand.1 > 0.05,
        "sand crest {sand:?} from {:?}",
        before[1]
    );
}

/// A sand layer 0.2 m deep, wall to wall, tossed up by `v_y = 5 (y - floor)` 1/s so that it
/// dilates (every particle is projected to the cone's apex), lands and settles for 1.5 s.
/// Returns the settled layer's height over its initial height.
fn tossed_layer_height_ratio(volume_correction: bool) -> f32 {
    let src = format!(
        r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "slip"
[sim]
transfer = "apic"
[[body]]
particles_per_cell = 4
sampling = "lattice"
[body.material]
model = "sand"
volume_correction = {volume_correction}
[body.shape]
type = "box"
min = [0.046875, 0.046875]
max = [0.953125, 0.246875]
"#
    );
    let mut built = build(&src).expect("the scene builds");
    let sim = &mut built.sim;
    let floor = 0.046875;
    // Height of the layer in its middle half (away from the wall corners).
    let height = |sim: &firn_sim::Simulation<2>| {
        sim.bodies()[0]
            .positions()
            .iter()
            .filter(|p| (p.x - 0.5).abs() < 0.25)
            .map(|p| p.y - floor)
            .fold(0.0f32, f32::max)
    };
    let h0 = height(sim);
    let ys: Vec<f32> = sim.bodies()[0].positions().iter().map(|p| p.y).collect();
    for (v, y) in sim.bodies_mut()[0].velocities_mut().iter_mut().zip(ys) {
        v.y = 5.0 * (y - floor);
    }
    sim.advance_to(1.5).expect("the run succeeds");
    height(sim) / h0
}

#[test]
fn volume_correction_prevents_the_volume_gain_of_a_dilated_layer() {
    let plain = tossed_layer_height_ratio(false);
    let corrected = tossed_layer_height_ratio(true);
    // Plain Drucker-Prager sand keeps much of the volume it gained while flying apart (measured
    // 1.26); the corrected sand settles back to its initial depth, less its elastic settlement
    // under its own weight (rho g h / (lambda + 2 mu) = 0.9% at the floor).
    assert!(plain > 1.15, "plain sand settles at {plain} of its depth");
    assert!(
        (corrected - 1.0).abs() < 0.03,
        "corrected sand settles at {corrected}"
    );
}

#[test]
fn inertial_friction_fields_are_validated() {
    let with = |table: &str| {
        SOIL_CUT.replacen(
            "preset = \"soil\"\nparticles_per_cell = 4",
            &format!("particles_per_cell = 4\n[body.material]\nmodel = \"sand\"\n{table}"),
            1,
        )
    };
    let ok = with("[body.material.inertial]\ngrain_diameter = 5e-4");
    build(&ok).expect("a sand body with mu(I) builds");
    let msg = build(&with("[body.material.inertial]\ngrain_diameter = -5e-4"))
        .err()
        .expect("refused")
        .to_string();
    assert!(msg.contains("scenes/soil_cut_2d.toml:"), "{msg}");
    assert!(
        msg.contains("body[0].material.inertial.grain_diameter"),
        "{msg}"
    );
    assert!(msg.contains("-0.0005"), "{msg}");
    let msg = build(&with("[body.material.inertial]\ngrain_size = 5e-4"))
        .err()
        .expect("refused")
        .to_string();
    assert!(msg.contains("grain_size"), "{msg}");
}

#[test]
fn the_cone_choice_is_validated() {
    let with = |cone: &str| {
        SOIL_CUT.replacen(
            "preset = \"soil\"\nparticles_per_cell = 4",
            &format!("particles_per_cell = 4\n[body.material]\nmodel = \"sand\"\ncone = {cone}"),
            1,
        )
    };
    build(&with("\"plane-strain\"")).expect("the plane-strain cone builds");
    build(&with("\"compression\"")).expect("Klar's cone builds");
    let msg = build(&with("\"triaxial\""))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        msg.contains("triaxial") && msg.contains("plane-strain"),
        "{msg}"
    );
}
