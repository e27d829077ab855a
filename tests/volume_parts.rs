//! `firn run --parts` on in-process ranks writes the VDB volume of every frame without
//! gathering the particles, byte for byte the one-process file: 3D and 2D scenes with density,
//! velocity, the level set and extra grids, bodies whose edges sit on VDB leaf faces, the
//! Houdini profile's naming, and rank counts where a rank owns no leaf.

use std::path::Path;

mod common;
use common::ranks::{POUR_2D, options, run_ranks_with};

/// Water and snow in 3D; the water box's faces lie on leaf faces of the 1/64 m voxels
/// (multiples of 8 voxels = 0.125 m), so particles sit next to leaf (and rank) boundaries.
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
min = [0.125, 0.0625, 0.125]
max = [0.375, 0.1875, 0.375]
[[body]]
name = "snow"
preset = "snow"
velocity = [0.0, -1.0, 0.0]
[body.shape]
type = "sphere"
centre = [0.25, 0.33, 0.26]
radius = 0.07
[output]
voxel_size = 0.015625
vdb_extras = ["J", "jp"]
preview = false
"#;

/// The VDB files of a directory, by name.
fn volumes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "vdb"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    v.sort();
    v
}

/// Run `src` for `frames` frames in one process and with `--parts` on each of `ranks`; every
/// VDB must equal the one-process file.
fn same_volumes(name: &str, src: &str, frames: u32, ranks: &[usize], first: &str) {
    let dir = common::tempdir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, src).unwrap();
    let one = dir.join("one");
    firn::run::run(&options(&scene, &one, frames, false)).unwrap();
    let want = volumes(&one);
    assert_eq!(want.len(), frames as usize + 1, "{name}: {want:?}");
    assert_eq!(want[0].0, first);
    for &n in ranks {
        let out = dir.join(format!("parts-{n}"));
        run_ranks_with(
            n,
            firn::run::RunOptions {
                parts: true,
                ..options(&scene, &out, frames, false)
            },
        );
        let got = volumes(&out);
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
        let part = first
            .replace("volume", "particles")
            .replace(".vdb", ".part_0001.ply");
        assert!(out.join(part).exists(), "{name} on {n} ranks");
    }
}

#[test]
fn parts_write_the_one_process_volume_in_3d() {
    same_volumes("vdb-parts-3d", DROP_3D, 2, &[2, 3], "volume_0000.vdb");
}

#[test]
fn parts_write_the_one_process_volume_in_2d_with_the_houdini_profile() {
    // An emitter, a moving collider, the velocity grid named `vel`, files numbered from 1,
    // and at 5 ranks ranks that own no particles at first.
    let src = format!(
        "{POUR_2D}[sim]\nfps = 48\n[output]\nvdb_extras = [\"J\"]\npreview = false\n\
         profile = \"houdini\"\nvoxel_size = 0.0078125\n"
    );
    same_volumes("vdb-parts-2d", &src, 3, &[2, 3, 5], "volume_0001.vdb");
}
