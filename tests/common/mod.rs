//! Helpers the end-to-end tests share: the `firn` binary, a fresh scratch directory, and a
//! quiet two-thread `firn run` that must succeed.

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
