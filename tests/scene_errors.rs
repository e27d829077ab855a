//! Bad scene input gives a clear error naming file, line and field, never a panic.

use firn::scene::{Scene, SceneError};
use std::path::Path;

const GOOD: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.03125
[sim]
frames = 2
[[body]]
name = "jelly"
[body.material]
model = "neo-hookean"
youngs_modulus = 1e4
poisson_ratio = 0.3
density = 1000.0
[body.shape]
type = "box"
min = [0.3, 0.3]
max = [0.6, 0.6]
"#;

fn build(src: &str) -> Result<(), SceneError> {
    let path = Path::new("scenes/test.toml");
    let scene = Scene::parse(src, path)?;
    let pool = firn::run::pool(1);
    scene.build::<2>(src, path, pool).map(|_| ())
}

fn message(src: &str) -> String {
    build(src)
        .expect_err("the scene must be refused")
        .to_string()
}

#[test]
fn the_good_scene_builds() {
    build(GOOD).unwrap();
}

#[test]
fn a_typo_in_a_field_name_is_refused_with_its_line() {
    let msg = message(&GOOD.replace("frames = 2", "frmaes = 2"));
    assert!(msg.contains("scenes/test.toml"), "{msg}");
    assert!(msg.contains("frmaes"), "{msg}");
    assert!(msg.contains("line 8"), "{msg}");
}

#[test]
fn a_negative_density_names_file_line_and_field() {
    let msg = message(&GOOD.replace("density = 1000.0", "density = -5.0"));
    assert!(msg.contains("scenes/test.toml:11:"), "{msg}");
    assert!(msg.contains("body[0].material.density"), "{msg}");
    assert!(msg.contains("-5"), "{msg}");
}

#[test]
fn a_wrong_vector_length_is_refused() {
    let msg = message(&GOOD.replace("max = [1.0, 1.0]", "max = [1.0, 1.0, 1.0]"));
    assert!(msg.contains("scenes/test.toml:5:"), "{msg}");
    assert!(msg.contains("domain.max"), "{msg}");
}

#[test]
fn an_unknown_model_lists_the_known_ones() {
    let msg = message(&GOOD.replace("neo-hookean", "neo-hooken"));
    assert!(msg.contains("neo-hooken"), "{msg}");
    assert!(msg.contains("fixed-corotated"), "{msg}");
}

#[test]
fn a_dt_above_the_stable_limit_is_refused_with_the_limit() {
    let msg = message(&GOOD.replace("frames = 2", "frames = 2\ndt = 0.01"));
    assert!(msg.contains("exceeds the stable limit"), "{msg}");
    assert!(msg.contains("dt = 1.000e-2"), "{msg}");
}

#[test]
fn a_body_outside_the_domain_is_refused() {
    let msg = message(&GOOD.replace("max = [0.6, 0.6]", "max = [0.6, 1.6]"));
    assert!(msg.contains("body[0].shape"), "{msg}");
    assert!(msg.contains("inside the domain"), "{msg}");
}

#[test]
fn a_bad_choice_names_the_options() {
    let msg = message(&GOOD.replace("frames = 2", "frames = 2\ntransfer = \"apcc\""));
    assert!(msg.contains("sim.transfer"), "{msg}");
    assert!(msg.contains("apic"), "{msg}");
}

#[test]
fn an_invalid_poisson_ratio_is_refused() {
    let msg = message(&GOOD.replace("poisson_ratio = 0.3", "poisson_ratio = 0.5"));
    assert!(msg.contains("poisson_ratio"), "{msg}");
}

