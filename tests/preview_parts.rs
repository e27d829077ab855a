//! `firn run --parts` on in-process ranks writes the PNG preview of every frame without
//! gathering the particles, byte for byte the one-process file: a 3D scene of several bodies
//! and a collider, the 2D pour (an emitter, a moving collider, ranks that own no particles
//! at first), and previews coloured by a field (speed, and a column of the model).

use std::path::Path;

mod common;
use common::ranks::{POUR_2D, options, run_ranks_with};

/// Water, snow and an elastic ball in 3D around a sphere collider, every body crossing rank
/// boundaries.
const DROP_3D: &str = r#"
dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [0.5, 0.5, 0.5]
dx = 0.03125
walls = "slip"
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.05, 0.0625, 0.1]
max = [0.45, 0.15, 0.4]
[[body]]
name = "snow"
preset = "snow"
velocity = [0.0, -1.0, 0.0]
[body.shape]
type = "sphere"
centre = [0.3, 0.33, 0.26]
radius = 0.07
[[body]]
name = "ball"
velocity = [0.5, -0.5, 0.0]
[body.material]
model = "neo-hookean"
youngs_modulus = 1e4
poisson_ratio = 0.3
density = 400.0
[body.shape]
type = "sphere"
centre = [0.12, 0.3, 0.3]
radius = 0.05
[[collider]]
[collider.shape]
type = "sphere"
centre = [0.3, 0.2, 0.15]
radius = 0.06
"#;

/// The PNG files of a directory, by name.
fn previews(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

/// Run `src` for `frames` frames in one process and with `--parts` on each of `ranks`; every
/// preview must equal the one-process file.
fn same_previews(name: &str, src: &str, frames: u32, ranks: &[usize]) {
    let dir = common::tempdir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, src).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, frames, false)).unwrap();
    let want = previews(&one);
    assert_eq!(want.len(), frames as usize + 1, "{name}: {want:?}");
    for &n in ranks {
        let out = dir.join(format!("parts-{n}"));
        run_ranks_with(
            n,
            firn::run::RunOptions {
                parts: true,
                ..options(&scene, &out, frames, false)
            },
        );
        let got = previews(&out);
        assert_eq!(
            got.iter().map(|g| &g.0).collect::<Vec<_>>(),
            want.iter().map(|w| &w.0).collect::<Vec<_>>(),
            "{name} on {n} ranks"
        );
        for ((file, a), (_, b)) in want.iter().zip(&got) {
            assert!(
                a == b,
                "{name}: {file} on {n} ranks differs from one process"
            );
        }
        // Nothing was gathered: the particles are in parts.
        assert!(
            std::fs::read_dir(&out).unwrap().any(|e| e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains(".part_0001.")),
            "{name} on {n} ranks"
        );
    }
}

#[test]
fn parts_write_the_one_process_preview_in_3d() {
    let src = format!("{DROP_3D}[output]\nvdb = false\npreview_size = [320, 240]\n");
    same_previews("png-parts-3d", &src, 2, &[2, 3, 5]);
}

#[test]
fn parts_write_the_one_process_preview_in_2d() {
    let src = format!("{POUR_2D}[sim]\nfps = 48\n[output]\nvdb = false\n");
    same_previews("png-parts-2d", &src, 3, &[2, 3, 5]);
}

#[test]
fn parts_write_the_one_process_preview_coloured_by_a_field() {
    let speed = format!(
        "{DROP_3D}[output]\nvdb = false\npreview_size = [200, 150]\npreview_colour = \"speed\"\n"
    );
    same_previews("png-parts-speed", &speed, 2, &[2, 3, 5]);
    let j = format!("{POUR_2D}[sim]\nfps = 48\n[output]\nvdb = false\npreview_colour = \"J\"\n");
    same_previews("png-parts-j", &j, 2, &[3]);
}
