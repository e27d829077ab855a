//! Bodies sampled from closed OBJ meshes: the sampled volume matches the mesh, every particle
//! is inside, and a broken path is a clear error.

use firn::scene::Scene;
use std::path::Path;
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    firn::run::pool(2)
}

#[test]
fn the_shipped_octahedron_is_sampled_to_its_volume() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/mesh_drop.toml"
    ));
    let (scene, src) = Scene::load(path).unwrap();
    let built = scene.build::<3>(&src, path, pool()).unwrap();
    let body = &built.sim.bodies()[0];
    // Octahedron of "radius" 0.2 m: volume 4/3 r^3.
    let expect = 4.0 / 3.0 * 0.2f64.powi(3);
    let got = body.len() as f64 * body.particle_volume() as f64;
    assert!((got / expect - 1.0).abs() < 0.03, "{got} vs {expect}");
    for p in body.positions() {
        let r = (p.x - 0.5).abs() + (p.y - 0.6).abs() + (p.z - 0.5).abs();
        assert!(r <= 0.2 + 1e-4, "particle outside the octahedron: {p}");
    }
}

#[test]
fn a_missing_mesh_file_names_the_field_and_path() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/mesh_drop.toml"
    ));
    let src = std::fs::read_to_string(path)
        .unwrap()
        .replace("octahedron.obj", "nope.obj");
    let scene = Scene::parse(&src, path).unwrap();
    let err = scene
        .build::<3>(&src, path, pool())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("body[0].shape.path"), "{err}");
    assert!(err.contains("nope.obj"), "{err}");
}