#[test]
fn dim_must_be_two_or_three() {
    let src = GOOD.replace("dim = 2", "dim = 4");
    let scene = Scene::parse(&src, Path::new("s.toml")).unwrap();
    let msg = scene
        .dimension(&src, Path::new("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("s.toml:2:"), "{msg}");
}

#[test]
fn shipped_scenes_parse_and_build() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let (mut scene, src) = Scene::load(&path).unwrap();
            // Planned against a budget no machine refuses; built when it fits in 2 GiB (the
            // 1e8-particle dam break is planned only: its build needs 18 GiB).
            firn::run::override_scene(&mut scene, None, Some(1e15)).unwrap();
            let pool = firn::run::pool(1);
            let fits = |bytes: f64| bytes <= 2.0 * (1u64 << 30) as f64;
            match scene.dimension(&src, &path).unwrap() {
                2 => {
                    if fits(scene.plan::<2>(&src, &path).unwrap().total_bytes) {
                        drop(scene.build::<2>(&src, &path, pool).unwrap());
                    }
                }
                _ => {
                    if fits(scene.plan::<3>(&src, &path).unwrap().total_bytes) {
                        drop(scene.build::<3>(&src, &path, pool).unwrap());
                    }
                }
            }
        }
    }
    let src = firn::scene::DEFAULT_SCENE;
    let scene = Scene::parse(src, Path::new("default")).unwrap();
    let pool = firn::run::pool(1);
    drop(scene.build::<3>(src, Path::new("default"), pool).unwrap());
}

#[test]
fn a_particle_count_that_is_not_a_square_is_refused_for_lattices() {
    let msg = message(&GOOD.replace(
        "name = \"jelly\"",
        "name = \"jelly\"\nparticles_per_cell = 3",
    ));
    assert!(msg.contains("body[0].particles_per_cell"), "{msg}");
    assert!(msg.contains("random"), "{msg}");
    // Random sampling takes any count.
    build(&GOOD.replace(
        "name = \"jelly\"",
        "name = \"jelly\"\nparticles_per_cell = 3\nsampling = \"random\"",
    ))
    .unwrap();
}

#[test]
fn a_zero_preview_size_is_refused_at_load() {
    let msg = message(&format!("{GOOD}\n[output]\npreview_size = [0, 480]\n"));
    assert!(msg.contains("output.preview_size"), "{msg}");
    assert!(msg.contains("test.toml:22:"), "{msg}");
}

#[test]
fn a_domain_that_is_not_whole_cells_is_refused() {
    let msg = message(&GOOD.replace("max = [1.0, 1.0]", "max = [1.01, 1.0]"));
    assert!(msg.contains("domain.max"), "{msg}");
    assert!(msg.contains("whole number"), "{msg}");
}

#[test]
fn walls_thinner_than_the_stencil_are_refused() {
    let msg = message(&GOOD.replace("dx = 0.03125", "dx = 0.03125\nwall_thickness = 1"));
    assert!(msg.contains("domain.wall_thickness"), "{msg}");
}

#[test]
fn values_that_vanish_in_single_precision_are_refused() {
    let msg = message(&GOOD.replace("frames = 2", "frames = 2\nfps = 1e-46"));
    assert!(msg.contains("sim.fps"), "{msg}");
    assert!(msg.contains("single precision"), "{msg}");
}

const PRESET: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.03125
[[body]]
preset = "PRESET"
[body.shape]
type = "box"
min = [0.3, 0.3]
max = [0.6, 0.6]
"#;

