//! What `firn run` writes per frame, read back by the tools users have: OpenVDB itself
//! (pyopenvdb and `vdb_print` from Debian's `python3-openvdb` / `libopenvdb-tools`) for the
//! volumes, meshio (`python3-meshio`) and VTK (`python3-vtk9`) for the particles. All run under Debian's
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
        "python failed (apt install python3-openvdb python3-meshio python3-vtk9 libopenvdb-tools): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

/// The scene run into `out/` of a scratch directory (kept alive by the caller), and the
/// scene built once more to compare with.
fn run_scene(name: &str) -> (common::Scratch, PathBuf, firn::scene::BuiltScene<3>) {
    let dir = tempdir(&format!("output-{name}"));
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    let pool = firn::run::pool(1);
    let s = firn::scene::Scene::parse(SCENE, &scene).unwrap();
    (dir, out, s.build::<3>(SCENE, &scene, pool).unwrap())
}

#[test]
fn openvdb_reads_every_grid_firn_wrote() {
    let (_dir, out, built) = run_scene("vdb");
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
    let (_dir, out, built) = run_scene("ply");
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

/// A settled 3D water column (7600 particles: 10 x 10 x 9.6 cells of 8) for the VTK checks.
/// The water starts where it rests: firn's slip walls stop particles about two cells from the
/// domain's faces (the outer wall nodes), so a column started at the wall thickness (three
/// cells) would spread sideways and slosh instead of settling.
const COLUMN: &str = r#"
dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [0.4375, 0.5, 0.4375]
dx = 0.03125
walls = "slip"
[sim]
fps = 2
frames = 4
transfer = "pic"
[output]
preview = false
vdb = false
[[body]]
name = "water"
particles_per_cell = 8
sampling = "lattice"
[body.material]
model = "fluid"
bulk_modulus = 2e5
gamma = 7.0
density = 1000.0
[body.shape]
type = "box"
min = [0.0625, 0.0625, 0.0625]
max = [0.375, 0.3625, 0.375]
"#;

/// The opt-in PLY fields of the column's second run.
const FIELDS: &str = r#"vtk = true
ply_fields = ["stress", "strain", "pressure", "von_mises_stress", "speed"]
"#;

/// `text` with `extra` lines at the end of its `[output]` table.
fn with_output(text: &str, extra: &str) -> String {
    text.replace("[output]\n", &format!("[output]\n{extra}"))
}

/// The VTU `path` and the PVD collection beside it, read by meshio and Python's XML parser
/// (meshio reads no `.pvd`), and the VTU again by VTK's own XML reader (`python3-vtk9`), the
/// one ParaView uses: `vtk` says whether it agrees with meshio on every point and array.
fn read_vtk(path: &Path) -> serde_json::Value {
    let pvd = path.with_file_name("particles.pvd");
    python(&format!(
        r#"
import json, meshio, numpy, xml.etree.ElementTree as ET
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
from vtkmodules.util.numpy_support import vtk_to_numpy
m = meshio.read({path:?})
d = m.point_data
cells = [(c.type, len(c.data)) for c in m.cells]
sets = [dict(t=float(e.get("timestep")), file=e.get("file"))
        for e in ET.parse({pvd:?}).getroot().iter("DataSet")]
r = vtkXMLUnstructuredGridReader()
r.SetFileName({path:?})
r.Update()
u = r.GetOutput()
pd = u.GetPointData()
names = sorted(pd.GetArrayName(k) for k in range(pd.GetNumberOfArrays()))
same = all(numpy.array_equal(vtk_to_numpy(pd.GetArray(k)).reshape(d[k].shape), d[k]) for k in names)
vtk = dict(error=r.GetErrorCode(), points=u.GetNumberOfPoints(), cells=u.GetNumberOfCells(),
    vertex_cells=all(u.GetCellType(c) == 1 for c in range(u.GetNumberOfCells())),
    positions=bool(numpy.array_equal(vtk_to_numpy(u.GetPoints().GetData()), m.points)),
    arrays=names, stress_components=pd.GetArray("stress").GetNumberOfComponents(),
    same_arrays=bool(same))
print(json.dumps(dict(points=m.points.tolist(), stress=d["stress"].tolist(),
    strain=d["strain"].tolist(), id=d["id"].tolist(), J=d["J"].tolist(),
    velocity=d["velocity"].tolist(), keys=sorted(d.keys()), cells=cells, pvd=sets, vtk=vtk)))
"#,
        path = path.display().to_string(),
        pvd = pvd.display().to_string(),
    ))
}

/// A JSON list of `f32` values (serde_json parses decimals to within an ulp of `f64`, exactly
/// enough to give back each `f32`).
fn floats(v: &serde_json::Value) -> Vec<f32> {
    let x: Vec<f64> = serde_json::from_value(v.clone()).unwrap();
    x.into_iter().map(|x| x as f32).collect()
}

/// A JSON list of lists of `f32` values.
fn rows(v: &serde_json::Value) -> Vec<Vec<f32>> {
    v.as_array().unwrap().iter().map(floats).collect()
}

/// A PLY column as `f32` (firn writes them as `f32`).
fn column(ply: &firn::io::PlyData, name: &str) -> Vec<f32> {
    let c = ply
        .column(name)
        .unwrap_or_else(|| panic!("no column {name}"));
    c.iter().map(|&x| x as f32).collect()
}

#[test]
fn a_settled_water_column_reads_back_hydrostatic_from_vtk() {
    let dir = tempdir("output-column");
    let scene = dir.join("column.toml");
    let src = with_output(COLUMN, FIELDS);
    std::fs::write(&scene, &src).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    let g = read_vtk(&out.join("particles_0004.vtu"));

    // The collection lists every frame with its time, in order.
    let sets = g["pvd"].as_array().unwrap();
    assert_eq!(sets.len(), 5, "{sets:?}");
    for (k, s) in sets.iter().enumerate() {
        assert_eq!(s["file"], format!("particles_{k:04}.vtu"));
        assert_eq!(s["t"].as_f64().unwrap(), k as f64 / 2.0);
        assert!(out.join(format!("particles_{k:04}.vtu")).exists());
    }
    let keys: Vec<String> = serde_json::from_value(g["keys"].clone()).unwrap();
    assert_eq!(
        keys,
        [
            "J", "body", "id", "material", "strain", "stress", "velocity"
        ]
    );
    let pts = rows(&g["points"]);
    let n = pts.len();
    assert_eq!(g["cells"], serde_json::json!([["vertex", n]]));
    // VTK's own reader (ParaView's) reads the same points, vertices and arrays as meshio.
    let v = &g["vtk"];
    assert_eq!(v["error"], 0, "{v}");
    assert_eq!(
        (v["points"].as_u64(), v["cells"].as_u64()),
        (Some(n as u64), Some(n as u64))
    );
    assert_eq!(v["arrays"], serde_json::json!(keys), "{v}");
    assert_eq!(v["stress_components"], 9, "{v}");
    for check in ["vertex_cells", "positions", "same_arrays"] {
        assert_eq!(v[check], true, "{check}: {v}");
    }

    // The PLY of the same frame lists the same particles in the same rows.
    let ply = firn::io::read_ply(&out.join("particles_0004.ply")).unwrap();
    assert_eq!(ply.count, n);
    let ids: Vec<u64> = serde_json::from_value(g["id"].clone()).unwrap();
    let ply_ids = ply.column("id").unwrap();
    assert!((0..n).all(|i| ids[i] as f64 == ply_ids[i]), "ids differ");
    let j = floats(&g["J"]);
    assert_eq!(j, column(&ply, "J"));
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let col = column(&ply, axis);
        assert!((0..n).all(|i| pts[i][a] == col[i]), "{axis} differs");
    }
    // The PLY's stress and strain columns are the VTU's tensors' components.
    let stress = rows(&g["stress"]);
    let strain = rows(&g["strain"]);
    for (suffix, k) in [
        ("xx", 0),
        ("yy", 4),
        ("zz", 8),
        ("xy", 1),
        ("yz", 5),
        ("xz", 2),
    ] {
        let s = column(&ply, &format!("stress_{suffix}"));
        let e = column(&ply, &format!("strain_{suffix}"));
        assert!((0..n).all(|i| s[i] == stress[i][k] && e[i] == strain[i][k]));
    }
    let pressure = column(&ply, "pressure");
    let speed = column(&ply, "speed");
    let velocity = rows(&g["velocity"]);
    for i in 0..n {
        let t = &stress[i];
        let p = -(t[0] + t[4] + t[8]) / 3.0;
        assert!(
            (pressure[i] - p).abs() <= 1e-5 * (1.0 + p.abs()),
            "{} vs {p}",
            pressure[i]
        );
        let v = (velocity[i].iter().map(|c| c * c).sum::<f32>()).sqrt();
        assert!((speed[i] - v).abs() <= 1e-6 * (1.0 + v));
        // A fluid's strain is (ln J / 3) I.
        assert!((strain[i][0] - j[i].ln() / 3.0).abs() < 1e-6 && strain[i][1] == 0.0);
    }

    // Settled: slower than 5 cm/s everywhere.
    let vmax = speed.iter().copied().fold(0.0, f32::max);
    assert!(vmax < 0.05, "the column still moves at {vmax} m/s");
    // Pressure -tr(sigma)/3 against rho g depth, the depth measured by the water above each
    // particle (its weight per unit area, so a compressed or uneven top changes nothing), in
    // layers one cell thick from the floor, skipping the two at the floor and the three at
    // the free surface.
    let dx = 0.03125;
    let (g_acc, m) = (9.8, 1000.0 * (dx / 2.0f64).powi(3));
    let extent = |a: usize| {
        let (lo, hi) = pts.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(f64::from(p[a])), hi.max(f64::from(p[a])))
        });
        (lo, hi - lo + dx / 2.0)
    };
    let area = extent(0).1 * extent(2).1;
    let floor = extent(1).0;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| pts[b][1].total_cmp(&pts[a][1]));
    let layers = 16;
    let (mut p_sum, mut ref_sum, mut count) =
        (vec![0.0; layers], vec![0.0; layers], vec![0; layers]);
    let mut per_particle = Vec::new();
    for (above, &i) in order.iter().enumerate() {
        let t = &stress[i];
        let p = -f64::from(t[0] + t[4] + t[8]) / 3.0;
        let rho_g_depth = (above as f64 + 0.5) * m * g_acc / area;
        let l = ((f64::from(pts[i][1]) - floor) / dx) as usize;
        p_sum[l] += p;
        ref_sum[l] += rho_g_depth;
        count[l] += 1;
        per_particle.push((l, (p - rho_g_depth).abs() / rho_g_depth));
    }
    let top = count.iter().rposition(|&c| c > 0).unwrap();
    let mut worst: f64 = 0.0;
    for l in 2..top - 2 {
        let (p, r) = (p_sum[l] / count[l] as f64, ref_sum[l] / count[l] as f64);
        let err = (p - r).abs() / r;
        eprintln!(
            "layer {l}: {} particles, pressure {p:.1} Pa, rho g depth {r:.1} Pa, {:.2}%",
            count[l],
            100.0 * err
        );
        worst = worst.max(err);
    }
    let mut errs: Vec<f64> = per_particle
        .iter()
        .filter(|(l, _)| (2..top - 2).contains(l))
        .map(|&(_, e)| e)
        .collect();
    errs.sort_by(f64::total_cmp);
    eprintln!(
        "worst layer {:.2}%; single particles: median {:.1}%, 90th percentile {:.1}%",
        100.0 * worst,
        100.0 * errs[errs.len() / 2],
        100.0 * errs[errs.len() * 9 / 10]
    );
    assert!(
        worst < 0.05,
        "a layer's pressure is {:.1}% off rho g depth",
        100.0 * worst
    );

    // Without the opt-in fields (and without VTK) the PLY is the same bytes but for the
    // appended columns: the default file is exactly what it was before they existed.
    let plain_scene = dir.join("plain.toml");
    std::fs::write(&plain_scene, COLUMN).unwrap();
    let plain = dir.join("plain");
    run(&plain_scene, &plain, &[]);
    assert!(!plain.join("particles_0004.vtu").exists() && !plain.join("particles.pvd").exists());
    let with = std::fs::read(out.join("particles_0004.ply")).unwrap();
    let without = std::fs::read(plain.join("particles_0004.ply")).unwrap();
    assert_eq!(strip_columns(&with, 15), without);
}

