//! What `firn run` writes per frame, read back by the tools users have: OpenVDB itself
//! (pyopenvdb and `vdb_print` from Debian's `python3-openvdb` / `libopenvdb-tools`) for the
//! volumes, meshio (`python3-meshio`) for the particles. Both run under Debian's
//! `/usr/bin/python3`, where those modules live.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{run, tempdir};

const SCENE: &str = r#"
dim = 3
[domain]
min = [-0.5, 0.0, 0.0]
max = [0.5, 1.0, 1.0]
dx = 0.03125
[sim]
fps = 120
frames = 1
[output]
voxel_size = 0.025
vdb_extras = ["damage", "jp", "J"]
[[body]]
name = "snowball"
preset = "snow"
velocity = [0.0, -2.0, 0.0]
[body.shape]
type = "sphere"
centre = [0.0, 0.45, 0.5]
radius = 0.15
[[body]]
name = "slab"
preset = "concrete"
[body.shape]
type = "box"
min = [-0.3, 0.1, 0.3]
max = [0.3, 0.2, 0.7]
"#;

fn python(script: &str) -> serde_json::Value {
    let py = Path::new("/usr/bin/python3");
    assert!(
        py.exists(),
        "Debian's /usr/bin/python3 is needed (apt install python3-openvdb python3-meshio)"
    );
    let o = Command::new(py).arg("-c").arg(script).output().unwrap();
    assert!(
        o.status.success(),
        "python failed (apt install python3-openvdb python3-meshio libopenvdb-tools): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn run_scene(name: &str) -> (PathBuf, firn::scene::BuiltScene<3>) {
    let dir = tempdir(&format!("output-{name}"));
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    let pool = firn::run::pool(1);
    let s = firn::scene::Scene::parse(SCENE, &scene).unwrap();
    (out, s.build::<3>(SCENE, &scene, pool).unwrap())
}

#[test]
fn openvdb_reads_every_grid_firn_wrote() {
    let (out, built) = run_scene("vdb");
    let total_mass: f64 = built
        .sim
        .bodies()
        .iter()
        .map(|b| b.len() as f64 * b.particle_mass() as f64)
        .sum();
    let ply = firn::io::read_ply(&out.join("particles_0001.ply")).unwrap();
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for i in 0..ply.count {
        for a in 0..3 {
            lo[a] = lo[a].min(ply.columns[a][i]);
            hi[a] = hi[a].max(ply.columns[a][i]);
        }
    }
    for frame in [0, 1] {
        let path = out.join(format!("volume_{frame:04}.vdb"));
        let printed = Command::new("vdb_print")
            .arg("-l")
            .arg(&path)
            .output()
            .expect("vdb_print missing: apt install libopenvdb-tools");
        let text = String::from_utf8_lossy(&printed.stdout).to_string()
            + &String::from_utf8_lossy(&printed.stderr);
        assert!(!text.contains("ERROR"), "vdb_print: {text}");
        assert!(text.contains("Name: density"), "{text}");
    }
    let path = out.join("volume_0001.vdb");
    let g = python(&format!(
        r#"
import json, pyopenvdb as vdb
grids, meta = vdb.readAll({path:?})
out = {{}}
for g in grids:
    s = 0.0
    vmax = 0.0
    for it in g.citerOnValues():
        if isinstance(it.value, float):
            s += it.value * it.count
        else:
            vmax = max(vmax, max(abs(c) for c in it.value))
    out[g.name] = dict(cls=g.gridClass, active=g.activeVoxelCount(),
        bbox=g.evalActiveVoxelBoundingBox(), voxel=g.transform.voxelSize()[0],
        origin=g.transform.indexToWorld((0, 0, 0)), background=g.background
            if isinstance(g.background, float) else list(g.background),
        sum=s, vmax=vmax, type=g.valueTypeName)
acc = [g for g in grids if g.name == "surface"][0].getConstAccessor()
xform = [g for g in grids if g.name == "surface"][0].transform
def at(p):
    return acc.getValue(tuple(int(round(c)) for c in xform.worldToIndex(p)))
out["probe"] = dict(centre=at((0.0, 0.45 - 0.02, 0.5)), far=at((0.45, 0.9, 0.05)))
print(json.dumps(out))
"#,
        path = path.display().to_string()
    ));
    let h = 0.025;
    for name in ["density", "v", "surface", "damage", "jp", "J"] {
        let grid = &g[name];
        assert!(grid.is_object(), "grid {name} missing: {g}");
        assert!((grid["voxel"].as_f64().unwrap() - h).abs() < 1e-9, "{name}");
        let o: Vec<f64> = serde_json::from_value(grid["origin"].clone()).unwrap();
        assert_eq!(
            o,
            [-0.5, 0.0, 0.0],
            "{name}: voxel (0,0,0) sits at the domain corner"
        );
    }
    assert_eq!(g["density"]["cls"], "fog volume");
    assert_eq!(g["surface"]["cls"], "level set");
    assert_eq!(g["v"]["type"], "vec3s");
    let density_sum = g["density"]["sum"].as_f64().unwrap() * h * h * h;
    assert!(
        (density_sum - total_mass).abs() < 1e-4 * total_mass,
        "density integrates to {density_sum} kg, the particles weigh {total_mass} kg"
    );
    assert_eq!(g["v"]["active"], g["density"]["active"]);
    let vmax = g["v"]["vmax"].as_f64().unwrap();
    assert!(
        vmax > 1.0 && vmax < 3.0,
        "the falling snowball moves at ~2 m/s: {vmax}"
    );
    // The active density lies where the particles are (within the splat's one voxel).
    let bbox: [[i64; 3]; 2] = serde_json::from_value(g["density"]["bbox"].clone()).unwrap();
    let origin = [-0.5, 0.0, 0.0];
    for a in 0..3 {
        let (i0, i1) = (
            ((lo[a] - origin[a]) / h).floor() as i64,
            ((hi[a] - origin[a]) / h).ceil() as i64,
        );
        assert!(
            bbox[0][a] >= i0 - 1 && bbox[0][a] <= i0 + 1,
            "axis {a}: {bbox:?} vs {i0}"
        );
        assert!(
            bbox[1][a] >= i1 - 1 && bbox[1][a] <= i1 + 1,
            "axis {a}: {bbox:?} vs {i1}"
        );
    }
    let band = g["surface"]["background"].as_f64().unwrap();
    assert!((band - 3.0 * h).abs() < 1e-6);
    assert!(
        g["probe"]["centre"].as_f64().unwrap() < 0.0,
        "inside the snowball: {}",
        g["probe"]
    );
    assert_eq!(g["probe"]["far"].as_f64().unwrap(), band, "far outside");
    // Snow's J_P averages to at most 1 (it only compacts or stays); J of both is near 1.
    let jp_mean = g["jp"]["sum"].as_f64().unwrap() / g["jp"]["active"].as_f64().unwrap();
    assert!(jp_mean > 0.9 && jp_mean <= 1.0 + 1e-6, "{jp_mean}");
}

#[test]
fn meshio_reads_the_particles_with_every_column() {
    let (out, built) = run_scene("ply");
    let path = out.join("particles_0001.ply");
    let m = python(&format!(
        r#"
import json, meshio
m = meshio.read({path:?})
d = m.point_data
print(json.dumps(dict(n=len(m.points), keys=sorted(d.keys()),
    material=sorted(set(int(x) for x in d["material"])),
    body=sorted(set(int(x) for x in d["body"])),
    jp_min=float(d["jp"].min()), damage_max=float(d["damage"].max()),
    ids_dense=sorted(int(x) for x in d["id"]) == list(range(len(m.points))),
    id0=int(d["id"][0]), y0=float(m.points[0][1]), J0=float(d["J"][0]))))
"#,
        path = path.display().to_string()
    ));
    assert_eq!(m["n"], built.sim.num_particles());
    let keys: Vec<String> = serde_json::from_value(m["keys"].clone()).unwrap();
    for k in [
        "vx", "vy", "vz", "body", "id", "material", "J", "jp", "damage",
    ] {
        assert!(keys.iter().any(|x| x == k), "{k} missing from {keys:?}");
    }
    assert_eq!(m["body"], serde_json::json!([0, 1]));
    assert_eq!(m["material"], serde_json::json!([0, 1]));
    assert!(m["jp_min"].as_f64().unwrap() > 0.5);
    assert!(m["damage_max"].as_f64().unwrap() <= 1.0);
    // Without emitters the ids are exactly 0..n, each once.
    assert_eq!(m["ids_dense"], true);
    // meshio sees the same numbers as firn's own reader.
    let ours = firn::io::read_ply(&path).unwrap();
    assert_eq!(m["y0"].as_f64().unwrap(), ours.columns[1][0]);
    assert_eq!(m["J0"].as_f64().unwrap(), ours.column("J").unwrap()[0]);
    assert_eq!(m["id0"].as_f64().unwrap(), ours.column("id").unwrap()[0]);
    assert!(
        ours.comments
            .iter()
            .any(|c| c == "material 0 snow" || c == "material 1 snow")
    );
}
