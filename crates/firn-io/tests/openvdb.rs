//! Checks firn's `.vdb` files against OpenVDB itself (Debian's `pyopenvdb` and `vdb_print`,
//! packages `libopenvdb-tools python3-openvdb`) and against the `vdb-rs` reader.

#[path = "../src/test_util.rs"]
#[allow(dead_code)]
mod test_util;

use std::path::Path;
use std::process::Command;

use firn_io::{
    AnyGrid, GridClass, ParticleVolume, ScalarColumn, Tile, TileSpan, VdbCompression, VdbGrid,
    VdbTransform, VectorType, VolumeSettings, rasterise, write_vdb,
};
use serde_json::Value;
use test_util::scratch;

/// Debian's interpreter: `pyopenvdb` is built for it only.
const PYTHON: &str = "/usr/bin/python3";
const PACKAGES: &str = "libopenvdb-tools python3-openvdb";

/// Reads every grid with `openvdb.readAll` (raises on a malformed file) and prints JSON.
const DUMP: &str = r#"
import json, sys
import pyopenvdb as vdb
grids, _ = vdb.readAll(sys.argv[1])
samples = json.loads(sys.argv[2])
def plain(v):
    return list(v) if isinstance(v, tuple) else v
out = []
for g in grids:
    acc = g.getConstAccessor()
    voxels, tiles = [], []
    for it in g.citerOnValues():
        if it.count == 1:
            voxels.append([list(it.min), plain(it.value)])
        else:
            tiles.append([list(it.min), list(it.max), plain(it.value), it.count])
    bb = g.evalActiveVoxelBoundingBox()
    out.append({
        "name": g.name,
        "type": type(g).__name__,
        "class": g.gridClass,
        "background": plain(g.background),
        "active_voxel_count": g.activeVoxelCount(),
        "bbox": [list(bb[0]), list(bb[1])],
        "voxel_size": list(g.transform.voxelSize()),
        "world_of_2_3_4": list(g.transform.indexToWorld((2, 3, 4))),
        "metadata": {k: str(v) for k, v in g.metadata.items()},
        "samples": [[plain(acc.getValue(tuple(c))), acc.isValueOn(tuple(c))] for c in samples],
        "voxels": voxels,
        "tiles": tiles,
    })
print(json.dumps(out))
"#;

/// Fails with the package names when OpenVDB's tools are missing.
fn require_openvdb() {
    let py = Command::new(PYTHON)
        .args(["-c", "import pyopenvdb"])
        .output();
    assert!(
        matches!(&py, Ok(o) if o.status.success()),
        "{PYTHON} cannot import pyopenvdb ({py:?}); install the Debian packages {PACKAGES}"
    );
    let vp = Command::new("vdb_print").arg("-version").output();
    assert!(
        vp.is_ok(),
        "vdb_print is missing ({vp:?}); install the Debian packages {PACKAGES}"
    );
}

/// Runs the dump script on `path`, sampling the given index coordinates of every grid.
fn dump(path: &Path, samples: &[[i32; 3]]) -> Vec<Value> {
    let out = Command::new(PYTHON)
        .args(["-c", DUMP])
        .arg(path)
        .arg(serde_json::to_string(samples).unwrap())
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "pyopenvdb rejected {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("json from pyopenvdb");
    v.as_array().unwrap().clone()
}

/// `vdb_print -l` must list the file without any `ERROR` (it exits 0 even on broken files).
fn vdb_print_clean(path: &Path) -> String {
    let out = Command::new("vdb_print")
        .arg("-l")
        .arg(path)
        .output()
        .expect("run vdb_print");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!text.contains("ERROR"), "vdb_print: {text}");
    text
}

fn grid<'a>(grids: &'a [Value], name: &str) -> &'a Value {
    grids
        .iter()
        .find(|g| g["name"] == name)
        .unwrap_or_else(|| panic!("no grid {name} in {grids:?}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn ijk(v: &Value) -> [i32; 3] {
    let a = v.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_i64().unwrap() as i32)
}

/// Active voxels of a float grid as vdb-rs reads them (voxel level only).
fn vdb_rs_voxels(path: &Path, name: &str) -> Vec<([i32; 3], f32)> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut reader = vdb_rs::VdbReader::new(file).expect("vdb-rs opens the file");
    let g = reader
        .read_grid::<f32>(name)
        .expect("vdb-rs reads the grid");
    let mut v: Vec<([i32; 3], f32)> = g
        .iter()
        .filter(|(_, _, level)| *level == vdb_rs::VdbLevel::Voxel)
        .map(|(c, val, _)| ([c.x as i32, c.y as i32, c.z as i32], val))
        .collect();
    v.sort_by_key(|e| e.0);
    v
}

