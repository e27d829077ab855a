//! Helpers of the distributed-run tests: a 2D pour scene with an emitter and a moving
//! collider, `firn run` on in-process ranks, and a walk over an output directory.
// reason: each test binary includes this module and uses only some of its helpers.
#![allow(dead_code)]

use firn::mpi::local;
use std::path::Path;

/// Water, emitted sand and a moving sphere in 2D: crosses rank boundaries on every count.
pub const POUR_2D: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
walls = "sticky"
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.1, 0.05]
max = [0.9, 0.3]
[[body]]
name = "sand"
preset = "sand"
[[emitter]]
body = "sand"
min = [0.3, 0.6]
max = [0.7, 0.65]
flow_rate = 0.05
velocity = [0.0, -2.0]
[[collider]]
velocity = [0.5, 0.0]
[collider.shape]
type = "sphere"
centre = [0.3, 0.45]
radius = 0.06
"#;

/// Options of a quiet one-thread run of `frames` frames with a checkpoint every frame.
pub fn options(scene: &Path, out: &Path, frames: u32, resume: bool) -> firn::run::RunOptions {
    firn::run::RunOptions {
        frames: Some(frames),
        threads: 1,
        quiet: true,
        resume,
        checkpoint_every: Some(1),
        ..firn::run::RunOptions::new(Some(scene.to_path_buf()), out.to_path_buf())
    }
}

/// `firn run` on `ranks` in-process ranks; every rank must succeed.
pub fn run_ranks(ranks: usize, scene: &Path, out: &Path, frames: u32, resume: bool) {
    run_ranks_with(ranks, options(scene, out, frames, resume));
}

/// `firn run` with `opts` on `ranks` in-process ranks; every rank must succeed.
pub fn run_ranks_with(ranks: usize, opts: firn::run::RunOptions) {
    for (rank, r) in local::run(ranks, |c| firn::run::run_with(&opts, Some(Box::new(c))))
        .into_iter()
        .enumerate()
    {
        r.unwrap()
            .unwrap_or_else(|e| panic!("rank {rank} of {ranks}: {e}"));
    }
}

/// Every file under `d`, recursively.
pub fn walk(d: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(d).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
