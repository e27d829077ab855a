//! The output directory is held by one run at a time, reads of scene meshes and checkpoints
//! are bounded, and failures name what failed and what is on disk.

mod common;
use common::{SMALL, firn, run, tempdir};
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

const LOCK: &str = ".firn.lock";

/// `firn run SCENE --out OUT --quiet --threads 1 EXTRA...`, whatever its outcome.
fn try_run(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    firn()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--quiet", "--threads", "1"])
        .args(extra)
        .output()
        .unwrap()
}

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
fn runs_into_a_held_directory_are_refused_and_the_holder_completes_intact() {
    let dir = tempdir("lock-held");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL.replace("frames = 3", "frames = 60")).unwrap();
    let out = dir.join("conc");
    let mut first = firn()
        .args(["run", scene.to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--quiet", "--threads", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while std::fs::read_to_string(out.join(LOCK)).map_or(true, |t| !t.contains("pid")) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no lock file");
        std::thread::sleep(Duration::from_millis(5));
    }
    // Five more runs into the same directory, as a farm that starts them too close together.
    let others: Vec<_> = (0..5)
        .map(|_| {
            firn()
                .args(["run", scene.to_str().unwrap(), "--out"])
                .arg(&out)
                .args(["--quiet", "--threads", "1"])
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for o in others {
        let o = o.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(
            first.try_wait().unwrap().is_none(),
            "the first run ended before the others were refused: the test proves nothing"
        );
        assert!(err.contains(&out.display().to_string()), "{err}");
        assert!(err.contains("in use by another firn process"), "{err}");
        assert!(err.contains(&format!("pid {}", first.id())), "{err}");
        assert!(err.contains("host ") && err.contains("started "), "{err}");
        assert!(
            err.contains("wait for it") && err.contains("--out"),
            "{err}"
        );
    }
    let o = first.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_frames_intact(&out, 60);
    assert!(!out.join(LOCK).exists(), "the lock file outlived its run");
}

#[test]
fn a_lock_file_left_by_a_dead_process_is_taken_over() {
    let dir = tempdir("lock-stale");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join(LOCK),
        "pid = 4000000\nhost = \"deadhost\"\nstarted = \"2020-01-01 00:00:00 UTC\"\n\
         command = \"firn run scene.toml\"\n",
    )
    .unwrap();
    let o = run(&scene, &out, &[]);
    let err = stderr(&o);
    assert!(err.contains("taking over"), "{err}");
    assert!(err.contains("pid 4000000 on host deadhost"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert_frames_intact(&out, 3);
    assert!(!out.join(LOCK).exists());
}

#[test]
fn the_lock_file_is_gone_after_a_normal_and_after_a_failed_run() {
    let dir = tempdir("lock-gone");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("ok");
    run(&scene, &out, &[]);
    assert!(!out.join(LOCK).exists());
    let bad = dir.join("diverge.toml");
    std::fs::write(
        &bad,
        SMALL.replace("frames = 3", "frames = 10\nmax_speed = 0.6"),
    )
    .unwrap();
    let out = dir.join("failed");
    let o = try_run(&bad, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("diverged"), "{}", stderr(&o));
    assert!(!out.join(LOCK).exists());
}

#[test]
fn distributed_ranks_all_fail_with_rank_0s_message_in_a_held_directory() {
    let dir = tempdir("lock-ranks");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A lock of this process's own: the in-process ranks open the file anew and are refused.
    let held = firn::lock::OutLock::acquire(&out).unwrap();
    let opts = firn::run::RunOptions {
        threads: 1,
        quiet: true,
        ..firn::run::RunOptions::new(Some(scene), out.clone())
    };
    let results = firn::mpi::local::run(3, |c| {
        firn::run::run_with(&opts, Some(Box::new(c))).map(|_| ())
    });
    let messages: Vec<String> = results
        .into_iter()
        .map(|r| r.unwrap().unwrap_err().to_string())
        .collect();
    assert!(
        messages[0].contains("in use by another firn process"),
        "{messages:?}"
    );
    assert!(messages.iter().all(|m| *m == messages[0]), "{messages:?}");
    assert!(!out.join("particles_0000.ply").exists());
    drop(held);
}

#[test]
fn a_merge_into_a_held_directory_is_refused() {
    let dir = tempdir("lock-merge");
    std::fs::write(dir.join("particles_0001.parts"), b"{}").unwrap();
    let held = firn::lock::OutLock::acquire(&dir).unwrap();
    let o = firn().arg("merge").arg(&dir).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("in use by another firn process"), "{err}");
    assert!(
        err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    assert!(dir.join("particles_0001.parts").exists());
    drop(held);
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

#[test]
fn an_output_that_cannot_be_created_names_the_path_and_the_reason() {
    let dir = tempdir("out-unwritable");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    // A file where the checkpoint directory belongs (permissions do not matter here).
    let out = dir.join("blocked");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("checkpoint"), b"").unwrap();
    let o = try_run(&scene, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    let want = format!(
        "cannot create directory {}: ",
        out.join("checkpoint").display()
    );
    assert!(stderr(&o).contains(&want), "{}", stderr(&o));
    assert!(!out.join(LOCK).exists());
    // A read-only output directory (which permissions do not stop root from writing into).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let out = dir.join("read-only");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o555)).unwrap();
        if std::fs::write(out.join("probe"), b"").is_ok() {
            eprintln!("skipped the read-only directory: permissions do not bite (root)");
            return;
        }
        let o = try_run(&scene, &out, &[]);
        assert_eq!(o.status.code(), Some(1));
        let err = stderr(&o);
        let want = format!("cannot create the lock file {}: ", out.join(LOCK).display());
        assert!(
            err.contains(&want) && err.contains("ermission denied"),
            "{err}"
        );
    }
}

#[test]
fn a_write_that_fails_mid_run_says_which_frames_are_complete() {
    let dir = tempdir("write-fails");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("out");
    // A directory where frame 2's preview goes: its rename fails after frame 1 and checkpoint 1.
    let blocker = out.join("preview_0002.png");
    std::fs::create_dir_all(&blocker).unwrap();
    let o = try_run(&scene, &out, &["--checkpoint-every", "1"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains(&blocker.display().to_string()), "{err}");
    let written = format!(
        "frames 0..=1 are written in {}; the newest checkpoint is frame 1; rerun with \
         --resume",
        out.display()
    );
    assert!(err.contains(&written), "{err}");
    assert!(!out.join(LOCK).exists());
    // The checkpoint of frame 2 fails after the frame's files.
    std::fs::remove_dir(&blocker).unwrap();
    let blocker = firn::checkpoint::checkpoint_path(&out, 2);
    std::fs::create_dir_all(&blocker).unwrap();
    let o = try_run(&scene, &out, &["--checkpoint-every", "1", "--resume"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains(&blocker.display().to_string()), "{err}");
    let written = format!(
        "frames 0..=2 are written in {}; the newest checkpoint is frame 1",
        out.display()
    );
    assert!(err.contains(&written), "{err}");
    // As the message says: --resume continues.
    std::fs::remove_dir(&blocker).unwrap();
    run(&scene, &out, &["--checkpoint-every", "1", "--resume"]);
    assert_frames_intact(&out, 3);
    let none = firn::out_dir::Written::default().describe(Path::new("d"));
    assert_eq!(
        none,
        "no frame is complete in d; there is no checkpoint yet; a rerun starts from frame 0"
    );
}
