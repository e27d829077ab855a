//! The `firn` binary end to end: run writes frames, failures keep frames, info and bench print
//! what scripts rely on.

mod common;
use common::{SMALL, firn, run, tempdir};

#[test]
fn run_writes_ply_and_png_per_frame() {
    let dir = tempdir("test-run");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    for f in 0..=3 {
        let ply = firn::io::read_ply(&out.join(format!("particles_{f:04}.ply"))).unwrap();
        assert!(ply.count > 100);
        let png = std::fs::read(out.join(format!("preview_{f:04}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
    // The body fell: the mean height of the last frame is below the first.
    let mean_y = |f: u32| {
        let p = firn::io::read_ply(&out.join(format!("particles_{f:04}.ply"))).unwrap();
        let y = p.column("y").unwrap();
        y.iter().sum::<f64>() / y.len() as f64
    };
    assert!(mean_y(3) < mean_y(0) - 0.01);
    // Nothing half-written is left behind.
    assert!(
        std::fs::read_dir(&out).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp"))
    );
}

#[test]
fn a_diverging_run_fails_with_step_and_keeps_finished_frames() {
    let dir = tempdir("test-diverge");
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        SMALL.replace("frames = 3", "frames = 10\nmax_speed = 0.6"),
    )
    .unwrap();
    let out = dir.join("out");
    let o = firn()
        .args([
            "run",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("diverged at step"), "{err}");
    assert!(err.contains("jelly"), "{err}");
    assert!(err.contains("runaway"), "{err}");
    // Frames before the failure are complete and readable.
    assert!(firn::io::read_ply(&out.join("particles_0000.ply")).is_ok());
    assert!(firn::io::read_ply(&out.join("particles_0001.ply")).is_ok());
}

#[test]
fn a_bad_scene_file_is_an_error_not_a_panic() {
    let dir = tempdir("test-bad");
    let scene = dir.join("bad.toml");
    std::fs::write(&scene, SMALL.replace("density = 1000.0", "density = -1.0")).unwrap();
    let o = firn()
        .args(["info", scene.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(err.contains("density"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let o = firn()
        .args(["info", "/nonexistent/scene.toml"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/scene.toml"));
}

#[test]
fn info_summarises_a_scene_as_json() {
    let dir = tempdir("test-info");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let o = firn()
        .args(["info", scene.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["dim"], 2);
    assert!(v["particles"].as_u64().unwrap() > 100);
    assert!(v["active_blocks"].as_u64().unwrap() > 0);
    assert!(v["stable_dt"].as_f64().unwrap() > 0.0);
    assert!(v["estimated_bytes"].as_u64().unwrap() > 0);
    // The run time from timed steps of this scene: the plan's particle-steps at that rate.
    let e = &v["estimate"];
    let rate = e["particle_steps_per_s"].as_f64().unwrap();
    assert!(rate > 0.0 && e["steps"].as_u64().unwrap() >= 1, "{e}");
    let work = v["plan"]["particle_steps"].as_f64().unwrap();
    let wall = e["wall_s"].as_f64().unwrap();
    assert!((wall * rate / work - 1.0).abs() < 1e-9, "{e}");
}

#[test]
fn bench_prints_one_json_line_with_the_contract_keys() {
    let o = firn()
        .args([
            "bench",
            "--case",
            "fluid-2d-262k",
            "--steps",
            "2",
            "--threads",
            "2",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    for key in [
        "case",
        "dim",
        "material",
        "particles",
        "dx",
        "active_blocks",
        "threads",
        "steps",
        "start_s",
        "ms_per_step",
        "particle_steps_per_s",
        "peak_rss_bytes",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["threads"], 2);
    assert!(v["particle_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["start_s"].as_f64().unwrap() > 0.0);
    let o = firn().args(["bench", "--case", "nope"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("fluid-1m"));
}

#[test]
fn bench_scaling_alternates_two_thread_counts_in_one_run() {
    let o = firn()
        .args([
            "bench",
            "--case",
            "fluid-131k",
            "--steps",
            "1",
            "--scaling",
            "1,2",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
    assert_eq!(v["threads"], serde_json::json!([1, 2]));
    assert!(v["speedup"].as_f64().unwrap() > 0.0, "{v}");
    for bad in ["1", "1,2,3"] {
        let o = firn()
            .args(["bench", "--case", "fluid-131k", "--scaling", bad])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "--scaling {bad}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("two thread counts"));
    }
}

#[test]
fn bench_versus_times_cases_round_by_round_in_one_run() {
    let o = firn()
        .args(["bench", "--versus", "fluid-131k,corotated-131k"])
        .args(["--steps", "2", "--threads", "1", "--lanes", "scalar"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
    assert_eq!(
        (v["threads"].as_u64(), v["rounds"].as_u64()),
        (Some(1), Some(2))
    );
    let cases = v["cases"].as_array().unwrap();
    let names: Vec<_> = cases.iter().map(|c| c["case"].as_str().unwrap()).collect();
    assert_eq!(names, ["fluid-131k", "corotated-131k"]);
    assert_eq!(cases[0]["vs_first"].as_f64(), Some(1.0));
    assert!(cases[1]["vs_first"].as_f64().unwrap() > 0.0, "{v}");
    for (args, says) in [
        (&["--versus", "fluid-131k"][..], "two or more cases"),
        (
            &["--versus", "fluid-131k,nope"][..],
            "unknown bench case `nope`",
        ),
        (
            &["--versus", "fluid-131k,fluid-131k", "--case", "fluid-131k"][..],
            "cannot be used",
        ),
    ] {
        let o = firn().arg("bench").args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn bench_sweep_runs_each_case_in_its_own_process_and_charts_them() {
    let dir = tempdir("bench-sweep");
    let out = dir.join("sweep");
    let o = firn()
        .args(["bench", "--sweep", "--cases", "fluid-131k,corotated-131k"])
        .args(["--steps", "1", "--threads", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert_eq!((rows[0][0], rows[1][0]), ("fluid-131k", "corotated-131k"));
    // Each case's own peak: the corotated cube holds a 3x3 F and a quaternion more per
    // particle than the fluid's J, so it must not report the same (a shared process would).
    let per = |r: &Vec<&str>| r[10].parse::<f64>().unwrap();
    assert!(per(&rows[1]) > per(&rows[0]) + 40.0, "{csv}");
    for f in ["sweep.json", "sweep_throughput.png", "sweep_memory.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // An unknown case is refused before any runs.
    let o = firn()
        .args(["bench", "--sweep", "--cases", "fluid-1m,nope", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`nope`"));
}

#[test]
fn validate_prints_pass_for_a_case() {
    let o = firn()
        .args(["validate", "zero-stress-at-rest", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pass"], true);
}

#[test]
fn partition_plans_a_scene_and_refuses_zero_ranks() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/mpi_check.toml");
    let o = firn()
        .args(["partition", scene, "--ranks", "4", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["ranks"], 4);
    assert_eq!(v["per_rank"].as_array().unwrap().len(), 4);
    let particles: u64 = v["per_rank"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["particles"].as_u64().unwrap())
        .sum();
    assert_eq!(Some(particles), v["particles"].as_u64());
    assert!(v["ghost_blocks"].as_u64().unwrap() > 0);
    assert!(v["imbalance"].as_f64().unwrap() < 1.1);
    let text = firn()
        .args(["partition", scene, "--ranks", "4"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&text.stdout).contains("halo on InfiniBand"));
    let o = firn()
        .args(["partition", scene, "--ranks", "0"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least one rank"));
}

/// A run coloured by speed, with its previews turned into an animation and a contact sheet.
#[test]
fn render_animates_every_preview_in_frame_order_and_stamps_the_sheet() {
    use firn::io::{FrameStamp, Rgb8Image, read_png_with_text};
    let dir = tempdir("render-animate");
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        format!("{SMALL}\n[output]\npreview_colour = \"speed\"\n"),
    )
    .unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);
    let previews: Vec<(Rgb8Image, Option<FrameStamp>)> = (0..=3)
        .map(|f| {
            let (img, text) = read_png_with_text(&out.join(format!("preview_{f:04}.png"))).unwrap();
            (img, FrameStamp::from_png_text(&text))
        })
        .collect();
    for (f, (img, stamp)) in previews.iter().enumerate() {
        let stamp = stamp.expect("the preview records its frame and time");
        assert_eq!(stamp.frame, f as u32);
        assert!(
            (stamp.time.unwrap() - f as f64 / 24.0).abs() < 1e-9,
            "{stamp:?}"
        );
        // The speed legend's colour bar: both ends of viridis, bottom right.
        let has = |c: [u8; 3]| {
            (img.height / 2..img.height)
                .any(|y| (img.width / 2..img.width).any(|x| img.pixel(x, y) == c))
        };
        assert!(
            has(firn::io::viridis(0.0)) && has(firn::io::viridis(1.0)),
            "frame {f}: no legend"
        );
    }

    let o = firn()
        .args(["render", out.to_str().unwrap(), "--animate", "--fps", "10"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(out.join("animation.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .unwrap();
    assert_eq!(reader.info().animation_control.unwrap().num_frames, 4);
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let mut decoded = 0;
    while let Ok(info) = reader.next_frame(&mut buf) {
        let (img, _) = &previews[decoded];
        assert_eq!((info.width, info.height), (img.width, img.height));
        assert_eq!(
            &buf[..info.buffer_size()],
            &img.pixels[..],
            "frame {decoded}"
        );
        decoded += 1;
    }
    assert_eq!(decoded, 4);

    // Every tile of the contact sheet is its preview, shrunk, with its frame and time stamped.
    let sheet_path = dir.join("sheet.png");
    let st = firn()
        .args([
            "render",
            out.to_str().unwrap(),
            "--width",
            "160",
            "--columns",
            "4",
        ])
        .args(["--out", sheet_path.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    let sheet = firn::io::read_png(&sheet_path).unwrap();
    for (f, (img, stamp)) in previews.iter().enumerate() {
        let mut tile = img.shrunk_to(160);
        stamp.unwrap().draw(&mut tile);
        assert_ne!(tile, img.shrunk_to(160));
        for y in 0..tile.height {
            for x in 0..tile.width {
                assert_eq!(
                    sheet.pixel(f as u32 * 160 + x, y),
                    tile.pixel(x, y),
                    "tile {f}"
                );
            }
        }
    }

    // A frame missing in the middle, or one that is no PNG, is named.
    let fail = |what: &str| {
        let o = firn()
            .args(["render", out.to_str().unwrap(), "--animate"])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{what}");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let p2 = out.join("preview_0002.png");
    std::fs::write(&p2, b"not a png").unwrap();
    let e = fail("garbage");
    assert!(e.contains("preview_0002.png"), "{e}");
    std::fs::remove_file(&p2).unwrap();
    let e = fail("missing");
    assert!(
        e.contains("preview_0002.png is missing") && e.contains("from 0 to 3"),
        "{e}"
    );
}

#[test]
fn a_run_without_a_terminal_prints_a_line_per_frame_and_quiet_keeps_the_summary() {
    let dir = tempdir("progress");
    let scene = dir.join("small.toml");
    std::fs::write(&scene, SMALL).unwrap();
    let run = |quiet: bool| {
        let mut c = firn();
        c.args(["run", scene.to_str().unwrap(), "--out"])
            .arg(dir.join("out"))
            .args(["--threads", "2"]);
        if quiet {
            c.arg("--quiet");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stderr).unwrap()
    };
    // stderr is a pipe here, as under nohup or a render farm's log.
    let log = run(false);
    let frames: Vec<&str> = log.lines().filter(|l| l.starts_with("frame ")).collect();
    assert_eq!(frames.len(), 3, "{log}");
    for (k, line) in frames.iter().enumerate() {
        assert!(
            line.starts_with(&format!("frame {}/3  t = ", k + 1)),
            "{line}"
        );
        for word in ["substeps", "particle-steps/s", "elapsed", "eta"] {
            assert!(line.contains(word), "{line}");
        }
    }
    let quiet = run(true);
    assert!(!quiet.contains("frame "), "{quiet}");
    assert_eq!(quiet.lines().count(), 1, "{quiet}");
    assert!(quiet.starts_with("wrote 4 frames of "), "{quiet}");
}

#[test]
fn a_run_into_another_scenes_frames_is_refused_unless_forced() {
    let dir = tempdir("other-scene");
    let (a, b) = (dir.join("a.toml"), dir.join("b.toml"));
    std::fs::write(&a, SMALL).unwrap();
    std::fs::write(&b, SMALL.replace("radius = 0.15", "radius = 0.1")).unwrap();
    let out = dir.join("out");
    run(&a, &out, &["--frames", "1"]);
    // The same scene again (a rerun) is welcome.
    run(&a, &out, &["--frames", "2"]);
    let o = firn()
        .args(["run", b.to_str().unwrap(), "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("a.toml") && e.contains("--force"), "{e}");
    let before = std::fs::read(out.join("particles_0001.ply")).unwrap();
    run(&b, &out, &["--frames", "1", "--force"]);
    assert!(
        !out.join("particles_0002.ply").exists(),
        "frame 2 of the other scene is removed"
    );
    assert!(std::fs::read(out.join("particles_0001.ply")).unwrap() != before);
}

#[test]
fn frames_on_the_command_line_follow_the_scenes_rule() {
    for bad in ["-1", "2000000"] {
        let o = firn().args(["run", "--frames", bad]).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(e.contains("0 ..= 1000000 frames (as sim.frames)"), "{e}");
        assert!(!e.contains("-- -1"), "no hint that does not work: {e}");
    }
}

#[test]
fn validate_lists_its_cases_and_counts_several() {
    let o = firn().args(["validate", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    for case in firn::validate::CASES {
        assert!(help.contains(case), "{case} missing from: {help}");
    }
    let o = firn()
        .args(["validate", "zero-stress-at-rest", "rigid-translation"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    assert_eq!(out.lines().last(), Some("2 passed, 0 failed"), "{out}");
}

#[test]
fn info_reports_what_an_emitter_adds() {
    let o = firn()
        .args([
            "info",
            concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/sand_pour_2d.toml"),
        ])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    let line = out.lines().find(|l| l.starts_with("emitter 0")).unwrap();
    assert!(
        line.contains("fills `sand`") && line.contains("m^2/s"),
        "{line}"
    );
    assert!(line.contains("particles ("), "{line}");
    let p = out.lines().find(|l| l.starts_with("particles")).unwrap();
    assert!(p.contains("once the emitters stop"), "{p}");
}
