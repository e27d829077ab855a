//! Helpers the end-to-end tests share: the `firn` binary, a fresh scratch directory, and a
//! quiet two-thread `firn run` that must succeed.

pub mod ranks;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `firn` binary under test.
pub fn firn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_firn"))
}

/// An empty directory `firn-NAME-PID` under the system's temp dir.
pub fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("firn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `firn run SCENE --out OUT --quiet --threads 2 EXTRA...`, asserted to succeed.
// reason: each test binary includes this module and uses only some of its helpers.
#[allow(dead_code)]
pub fn run(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = firn()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--threads", "2"])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "firn run {extra:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// A small 2D jelly disc, three frames: fast end-to-end runs.
// reason: each test binary includes this module and uses only some of its helpers.
#[allow(dead_code)]
pub const SMALL: &str = r#"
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
