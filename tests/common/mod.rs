//! Helpers the end-to-end tests share: the `firn` binary, a fresh scratch directory, and a
//! quiet two-thread `firn run` that must succeed.

pub mod ranks;

use std::path::Path;
use std::process::{Command, Output};

/// The `firn` binary under test.
pub fn firn() -> Command {
    Command::new(env!("CARGO_BIN_EXE_firn"))
}

/// A fresh, empty scratch directory `firn-NAME-*` under the system's temp dir: removed when it
/// drops, unless the test is failing (a panic is unwinding), when it is kept for a look at
/// what the run wrote and its path is printed.
pub struct Scratch(Option<tempfile::TempDir>);

impl Scratch {
    /// The directory.
    pub fn path(&self) -> &Path {
        self.0.as_ref().map_or(Path::new(""), |d| d.path())
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.path()
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.path().as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking()
            && let Some(d) = self.0.take()
        {
            eprintln!("kept the failing test's directory {}", d.keep().display());
        }
    }
}

/// A new [`Scratch`] directory named after `name`.
pub fn tempdir(name: &str) -> Scratch {
    let d = tempfile::Builder::new()
        .prefix(&format!("firn-{name}-"))
        .tempdir()
        .unwrap_or_else(|e| panic!("cannot create a scratch directory for {name}: {e}"));
    Scratch(Some(d))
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
