//! Reads of scene meshes and checkpoints are bounded, and the thread count is too.

mod common;
use common::{firn, run, tempdir};
use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

const SMALL: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.03125
[sim]
fps = 24
frames = 3
[[body]]
name = "jelly"
[body.material]
model = "fixed-corotated"
youngs_modulus = 1e4
poisson_ratio = 0.3
density = 1000.0
[body.shape]
type = "sphere"
centre = [0.5, 0.6]
radius = 0.15
"#;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Frames `0..=last` of `out` are all there and read back, and nothing half-written is left.
fn assert_frames_intact(out: &Path, last: u32) {
    for f in 0..=last {
        firn::io::read_ply(&out.join(format!("particles_{f:04}.ply")))
            .unwrap_or_else(|e| panic!("frame {f}: {e}"));
        firn::io::read_png(&out.join(format!("preview_{f:04}.png")))
            .unwrap_or_else(|e| panic!("frame {f}: {e}"));
        assert!(
            out.join(format!("volume_{f:04}.vdb")).is_file(),
            "frame {f}"
        );
    }
    for dir in [out.to_path_buf(), out.join("checkpoint")] {
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.contains(".tmp-"), "stray temporary file {name}");
        }
    }
}

#[test]
fn too_many_threads_are_refused_by_every_subcommand_that_starts_them() {
    let cores = std::thread::available_parallelism().unwrap().get();
    let dir = tempdir("threads");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("out");
    let too_many = (4 * cores + 1).to_string();
    for args in [
        vec![
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        vec!["bench", "--case", "fluid-2d-262k", "--steps", "1"],
        vec!["validate", "zero-stress-at-rest"],
    ] {
        let t0 = Instant::now();
        let o = firn()
            .args(&args)
            .args(["--threads", &too_many])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.contains(&format!("--threads {too_many}")), "{err}");
        assert!(err.contains(&format!("{cores} cores found")), "{err}");
        assert!(err.contains(&format!("at most {}", 4 * cores)), "{err}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{args:?}");
    }
    assert!(!out.exists(), "a refused run created its output directory");
    // The most accepted, and 0 (one per core), still run.
    for (threads, out) in [((4 * cores).to_string(), "most"), ("0".to_string(), "zero")] {
        let o = firn()
            .args(["run", scene.to_str().unwrap(), "--quiet", "--out"])
            .arg(dir.join(out))
            .args(["--threads", &threads])
            .output()
            .unwrap();
        assert!(o.status.success(), "--threads {threads}: {}", stderr(&o));
    }
}

#[test]
fn a_mesh_that_is_a_device_is_refused_at_once() {
    let dir = tempdir("mesh-dev");
    let scene = dir.join("mesh.toml");
    std::fs::write(
        &scene,
        r#"
dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
dx = 0.05
[[body]]
name = "blob"
preset = "water"
[body.shape]
type = "mesh"
path = "/dev/zero"
"#,
    )
    .unwrap();
    let t0 = Instant::now();
    let o = firn()
        .args(["info", scene.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(t0.elapsed() < Duration::from_secs(10));
    let err = stderr(&o);
    assert!(
        err.contains("/dev/zero") && err.contains("not a regular file"),
        "{err}"
    );
    assert!(err.contains("mesh.toml:"), "{err}");
}

#[cfg(unix)]
#[test]
fn a_checkpoint_linked_to_a_device_is_skipped_on_resume() {
    let dir = tempdir("ckpt-dev");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL.replace("frames = 3", "frames = 2")).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &["--checkpoint-every", "1"]);
    let newest = firn::checkpoint::checkpoint_path(&out, 2);
    std::fs::remove_file(&newest).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &newest).unwrap();
    let t0 = Instant::now();
    let o = run(&scene, &out, &["--resume", "--frames", "3"]);
    assert!(t0.elapsed() < Duration::from_secs(10));
    let err = stderr(&o);
    assert!(
        err.contains(&format!(
            "skipping checkpoint {}: not a regular file",
            newest.display()
        )),
        "{err}"
    );
    assert!(err.contains("checkpoint_0001.firnckpt (frame 1"), "{err}");
    assert_frames_intact(&out, 3);
}
