//! Checkpoints restart to the same bits: every material model, emitters, 2D and 3D, through the
//! library and through `firn run --resume`, including after `kill -9` and with a corrupt newest
//! checkpoint.

use firn::material::{FixedCorotated, Snapshot};
use firn::scene::{BuiltScene, Scene};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod common;
use common::{firn, run, tempdir};

fn pool() -> Arc<rayon::ThreadPool> {
    firn::run::pool(2)
}

/// One small box of every material model, pressed against its neighbours, plus an emitter.
fn all_models_scene(dim: usize) -> String {
    let presets = [
        "water", "jelly", "rubber", "metal", "concrete", "snow", "sand",
    ];
    let v = |x: f64| {
        if dim == 2 {
            format!("[{x}, -2.0]")
        } else {
            format!("[{x}, -2.0, 0.5]")
        }
    };
    let corner = |x: f64, y: f64, z: f64| {
        if dim == 2 {
            format!("[{x}, {y}]")
        } else {
            format!("[{x}, {y}, {z}]")
        }
    };
    let zeros = if dim == 2 {
        "[0.0, 0.0]"
    } else {
        "[0.0, 0.0, 0.0]"
    };
    let ones = if dim == 2 {
        "[1.0, 1.0]"
    } else {
        "[1.0, 1.0, 1.0]"
    };
    let dx = if dim == 2 { 1.0 / 64.0 } else { 1.0 / 24.0 };
    let mut s = format!(
        "dim = {dim}\n[domain]\nmin = {zeros}\nmax = {ones}\ndx = {dx}\n[sim]\nfps = 24\n\
         frames = 2\ntransfer = \"apic\"\n"
    );
    for (k, p) in presets.iter().enumerate() {
        let x0 = 0.1 + 0.085 * k as f64;
        let speed = if k % 2 == 0 { 3.0 } else { -3.0 };
        s += &format!(
            "[[body]]\nname = \"{p}\"\npreset = \"{p}\"\nvelocity = {}\n[body.shape]\n\
             type = \"box\"\nmin = {}\nmax = {}\n",
            v(speed),
            corner(x0, 0.3, 0.4),
            corner(x0 + 0.08, 0.45, 0.55)
        );
    }
    // Sand with Tampubolon's volume correction (one more state word).
    s += &format!(
        "[[body]]\nname = \"corrected\"\nvelocity = {}\n[body.material]\nmodel = \"sand\"\n\
         volume_correction = true\n[body.shape]\ntype = \"box\"\nmin = {}\nmax = {}\n",
        v(1.0),
        corner(0.4, 0.5, 0.4),
        corner(0.5, 0.6, 0.55)
    );
    // Snow of varied hardness (one more state word) with a bounded hardening factor.
    s += &format!(
        "[[body]]\nname = \"varied-snow\"\nvelocity = {}\n[body.material]\nmodel = \"snow\"\n\
         hardening_range = [0.1, 5.0]\nhardness_variation = 0.5\nhardness_length = 0.03\n\
         [body.shape]\ntype = \"box\"\nmin = {}\nmax = {}\n",
        v(-1.0),
        corner(0.52, 0.5, 0.4),
        corner(0.62, 0.6, 0.55)
    );
    let (emin, emax, ev) = if dim == 2 {
        ("[0.45, 0.7]", "[0.55, 0.72]", "[0.0, -1.0]")
    } else {
        (
            "[0.45, 0.7, 0.45]",
            "[0.55, 0.72, 0.55]",
            "[0.0, -1.0, 0.0]",
        )
    };
    s += &format!(
        "[[emitter]]\nbody = \"water\"\nmin = {emin}\nmax = {emax}\nflow_rate = {}\n\
         velocity = {ev}\n",
        if dim == 2 { 0.05 } else { 0.01 }
    );
    s
}

fn build<const D: usize>(src: &str) -> BuiltScene<D>
where
    FixedCorotated: Snapshot<D>,
{
    let path = Path::new("all_models.toml");
    let scene = Scene::parse(src, path).unwrap();
    scene.build::<D>(src, path, pool()).unwrap()
}