/// A firn PLY image without its last `k` float columns.
fn strip_columns(bytes: &[u8], k: usize) -> Vec<u8> {
    let end = b"end_header\n";
    let at = bytes.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&bytes[..at]).unwrap();
    let mut lines: Vec<&str> = header.lines().collect();
    let props: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].starts_with("property float"))
        .collect();
    for &i in props[props.len() - k..].iter().rev() {
        lines.remove(i);
    }
    let count: usize = lines
        .iter()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    let mut out = (lines.join("\n") + "\n").into_bytes();
    let row = (bytes.len() - at) / count;
    for r in bytes[at..].chunks_exact(row) {
        out.extend_from_slice(&r[..row - 4 * k]);
    }
    out
}

#[test]
fn the_houdini_profile_numbers_files_from_one_names_vel_and_adds_pscale() {
    let dir = tempdir("output-houdini");
    let scene = dir.join("jelly.toml");
    let src = format!(
        "{}[output]\nprofile = \"houdini\"\nvtk = true\ncheckpoint_every = 1\n",
        common::SMALL
    );
    std::fs::write(&scene, &src).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    // Frames 0..=3 in files 0001..=0004 ($F4 from 1); nothing numbered 0000.
    for stem in ["particles", "volume", "preview"] {
        assert!(!out.join(format!("{stem}_0000.ply")).exists());
    }
    for k in 1..=4 {
        for name in [
            "particles_{k}.ply",
            "particles_{k}.vtu",
            "volume_{k}.vdb",
            "preview_{k}.png",
        ] {
            let name = name.replace("{k}", &format!("{k:04}"));
            assert!(out.join(&name).exists(), "{name} missing");
        }
    }
    assert!(!out.join("particles_0000.vtu").exists() && !out.join("volume_0000.vdb").exists());
    let g = read_vtk(&out.join("particles_0004.vtu"));
    let sets: Vec<(f64, String)> = g["pvd"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["t"].as_f64().unwrap(),
                s["file"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want: Vec<(f64, String)> = (0..4)
        .map(|f| (f as f64 / 24.0, format!("particles_{:04}.vtu", f + 1)))
        .collect();
    assert_eq!(sets, want, "file N + 1 holds frame N, at time N / fps");
    // 2D: the tensors' z rows and columns are zero.
    for t in rows(&g["stress"]).iter().chain(&rows(&g["strain"])) {
        assert!(t[2] == 0.0 && t[5] == 0.0 && t[6] == 0.0 && t[7] == 0.0 && t[8] == 0.0);
    }

    // The VDB's velocity grid is `vel` (and no `v`), read by OpenVDB itself.
    let path = out.join("volume_0004.vdb");
    let printed = Command::new("vdb_print")
        .arg("-l")
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&printed.stdout);
    assert!(
        !text.contains("ERROR") && text.contains("Name: vel"),
        "{text}"
    );
    let names = python(&format!(
        "import json, pyopenvdb as vdb\nprint(json.dumps(sorted(g.name for g in vdb.readAll({:?})[0])))",
        path.display().to_string()
    ));
    assert_eq!(names, serde_json::json!(["density", "surface", "vel"]));

    // pscale: the radius of a disc of the particle's current area (J V0).
    let pool = firn::run::pool(1);
    let built = firn::scene::Scene::parse(&src, &scene)
        .unwrap()
        .build::<2>(&src, &scene, pool)
        .unwrap();
    let v0 = f64::from(built.sim.bodies()[0].particle_volume());
    let ply = firn::io::read_ply(&out.join("particles_0004.ply")).unwrap();
    let (j, pscale) = (ply.column("J").unwrap(), ply.column("pscale").unwrap());
    for i in 0..ply.count {
        let r = (j[i] * v0 / std::f64::consts::PI).sqrt();
        assert!((pscale[i] - r).abs() <= 1e-6 * r, "{} vs {r}", pscale[i]);
    }

    // `firn render` finds the four previews; a resumed run continues under the same names and
    // writes the bytes of the run that never stopped.
    let sheet = common::firn().arg("render").arg(&out).output().unwrap();
    let said = String::from_utf8_lossy(&sheet.stderr);
    assert!(
        sheet.status.success() && said.contains("(4 frames)"),
        "{said}"
    );
    let again = dir.join("again");
    run(&scene, &again, &["--frames", "2"]);
    assert!(
        again.join("particles_0003.ply").exists() && !again.join("particles_0004.ply").exists()
    );
    let o = run(&scene, &again, &["--resume"]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("frame 2"), "{said}");
    for name in [
        "particles_0004.ply",
        "particles_0004.vtu",
        "particles.pvd",
        "volume_0004.vdb",
    ] {
        assert!(
            std::fs::read(out.join(name)).unwrap() == std::fs::read(again.join(name)).unwrap(),
            "{name} differs after --resume"
        );
    }
}