/// firn's own active voxels of a float grid, sorted.
fn firn_voxels(g: &VdbGrid<f32>) -> Vec<([i32; 3], f32)> {
    let mut v = Vec::new();
    for (o, l) in &g.leaves {
        for n in l.active.iter_on() {
            let c = [
                o[0] + (n >> 6) as i32,
                o[1] + (n >> 3 & 7) as i32,
                o[2] + (n & 7) as i32,
            ];
            v.push((c, l.values[n]));
        }
    }
    v.sort_by_key(|e| e.0);
    v
}

const COMPRESSIONS: [VdbCompression; 3] = [
    VdbCompression::None,
    VdbCompression::ActiveMask,
    VdbCompression::Zip,
];

#[test]
fn hand_placed_voxels_and_tiles_read_back_exactly() {
    require_openvdb();
    let dir = scratch("vdb-hand");
    let transform = VdbTransform {
        voxel_size: 0.25,
        origin: [1.0, -2.0, 0.5],
    };
    let voxels: [([i32; 3], f32); 6] = [
        ([0, 0, 0], 1.5),
        ([-1, -1, -1], -2.25),
        ([7, 8, -9], 3.0),
        ([5000, -7000, 123], 42.0),
        ([-4097, 0, 4096], -7.0),
        ([1, 0, 0], 0.125),
    ];
    let mut g = VdbGrid::new("hand", GridClass::Unknown, transform, 0.5f32);
    for (c, v) in voxels {
        g.set_active(c, v);
    }
    // An inactive voxel that is not the background, in the leaf of (0, 0, 0).
    g.leaves.get_mut(&[0, 0, 0]).unwrap().values[2] = -0.75; // voxel (0, 0, 2)
    g.tiles.push(Tile {
        span: TileSpan::Voxels8,
        origin: [64, 0, 0],
        value: 9.0,
        active: true,
    });
    g.tiles.push(Tile {
        span: TileSpan::Voxels128,
        origin: [-256, 128, 0],
        value: -4.0,
        active: false,
    });
    g.tiles.push(Tile {
        span: TileSpan::Voxels4096,
        origin: [8192, 0, 0],
        value: 11.0,
        active: true,
    });
    let mut v = VdbGrid::new("vel", GridClass::Unknown, transform, [0.0f32; 3]);
    v.vector_type = Some(VectorType::ContravariantRelative);
    v.set_active([0, 0, 0], [1.0, -2.0, 3.5]);
    v.set_active([-9, 17, -300], [-0.5, 0.25, 8.0]);
    let samples = [
        [0, 0, 0],
        [-1, -1, -1],
        [5000, -7000, 123],
        [-4097, 0, 4096],
        [0, 0, 2],
        [0, 0, 3],
        [70, 7, 7],
        [-200, 200, 100],
        [9000, 100, 4000],
        [-9, 17, -300],
        [100_000, 0, 0],
    ];
    for comp in COMPRESSIONS {
        let path = dir.path().join(format!("hand_{comp:?}.vdb"));
        write_vdb(&path, &[AnyGrid::Float(&g), AnyGrid::Vec3(&v)], comp).unwrap();
        let text = vdb_print_clean(&path);
        assert!(text.contains("hand") && text.contains("vel"), "{text}");
        let grids = dump(&path, &samples);
        assert_eq!(grids.len(), 2);
        let h = grid(&grids, "hand");
        assert_eq!(h["type"], "FloatGrid");
        assert_eq!(h["class"], "unknown");
        assert_eq!(f(&h["background"]), 0.5);
        assert_eq!(
            h["active_voxel_count"].as_u64().unwrap(),
            6 + 512 + 4096u64.pow(3)
        );
        assert_eq!(ijk(&h["bbox"][0]), [-4097, -7000, -9]);
        assert_eq!(ijk(&h["bbox"][1]), [8192 + 4095, 4095, 4096]);
        assert_eq!(h["voxel_size"].as_array().unwrap().len(), 3);
        assert!(
            h["voxel_size"]
                .as_array()
                .unwrap()
                .iter()
                .all(|x| f(x) == 0.25)
        );
        let w: Vec<f64> = h["world_of_2_3_4"]
            .as_array()
            .unwrap()
            .iter()
            .map(f)
            .collect();
        assert_eq!(w, vec![1.5, -1.25, 1.5]);
        assert_eq!(h["metadata"]["file_voxel_count"], "68719477254");
        assert_eq!(h["metadata"]["creator"], "firn");
        let s = h["samples"].as_array().unwrap();
        let expect: [(f64, bool); 11] = [
            (1.5, true),
            (-2.25, true),
            (42.0, true),
            (-7.0, true),
            (-0.75, false),
            (0.5, false),
            (9.0, true),
            (-4.0, false),
            (11.0, true),
            (0.5, false),
            (0.5, false),
        ];
        for (k, (val, on)) in expect.iter().enumerate() {
            assert_eq!(f(&s[k][0]), *val, "sample {:?} ({comp:?})", samples[k]);
            assert_eq!(s[k][1].as_bool().unwrap(), *on, "sample {:?}", samples[k]);
        }
        // Every active voxel OpenVDB sees is one firn placed, with its exact value.
        let mut seen: Vec<([i32; 3], f64)> = h["voxels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| (ijk(&e[0]), f(&e[1])))
            .collect();
        seen.sort_by_key(|e| e.0);
        let mut want: Vec<([i32; 3], f64)> =
            voxels.iter().map(|&(c, x)| (c, f64::from(x))).collect();
        want.sort_by_key(|e| e.0);
        assert_eq!(seen, want);

        let vel = grid(&grids, "vel");
        assert_eq!(vel["type"], "Vec3SGrid");
        assert_eq!(vel["metadata"]["vector_type"], "contravariant relative");
        assert_eq!(vel["active_voxel_count"], 2);
        let vs = vel["samples"].as_array().unwrap();
        let vec3 = |x: &Value| -> Vec<f64> { x.as_array().unwrap().iter().map(f).collect() };
        assert_eq!(vec3(&vs[0][0]), vec![1.0, -2.0, 3.5]);
        assert_eq!(vec3(&vs[9][0]), vec![-0.5, 0.25, 8.0]);
        assert_eq!(vec3(&vs[1][0]), vec![0.0, 0.0, 0.0]);

        // vdb-rs drops root tiles but reads voxels.
        assert_eq!(vdb_rs_voxels(&path, "hand"), firn_voxels(&g), "{comp:?}");
    }
}

/// A jittered lattice of particles filling a ball of `radius` metres.
fn ball(center: [f32; 3], radius: f32, spacing: f32) -> Vec<[f32; 3]> {
    let n = (radius / spacing).ceil() as i32;
    let mut v = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let h = (i * 73_856_093) ^ (j * 19_349_663) ^ (k * 83_492_791);
                let jit = |s: i32| ((h >> s) & 255) as f32 / 255.0 - 0.5;
                let q = [
                    (i as f32 + 0.3 * jit(0)) * spacing,
                    (j as f32 + 0.3 * jit(8)) * spacing,
                    (k as f32 + 0.3 * jit(16)) * spacing,
                ];
                if q.iter().map(|c| c * c).sum::<f32>() <= radius * radius {
                    v.push([q[0] + center[0], q[1] + center[1], q[2] + center[2]]);
                }
            }
        }
    }
    v
}