/// Run to `t1`, save, run on to `t2`; a fresh simulation restored at `t1` must reach the same
/// bits at `t2`.
fn restart_is_bitwise<const D: usize>(t1: f64, t2: f64)
where
    FixedCorotated: Snapshot<D>,
{
    let src = all_models_scene(D);
    let mut a = build::<D>(&src);
    a.sim.advance_to(t1).unwrap();
    let saved = a.sim.save_state();
    let steps_at_save = a.sim.steps();
    let particles_at_save = a.sim.num_particles();
    a.sim.advance_to(t2).unwrap();
    assert!(
        a.sim.steps() > steps_at_save + 5,
        "too few steps to mean anything"
    );
    assert!(
        a.sim.num_particles() > particles_at_save,
        "the emitter must add particles after the save"
    );

    let mut b = build::<D>(&src);
    b.sim.restore_state(&saved).unwrap();
    assert_eq!(b.sim.time(), t1);
    assert_eq!(
        b.sim.save_state(),
        saved,
        "restore then save is the identity"
    );
    b.sim.advance_to(t2).unwrap();
    assert_eq!(a.sim.steps(), b.sim.steps());
    // The ids came back with the particles and the emitter went on numbering where it was.
    // Compared in binned order: the runs store their particles in different orders (each
    // keeps the order it had, and the restored one started from the saved, binned one).
    a.sim.sort_particles();
    b.sim.sort_particles();
    let ids = |s: &firn::sim::Simulation<D>| -> Vec<Vec<u32>> {
        s.bodies().iter().map(|b| b.ids().to_vec()).collect()
    };
    assert_eq!(ids(&a.sim), ids(&b.sim), "{D}D: ids differ after restart");
    let mut all: Vec<u32> = ids(&b.sim).concat();
    all.sort_unstable();
    assert!(
        all.iter().copied().eq(0..b.sim.num_particles() as u32),
        "{D}D: ids are not 0..n, each once"
    );
    assert!(
        a.sim.save_state() == b.sim.save_state(),
        "{D}D: the restarted run differs from the uninterrupted one"
    );
    // The state is not trivially at rest: the models carry plastic strain / damage by now.
    let moved = a
        .sim
        .bodies()
        .iter()
        .any(|body| (0..body.len()).any(|i| (body.volume_ratio(i) - 1.0).abs() > 1e-3));
    assert!(
        moved,
        "nothing deformed; the test would not see state errors"
    );
}

#[test]
fn restart_is_bitwise_in_2d() {
    restart_is_bitwise::<2>(0.004, 0.008);
}

#[test]
fn restart_is_bitwise_in_3d() {
    restart_is_bitwise::<3>(0.002, 0.004);
}

/// Two runs of one scene, one of which stores its particles in binned order after every few
/// steps (`sort_particles`, as a frame's output does), the other only when its order has
/// drifted (`Body::keep_local`): where the particles sit in memory changes no bit.
fn storage_order_changes_no_bit<const D: usize>(t_end: f64)
where
    FixedCorotated: Snapshot<D>,
{
    let src = all_models_scene(D);
    let (mut a, mut b) = (build::<D>(&src), build::<D>(&src));
    let mut unsorted = false;
    for k in 1..=8 {
        let t = t_end * k as f64 / 8.0;
        a.sim.advance_to(t).unwrap();
        b.sim.advance_to(t).unwrap();
        b.sim.sort_particles();
        unsorted |= a.sim.bodies().iter().any(|body| {
            let order = body.binned_order();
            order.iter().enumerate().any(|(k, &i)| k != i as usize)
        });
    }
    assert!(unsorted, "{D}D: the unsorted run never left binned order");
    assert_eq!(a.sim.steps(), b.sim.steps());
    assert_eq!(
        a.sim.diagnostics(),
        b.sim.diagnostics(),
        "{D}D: diagnostics"
    );
    assert!(
        a.sim.save_state() == b.sim.save_state(),
        "{D}D: sorting the arrays changed the run"
    );
}

