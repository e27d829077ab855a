//! Domain walls: one kind for every face (`domain.walls`) with per-face overrides
//! (`[domain.wall_kinds]`), and clear errors for a bad face.

use firn_scene::{Scene, SceneError};
use firn_sim::WallKind;
use std::path::Path;
use std::sync::Arc;

const SCENE: &str = r#"dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [0.5, 0.5, 0.5]
dx = 0.0625
walls = "sticky"
[domain.wall_kinds]
x_min = "slip"
z_max = "separate"
y_max = "clamped"
[sim]
frames = 1
"#;

fn pool() -> Arc<rayon::ThreadPool> {
    Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("a thread pool"),
    )
}

const PATH: &str = "scenes/walls.toml";

fn walls_3d(src: &str) -> Result<firn_sim::Walls, SceneError> {
    let path = Path::new(PATH);
    Ok(Scene::parse(src, path)?
        .build::<3>(src, path, pool())?
        .sim
        .config()
        .walls)
}

fn walls_2d(src: &str) -> Result<firn_sim::Walls, SceneError> {
    let path = Path::new(PATH);
    Ok(Scene::parse(src, path)?
        .build::<2>(src, path, pool())?
        .sim
        .config()
        .walls)
}

#[test]
fn per_face_kinds_override_the_default_kind() {
    let w = walls_3d(SCENE).expect("the scene builds");
    assert_eq!(w.face(0, false), WallKind::Slip);
    assert_eq!(w.face(0, true), WallKind::Sticky);
    assert_eq!(w.face(1, false), WallKind::Sticky);
    assert_eq!(w.face(1, true), WallKind::Clamped);
    assert_eq!(w.face(2, true), WallKind::Separate);
    assert_eq!(w.face(2, false), WallKind::Sticky);
}

#[test]
fn a_scene_without_the_table_keeps_one_kind() {
    let src = SCENE.replace(
        "[domain.wall_kinds]\nx_min = \"slip\"\nz_max = \"separate\"\ny_max = \"clamped\"\n",
        "",
    );
    let w = walls_3d(&src).expect("the scene builds");
    for axis in 0..3 {
        assert_eq!(w.face(axis, false), WallKind::Sticky);
        assert_eq!(w.face(axis, true), WallKind::Sticky);
    }
}

#[test]
fn an_unknown_kind_names_file_line_column_and_face() {
    let src = SCENE.replace("x_min = \"slip\"", "x_min = \"slippery\"");
    let msg = walls_3d(&src).expect_err("refused").to_string();
    assert!(msg.contains("scenes/walls.toml:8:9"), "{msg}");
    assert!(msg.contains("domain.wall_kinds.x_min"), "{msg}");
    assert!(msg.contains("slippery"), "{msg}");
}

#[test]
fn an_unknown_face_is_refused_at_its_key() {
    let src = SCENE.replace("x_min = \"slip\"", "x_low = \"slip\"");
    let msg = walls_3d(&src).expect_err("refused").to_string();
    assert!(
        msg.contains("scenes/walls.toml") && msg.contains("line 8"),
        "{msg}"
    );
    assert!(msg.contains("x_low"), "{msg}");
}

#[test]
fn a_z_face_in_a_2d_scene_is_refused() {
    let src = SCENE
        .replace("dim = 3", "dim = 2")
        .replace("[0.0, 0.0, 0.0]", "[0.0, 0.0]")
        .replace("[0.5, 0.5, 0.5]", "[0.5, 0.5]");
    let msg = walls_2d(&src).expect_err("refused").to_string();
    assert!(msg.contains("scenes/walls.toml:9:9"), "{msg}");
    assert!(msg.contains("domain.wall_kinds.z_max"), "{msg}");
    assert!(msg.contains("no z faces"), "{msg}");
}