#[test]
fn every_preset_builds_and_an_unknown_one_lists_the_names() {
    for name in firn::scene::PRESETS {
        build(&PRESET.replace("PRESET", name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let msg = message(&PRESET.replace("PRESET", "jello"));
    assert!(msg.contains("body[0].preset"), "{msg}");
    assert!(msg.contains("jelly"), "{msg}");
}

#[test]
fn a_preset_and_a_material_together_are_refused() {
    let both = GOOD.replace("name = \"jelly\"", "name = \"jelly\"\npreset = \"jelly\"");
    let msg = message(&both);
    assert!(msg.contains("not both"), "{msg}");
    let neither = PRESET.replace("preset = \"PRESET\"\n", "");
    assert!(message(&neither).contains("missing"));
}

#[test]
fn bad_output_settings_name_the_field_and_value() {
    let with = |extra: &str| format!("{GOOD}\n[output]\n{extra}\n");
    let msg = message(&with("vdb_extras = [\"damage\"]"));
    assert!(
        msg.contains("output.vdb_extras") && msg.contains("damage") && msg.contains("known: J"),
        "{msg}"
    );
    let msg = message(&with("voxel_size = -0.01"));
    assert!(
        msg.contains("output.voxel_size") && msg.contains("-0.01"),
        "{msg}"
    );
    let msg = message(&with("voxel_size = 1e-9"));
    assert!(msg.contains("voxels over the domain"), "{msg}");
    let msg = message(&with("checkpoint_every = -1"));
    assert!(msg.contains("output.checkpoint_every"), "{msg}");
    let msg = message(&with("vbd = false"));
    assert!(msg.contains("vbd"), "{msg}");
    build(&with(
        "vdb_extras = [\"J\"]\nvoxel_size = 0.01\ncheckpoint_every = 0",
    ))
    .unwrap();
}

#[test]
fn bad_profiles_and_ply_fields_name_file_field_value_and_the_known_ones() {
    let with = |extra: &str| format!("{GOOD}\n[output]\n{extra}\n");
    let msg = message(&with("profile = \"maya\""));
    assert!(msg.contains("scenes/test.toml:22:"), "{msg}");
    assert!(
        msg.contains("output.profile") && msg.contains("\"maya\"") && msg.contains("firn, houdini"),
        "{msg}"
    );
    let msg = message(&with("ply_fields = [\"stress\", \"nope\"]"));
    assert!(msg.contains("scenes/test.toml:22:"), "{msg}");
    assert!(
        msg.contains("output.ply_fields")
            && msg.contains("\"nope\"")
            && msg.contains("known: stress, strain, pressure, von_mises_stress, speed"),
        "{msg}"
    );
    let msg = message(&with("ply_fields = [\"speed\", \"speed\"]"));
    assert!(msg.contains("listed twice"), "{msg}");
    let msg = message(&with("vtk = \"yes\""));
    assert!(msg.contains("vtk"), "{msg}");
    build(&with(
        "profile = \"houdini\"\nvtk = true\nply_fields = [\"stress\", \"strain\", \"pressure\", \"von_mises_stress\", \"speed\"]",
    ))
    .unwrap();
}

#[test]
fn a_preview_colour_that_is_no_field_of_the_scene_is_refused_with_the_known_ones() {
    let with = |v: &str| format!("{GOOD}\n[output]\npreview_colour = \"{v}\"\n");
    // The good scene's jelly carries no damage.
    for bad in ["damage", "velocity"] {
        let msg = message(&with(bad));
        assert!(
            msg.contains("scenes/test.toml")
                && msg.contains("output.preview_colour")
                && msg.contains(&format!("\"{bad}\""))
                && msg.contains("known: body, speed, J"),
            "{msg}"
        );
    }
    for good in ["body", "speed", "J"] {
        build(&with(good)).unwrap();
    }
}

#[test]
fn bad_snow_hardness_settings_name_the_field_and_value() {
    let snow = |extra: &str| {
        GOOD.replace(
            "model = \"neo-hookean\"\nyoungs_modulus = 1e4\npoisson_ratio = 0.3\ndensity = 1000.0",
            &format!("model = \"snow\"\n{extra}"),
        )
    };
    build(&snow("hardness_variation = 0.5\nhardness_length = 0.05")).unwrap();
    build(&snow("hardening_range = [0.1, 5.0]")).unwrap();
    let cases = [
        (
            "hardness_variation = -0.3\nhardness_length = 0.05",
            "body[0].material.hardness_variation",
            "-0.3",
        ),
        (
            "hardness_variation = 2.5\nhardness_length = 0.05",
            "body[0].material.hardness_variation",
            "2.5",
        ),
        (
            "hardness_variation = 0.5",
            "body[0].material.hardness_length",
            "missing",
        ),
        (
            "hardness_variation = 0.5\nhardness_length = 0.0",
            "body[0].material.hardness_length",
            "= 0",
        ),
        (
            "hardening_range = [2.0, 5.0]",
            "body[0].material.hardening_range",
            "2",
        ),
        (
            "hardening_range = [0.1, 0.5]",
            "body[0].material.hardening_range",
            "0.5",
        ),
    ];
    for (extra, field, value) in cases {
        let msg = message(&snow(extra));
        assert!(msg.contains("scenes/test.toml:"), "{extra}: {msg}");
        assert!(msg.contains(field), "{extra}: {msg}");
        assert!(msg.contains(value), "{extra}: {msg}");
    }
}

#[test]
fn a_volume_ratio_floor_outside_zero_to_one_is_refused_naming_the_field() {
    for bad in ["1.0", "-0.1", "nan"] {
        let msg = message(&GOOD.replace(
            "frames = 2",
            &format!("frames = 2\nmin_volume_ratio = {bad}"),
        ));
        assert!(msg.contains("sim.min_volume_ratio"), "{bad}: {msg}");
        assert!(msg.contains("[0, 1)"), "{bad}: {msg}");
    }
    for good in ["0.0", "0.05"] {
        build(&GOOD.replace(
            "frames = 2",
            &format!("frames = 2\nmin_volume_ratio = {good}"),
        ))
        .unwrap();
    }
}

/// A clamped collider that cannot have mirror nodes (tilted, off the nodes, moving, not a
/// plane) is refused naming the collider and why; one on a node or half way builds.
#[test]
fn a_clamped_collider_without_mirror_nodes_is_refused_naming_it() {
    let with = |shape: &str, extra: &str| {
        format!("{GOOD}[[collider]]\ncontact = \"clamped\"\n{extra}[collider.shape]\n{shape}\n")
    };
    let plane =
        |point: &str, normal: &str| format!("type = \"plane\"\npoint = {point}\nnormal = {normal}");
    for (shape, extra, why) in [
        (plane("[0.0, 0.1]", "[1.0, 1.0]"), "", "grid axis"),
        (plane("[0.0, 0.1]", "[0.0, 1.0]"), "", "half way"),
        (
            plane("[0.0, 0.125]", "[0.0, 1.0]"),
            "velocity = [1.0, 0.0]\n",
            "at rest",
        ),
        (
            "type = \"sphere\"\ncentre = [0.5, 0.1]\nradius = 0.05".to_string(),
            "",
            "must be a plane",
        ),
    ] {
        let msg = message(&with(&shape, extra));
        assert!(msg.contains("scenes/test.toml"), "{msg}");
        assert!(
            msg.contains("collider 1") || msg.contains("collider 0"),
            "{msg}"
        );
        assert!(msg.contains(why), "{why}: {msg}");
    }
    // On a node (0.125 = 4 dx) and half way (0.140625 = 4.5 dx).
    for y in ["0.125", "0.140625"] {
        build(&with(&plane(&format!("[0.0, {y}]"), "[0.0, 1.0]"), "")).unwrap();
    }
}

#[test]
fn clamped_planes_along_one_axis_within_4_cells_are_refused_naming_both() {
    let clamp = |y: &str, ny: &str| {
        format!(
            "[[collider]]\ncontact = \"clamped\"\n[collider.shape]\ntype = \"plane\"\n\
             point = [0.0, {y}]\nnormal = [0.0, {ny}]\n"
        )
    };
    // Facing each other 4 cells apart (0.125 = 4 dx and 0.25 = 8 dx), then 4.5 cells apart.
    let msg = message(&format!(
        "{GOOD}{}{}",
        clamp("0.125", "1.0"),
        clamp("0.25", "-1.0")
    ));
    assert!(msg.contains("collider 1 and collider 0"), "{msg}");
    assert!(msg.contains("more than 4 cells apart"), "{msg}");
    assert!(msg.contains("these lie 4 cells apart"), "{msg}");
    build(&format!(
        "{GOOD}{}{}",
        clamp("0.125", "1.0"),
        clamp("0.265625", "-1.0")
    ))
    .unwrap();
    // A clamped domain face is a plane on its wall layer's innermost node (node 2, y = 0.0625).
    let faces = GOOD.replace("dx = 0.03125\n", "dx = 0.03125\nwalls = \"clamped\"\n");
    let msg = message(&format!("{faces}{}", clamp("0.125", "1.0")));
    assert!(
        msg.contains("collider 0 and the domain face y_min"),
        "{msg}"
    );
    assert!(msg.contains("these lie 2 cells apart"), "{msg}");
    build(&faces).unwrap();
}