#[test]
fn storage_order_changes_no_bit_in_2d() {
    storage_order_changes_no_bit::<2>(0.02);
}

#[test]
fn storage_order_changes_no_bit_in_3d() {
    storage_order_changes_no_bit::<3>(0.004);
}

#[test]
fn restoring_into_another_scene_or_from_bad_bytes_is_an_error() {
    let src = all_models_scene(2);
    let mut a = build::<2>(&src);
    a.sim.advance_to(0.001).unwrap();
    let saved = a.sim.save_state();

    let other = src.replacen("name = \"jelly\"", "name = \"gel\"", 1);
    let mut b = build::<2>(&other);
    let e = b.sim.restore_state(&saved).unwrap_err().to_string();
    assert!(e.contains("jelly") && e.contains("gel"), "{e}");
    assert!(
        b.sim.advance_to(0.01).is_err(),
        "a failed restore must not run on"
    );

    for cut in [0, 3, saved.len() / 2, saved.len() - 1] {
        let mut c = build::<2>(&src);
        let e = c.sim.restore_state(&saved[..cut]).unwrap_err().to_string();
        assert!(e.contains("ends at byte") || e.contains("dimension"), "{e}");
    }
    let mut d = build::<3>(&all_models_scene(3));
    let e = d.sim.restore_state(&saved).unwrap_err().to_string();
    assert!(e.contains("2D") && e.contains("3D"), "{e}");

    // The next particle id follows dimension, time, steps, three speeds, and the one
    // emitter's debt: a state whose ids are not below it is refused.
    let at = 4 + 8 + 8 + 3 * 4 + 4 + 8;
    let mut bad = saved.clone();
    bad[at..at + 4].copy_from_slice(&1u32.to_le_bytes());
    let mut f = build::<2>(&src);
    let e = f.sim.restore_state(&bad).unwrap_err().to_string();
    assert!(e.contains("particle id") && e.contains("next id 1"), "{e}");
}

// ---- the `firn` binary ----------------------------------------------------------------------

/// A small 2D dam break with many short frames (each a few substeps).
const DAM: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
[sim]
fps = 400
frames = 2000
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.1, 0.1]
max = [0.4, 0.6]
[[body]]
name = "jelly"
preset = "jelly"
velocity = [0.0, -1.0]
[body.shape]
type = "sphere"
centre = [0.7, 0.5]
radius = 0.1
"#;

fn ply(out: &Path, frame: u32) -> Vec<u8> {
    std::fs::read(out.join(format!("particles_{frame:04}.ply"))).unwrap()
}

fn temp_files(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    for d in [dir.to_path_buf(), dir.join("checkpoint")] {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.file_name().unwrap().to_string_lossy().contains(".tmp-") {
                v.push(p);
            }
        }
    }
    v
}