#[test]
fn rasterised_particle_ball_matches_in_openvdb() {
    require_openvdb();
    let dir = scratch("vdb-ball");
    let dx = 0.02f32;
    let spacing = 0.01f32;
    let center = [-0.13f32, 0.21, -0.05];
    let pos = ball(center, 0.25, spacing);
    let masses: Vec<f32> = (0..pos.len())
        .map(|i| 1e-3 * (1.0 + (i % 3) as f32))
        .collect();
    let vel: Vec<[f32; 3]> = pos
        .iter()
        .map(|p| {
            [
                0.5 - 2.0 * (p[1] - center[1]),
                2.0 * (p[0] - center[0]),
                -1.0,
            ]
        })
        .collect();
    let damage: Vec<f32> = (0..pos.len()).map(|i| (i % 7) as f32 / 7.0).collect();
    let extras = [ScalarColumn {
        name: "damage",
        values: &damage,
    }];
    let settings = VolumeSettings {
        voxel_size: dx,
        origin: [0.0; 3],
        dimension: 3,
        surface_radius: Some(1.5 * spacing),
        half_band_voxels: 3.0,
    };
    let vols = rasterise(
        &ParticleVolume {
            positions: &pos,
            masses: &masses,
            velocities: &vel,
            extras: &extras,
        },
        &settings,
    )
    .unwrap();
    let total_mass: f64 = masses.iter().map(|&m| f64::from(m)).sum();
    let c_idx = center.map(|c| (c / dx).round() as i32);
    let far = [c_idx[0] + 40, c_idx[1], c_idx[2]];
    let samples = [c_idx, far];
    for comp in [VdbCompression::None, VdbCompression::Zip] {
        let path = dir.path().join(format!("ball_{comp:?}.vdb"));
        write_vdb(&path, &vols.grids(), comp).unwrap();
        vdb_print_clean(&path);
        let grids = dump(&path, &samples);
        assert_eq!(grids.len(), 4);

        // Density: fog volume, mass conserved to f32 rounding.
        let d = grid(&grids, "density");
        assert_eq!(d["class"], "fog volume");
        let sum: f64 = d["voxels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| f(&e[1]))
            .sum();
        let mass = sum * f64::from(dx).powi(3);
        assert!(
            (mass - total_mass).abs() <= 1e-5 * total_mass,
            "{mass} vs {total_mass}"
        );
        assert!(d["tiles"].as_array().unwrap().is_empty());

        // Level set: closed surface, negative background at the centre, positive far away.
        let s = grid(&grids, "surface");
        assert_eq!(s["class"], "level set");
        let bg = f(&s["background"]);
        assert!((bg - 3.0 * f64::from(dx)).abs() < 1e-7);
        let ss = s["samples"].as_array().unwrap();
        assert_eq!(f(&ss[0][0]), -bg, "centre");
        assert!(!ss[0][1].as_bool().unwrap());
        assert_eq!(f(&ss[1][0]), bg, "far outside");
        let bb = [ijk(&s["bbox"][0]), ijk(&s["bbox"][1])];
        let r_vox = (0.25 + 1.5 * spacing) / dx;
        for a in 0..3 {
            let ext = f64::from(bb[1][a] - bb[0][a]) / 2.0;
            assert!(
                (ext - f64::from(r_vox)).abs() < 4.0,
                "axis {a}: half extent {ext} voxels vs ball {r_vox} + band"
            );
        }
        for e in s["voxels"].as_array().unwrap() {
            assert!(f(&e[1]).abs() < bg);
        }

        // Velocity: exactly what firn computed, and mass-weighted averages of the input.
        let v = grid(&grids, "v");
        assert_eq!(v["metadata"]["vector_type"], "contravariant relative");
        let firn_v = &vols.velocity;
        let vv = v["voxels"].as_array().unwrap();
        assert_eq!(vv.len() as u64, firn_v.active_voxel_count());
        for e in vv {
            let c = ijk(&e[0]);
            let leaf = &firn_v.leaves[&c.map(|x| x & !7)];
            let n = (((c[0] & 7) << 6) | ((c[1] & 7) << 3) | (c[2] & 7)) as usize;
            let got: Vec<f64> = e[1].as_array().unwrap().iter().map(f).collect();
            // Stored values are f32; serde_json's f64 parse may be 1 ulp off, f32 is exact.
            for a in 0..3 {
                assert_eq!(got[a] as f32, leaf.values[n][a]);
            }
            // v_z is -1 for every particle, so its mass-weighted average is -1.
            assert!((got[2] + 1.0).abs() < 1e-5, "{got:?}");
        }

        let dmg = grid(&grids, "damage");
        assert_eq!(dmg["class"], "unknown");
        for e in dmg["voxels"].as_array().unwrap() {
            let x = f(&e[1]);
            assert!((0.0..=1.0).contains(&x), "{x}");
        }

        // vdb-rs reads the float grids' voxels identically.
        for g in [
            &vols.density,
            vols.surface.as_ref().unwrap(),
            &vols.extras[0],
        ] {
            assert_eq!(vdb_rs_voxels(&path, &g.name), firn_voxels(g), "{}", g.name);
        }
    }
}

#[test]
fn plane_scene_writes_one_layer() {
    require_openvdb();
    let dir = scratch("vdb-plane");
    let pos: Vec<[f32; 3]> = (0..2000)
        .map(|i| [(i % 50) as f32 * 0.01, (i / 50) as f32 * 0.01, 0.0])
        .collect();
    let masses = vec![0.25f32; pos.len()];
    let vel = vec![[0.0, -1.0, 0.0]; pos.len()];
    let settings = VolumeSettings {
        voxel_size: 0.02,
        dimension: 2,
        surface_radius: Some(0.015),
        ..VolumeSettings::default()
    };
    let vols = rasterise(
        &ParticleVolume {
            positions: &pos,
            masses: &masses,
            velocities: &vel,
            extras: &[],
        },
        &settings,
    )
    .unwrap();
    let path = dir.path().join("plane.vdb");
    write_vdb(&path, &vols.grids(), VdbCompression::Zip).unwrap();
    vdb_print_clean(&path);
    let grids = dump(&path, &[[12, 10, 0], [12, 10, 1]]);
    let d = grid(&grids, "density");
    let bb = [ijk(&d["bbox"][0]), ijk(&d["bbox"][1])];
    assert_eq!((bb[0][2], bb[1][2]), (0, 0));
    let sum: f64 = d["voxels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| f(&e[1]))
        .sum();
    let per_metre = sum * 0.02f64.powi(2);
    assert!((per_metre - 500.0).abs() < 500.0 * 1e-5, "{per_metre}");
    // Interior density: 0.25 kg per (0.01 m)^2 of plane = 2500 kg/m^3.
    assert!((f(&d["samples"][0][0]) - 2500.0).abs() < 1e-2);
    assert_eq!(f(&d["samples"][1][0]), 0.0);
    let s = grid(&grids, "surface");
    assert!(f(&s["samples"][0][0]) < 0.0);
}