#[test]
fn kill_9_mid_run_then_resume_matches_an_uninterrupted_run() {
    let dir = tempdir("ckpt-kill");
    let scene = dir.join("dam.toml");
    std::fs::write(&scene, DAM).unwrap();
    let out = dir.join("killed");
    let mut child = firn()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--threads", "2", "--checkpoint-every", "1"])
        .spawn()
        .unwrap();
    let third = firn::checkpoint::checkpoint_path(&out, 3);
    let t0 = std::time::Instant::now();
    while !third.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        assert!(
            t0.elapsed().as_secs() < 120,
            "no checkpoint after 2 minutes"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL on Unix: no cleanup runs.
    child.wait().unwrap();

    // Everything under a final name is complete.
    for e in std::fs::read_dir(&out).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with(".ply") && !name.starts_with('.') {
            firn::io::read_ply(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        } else if name.ends_with(".png") && !name.starts_with('.') {
            firn::io::read_png(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
    let saved = firn::checkpoint::list(&out);
    assert!(!saved.is_empty());
    for (_, p) in &saved {
        firn::checkpoint::decode(&std::fs::read(p).unwrap())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    // What a kill inside a write would leave behind: resume must clear it.
    std::fs::write(out.join(".particles_9999.ply.tmp-1"), b"partial").unwrap();

    let newest = saved.last().unwrap().0;
    let target = newest + 3;
    let frames = target.to_string();
    let o = run(&scene, &out, &["--resume", "--frames", &frames]);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        log.contains(&format!("frame {newest}")),
        "did not resume from the newest checkpoint: {log}"
    );
    assert!(temp_files(&out).is_empty(), "{:?}", temp_files(&out));

    let reference = dir.join("reference");
    run(&scene, &reference, &["--frames", &frames]);
    assert!(
        ply(&out, target) == ply(&reference, target),
        "frame {target} after kill + resume differs from the uninterrupted run"
    );
}

#[test]
fn a_corrupt_newest_checkpoint_is_named_and_the_previous_one_used() {
    let dir = tempdir("ckpt-corrupt");
    let scene = dir.join("dam.toml");
    std::fs::write(&scene, DAM).unwrap();
    let out = dir.join("run");
    run(&scene, &out, &["--frames", "4", "--checkpoint-every", "1"]);
    let frames: Vec<u32> = firn::checkpoint::list(&out).iter().map(|c| c.0).collect();
    assert_eq!(
        frames,
        [2, 3, 4],
        "keeps the newest {}",
        firn::checkpoint::KEEP
    );

    let newest = firn::checkpoint::checkpoint_path(&out, 4);
    let bytes = std::fs::read(&newest).unwrap();
    std::fs::write(&newest, &bytes[..bytes.len() / 2]).unwrap();
    let o = run(&scene, &out, &["--resume", "--frames", "6"]);
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        log.contains("checkpoint_0004") && log.contains("truncated"),
        "{log}"
    );
    assert!(log.contains("checkpoint_0003.firnckpt (frame 3"), "{log}");

    let reference = dir.join("reference");
    run(&scene, &reference, &["--frames", "6"]);
    assert!(ply(&out, 6) == ply(&reference, 6));

    // Resuming to a frame the run already passed does nothing, and says so.
    let o = run(&scene, &out, &["--resume", "--frames", "5"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("nothing to do"));
    assert!(ply(&out, 6) == ply(&reference, 6));

    // A different scene is refused, naming the scene the directory holds (run.toml).
    let edited = dir.join("edited.toml");
    std::fs::write(&edited, DAM.replace("fps = 400", "fps = 200")).unwrap();
    let o = firn()
        .args([
            "run",
            edited.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--resume", "--frames", "8"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("dam.toml") && e.contains("resume it with its own scene"),
        "{e}"
    );
}

#[test]
fn log_json_prints_one_line_per_frame_and_render_makes_a_contact_sheet() {
    let dir = tempdir("ckpt-json");
    let scene = dir.join("dam.toml");
    std::fs::write(&scene, DAM).unwrap();
    let out = dir.join("run");
    let o = run(&scene, &out, &["--frames", "5", "--log-json"]);
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 6);
    for (k, l) in lines.iter().enumerate() {
        assert_eq!(l["frame"], k as u64);
        assert!((l["time"].as_f64().unwrap() - k as f64 / 400.0).abs() < 1e-12);
        for f in l["files"].as_array().unwrap() {
            assert!(Path::new(f.as_str().unwrap()).exists(), "{f}");
        }
        if k > 0 {
            assert!(l["substeps"].as_u64().unwrap() >= 1);
            assert!(l["particle_steps_per_s"].as_f64().unwrap() > 0.0);
        }
    }
    assert!(
        lines[5]["files"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f.as_str().unwrap().ends_with("checkpoint_0005.firnckpt")),
        "the last frame writes a checkpoint"
    );

    let st = firn()
        .args([
            "render",
            out.to_str().unwrap(),
            "--count",
            "4",
            "--columns",
            "2",
        ])
        .args(["--width", "100"])
        .status()
        .unwrap();
    assert!(st.success());
    let sheet = firn::io::read_png(&out.join("contact_sheet.png")).unwrap();
    assert_eq!((sheet.width, sheet.height), (200, 150));
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = firn()
        .args(["render", empty.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no preview"));
}
