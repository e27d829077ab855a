//! `firn study`: the list, a refused name, and one quick run end to end (files, the `--json`
//! line, a progress line per point on a non-terminal stderr).

use std::process::Command;

fn firn(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_firn"))
        .args(args)
        .output()
        .expect("firn runs")
}

#[test]
fn list_names_every_study_and_an_unknown_one_is_refused() {
    let out = firn(&["study", "--list"]);
    assert!(out.status.success());
    let list = String::from_utf8_lossy(&out.stdout);
    assert!(list.starts_with("convergence "), "{list}");
    assert!(list.contains("\npareto "), "{list}");
    assert!(list.contains("\nenergy "), "{list}");
    assert!(list.lines().any(|l| l.starts_with("stability ")), "{list}");
    let stray = firn(&["study", "pareto", "scenes/dam_break_2d.toml"]);
    assert_eq!(stray.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&stray.stderr).contains("belong to `firn study advise`"));
    let out = firn(&["study", "no-such-study"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("convergence"));
}

/// `firn study NAME --quick --out DIR --threads 2 --json` into a fresh directory of the test's
/// temporary space: it succeeds and prints one JSON line naming the study. Returns the line,
/// stderr and the directory.
fn quick_json(name: &str, dir_name: &str) -> (serde_json::Value, String, std::path::PathBuf) {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(dir_name);
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("a UTF-8 path");
    let out = firn(&[
        "study",
        name,
        "--quick",
        "--out",
        d,
        "--threads",
        "2",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let line: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    assert_eq!(line["study"], name);
    (line, stderr, dir)
}

#[test]
fn quick_convergence_writes_its_files_and_one_json_line() {
    let (line, stderr, dir) = quick_json("convergence", "cli-study-quick");
    let fits = line["fits"].as_array().expect("fits");
    // The three bars (fixed-free, free-free, clamped) for every kernel and transfer, and the
    // manufactured solution's quadratic MLS.
    assert_eq!(fits.len(), 19);
    for f in fits {
        for key in ["problem", "kernel", "transfer"] {
            assert!(f[key].is_string(), "{f}");
        }
        assert!(f["order"].is_f64(), "{f}");
    }
    let points = std::fs::read_to_string(dir.join("points.csv")).expect("points.csv");
    let rows = points.lines().count() - 1;
    let progress = stderr.lines().filter(|l| l.starts_with('[')).count();
    assert_eq!(progress, rows, "one progress line per point:\n{stderr}");
    assert!(
        stderr.contains(&format!("[{rows}/{rows}] hydrostatic-column")),
        "{stderr}"
    );
    for f in [
        "points.json",
        "summary.md",
        "convergence_period.png",
        "convergence_period.svg",
        "convergence_period_free.png",
        "convergence_period_free.svg",
        "convergence_period_clamped.png",
        "convergence_period_clamped.svg",
        "convergence_amplitude.png",
        "convergence_amplitude.svg",
        "convergence_ppc.png",
        "convergence_ppc.svg",
        "convergence_mms.png",
        "convergence_mms.svg",
        "convergence_runout.png",
        "convergence_runout.svg",
        "convergence_hydrostatic.png",
        "convergence_hydrostatic.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
}

/// `firn study energy --quick --json` (about 4 s): one JSON line with the loss of every run,
/// and the time histories' file beside the points.
#[test]
fn quick_energy_prints_one_line_of_losses() {
    let (line, _, dir) = quick_json("energy", "cli-study-energy");
    let losses = line["losses"].as_array().expect("losses");
    let points = std::fs::read_to_string(dir.join("points.csv")).expect("points.csv");
    assert_eq!(losses.len(), points.lines().count() - 1);
    for l in losses {
        for key in ["problem", "transfer"] {
            assert!(l[key].is_string(), "{l}");
        }
        let loss = l["energy_loss"].as_f64().expect("a loss");
        assert!(loss > 0.0 && loss < 1.0, "{l}");
    }
    for problem in ["elastic-collision", "dam-break"] {
        assert!(losses.iter().any(|l| l["problem"] == problem), "{problem}");
    }
    assert!(dir.join("energy_history.csv").is_file());
}

/// `firn study advise SCENE --tolerance T --json --out FILE` on a shipped scene: the JSON line
/// and the adjusted scene it wrote (which must itself be a valid scene).
fn advise(scene: &str, tolerance: &str, name: &str) -> (serde_json::Value, String) {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let o = out.to_str().expect("a UTF-8 path");
    let run = firn(&[
        "study",
        "advise",
        scene,
        "--tolerance",
        tolerance,
        "--json",
        "--out",
        o,
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    let line: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&run.stdout).trim()).expect("JSON");
    let info = firn(&["info", o]);
    assert!(
        info.status.success(),
        "the adjusted scene is valid: {}",
        String::from_utf8_lossy(&info.stderr)
    );
    let text = std::fs::read_to_string(&out).expect("the adjusted scene");
    (line, text)
}

fn number(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

/// A loose tolerance gives settings no more expensive than the scene's own: the committed
/// study expects the dam break's 73 cells across the column to be 10 times more accurate than
/// 50% asks.
#[test]
fn advise_with_a_loose_tolerance_costs_no_more_than_the_scene() {
    let (line, text) = advise("scenes/dam_break_2d.toml", "50%", "advise-loose.toml");
    let bodies = line["bodies"].as_array().expect("bodies");
    assert_eq!(bodies.len(), 1);
    let a = &bodies[0]["advice"];
    assert_eq!(a["problem"], "dam-break");
    assert!(number(&a["cost_ratio"]) <= 1.0, "{a}");
    assert!(number(&line["dx"]) >= 0.0078125, "{line}");
    assert!(
        text.contains(&format!("dx = {}", number(&line["dx"]))),
        "{text}"
    );
}

/// A tight tolerance gives settings the study measured to meet it, with the point as evidence;
/// the written scene has the proposed dx and scheme.
#[test]
fn advise_with_a_tight_tolerance_proposes_a_point_measured_to_meet_it() {
    let (line, text) = advise("scenes/dam_break_2d.toml", "2%", "advise-tight.toml");
    let a = &line["bodies"][0]["advice"];
    let p = &a["evidence"];
    assert!(p.is_object(), "a study point as evidence: {a}");
    let measured = number(&p["errors"]["front"]);
    assert!(measured <= 0.02, "{p}");
    assert!(p["ppc"].as_u64().expect("ppc") >= 2);
    let length = number(&line["bodies"][0]["length"]);
    let dx = number(&line["dx"]);
    assert!(
        length / dx >= number(&p["cells"]),
        "at least the measured cells"
    );
    for key in ["kernel", "transfer"] {
        let v = line[key].as_str().expect("a name");
        assert!(text.contains(&format!("{key} = \"{v}\"")), "{text}");
    }
}

#[test]
fn advise_refuses_what_no_study_covers_or_can_meet() {
    // A von Mises metal: no study measures it.
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-advise-metal");
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let scene = dir.join("metal.toml");
    std::fs::write(
        &scene,
        "dim = 2\n[domain]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\ndx = 0.015625\n\
         [sim]\nframes = 1\n[[body]]\nname = \"plate\"\npreset = \"metal\"\n\
         [body.shape]\ntype = \"box\"\nmin = [0.3, 0.3]\nmax = [0.7, 0.4]\n",
    )
    .expect("the scene is written");
    let metal = firn(&[
        "study",
        "advise",
        scene.to_str().expect("a UTF-8 path"),
        "--tolerance",
        "5%",
        "--out",
        "/dev/null",
    ]);
    assert!(!metal.status.success());
    let e = String::from_utf8_lossy(&metal.stderr);
    assert!(
        e.contains("no study covers") && e.contains("von-mises"),
        "{e}"
    );
    let tight = firn(&[
        "study",
        "advise",
        "scenes/dam_break_2d.toml",
        "--tolerance",
        "0.001%",
        "--out",
        "/dev/null",
    ]);
    assert!(!tight.status.success());
    let e = String::from_utf8_lossy(&tight.stderr);
    assert!(e.contains("no setting the study measured meets"), "{e}");
    let bad = firn(&[
        "study",
        "advise",
        "scenes/dam_break_2d.toml",
        "--tolerance=-3%",
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("must be positive"));
}

/// `firn info` states the error the committed study expects of a covered scene's settings.
#[test]
fn info_states_the_expected_error_of_a_covered_scene() {
    let out = firn(&["info", "scenes/sand_column_2d.toml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("accuracy"))
        .unwrap_or_else(|| panic!("no accuracy line:\n{text}"));
    assert!(line.contains("sand: expected runout error"), "{line}");
}

#[test]
fn quick_stability_writes_its_files_and_one_json_line() {
    let started = std::time::Instant::now();
    let (line, stderr, dir) = quick_json("stability", "cli-stability-quick");
    eprintln!(
        "firn study stability --quick: {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let limits = line["limits"].as_array().expect("limits");
    assert_eq!(limits.len(), 40, "5 materials x 2 kernels x 4 transfers");
    for l in limits {
        let mut keys: Vec<&String> = l.as_object().expect("an object").keys().collect();
        keys.sort();
        assert_eq!(keys, ["cfl_max", "kernel", "material", "transfer"], "{l}");
        for key in ["transfer", "kernel", "material"] {
            assert!(l[key].is_string(), "{l}");
        }
        assert!(l["cfl_max"].is_f64() || l["cfl_max"].is_null(), "{l}");
    }
    let points = std::fs::read_to_string(dir.join("points.csv")).expect("points.csv");
    let rows = points.lines().count() - 1;
    let progress = stderr.lines().filter(|l| l.starts_with('[')).count();
    assert_eq!(progress, rows, "one progress line per point:\n{stderr}");
    assert!(
        stderr.contains(&format!("[{rows}/{rows}] drop (")),
        "{stderr}"
    );
    for f in [
        "points.json",
        "summary.md",
        "stability_cfl_map.png",
        "stability_cfl_map.svg",
        "stability_edge_rubber.png",
        "stability_edge_water.svg",
        "stability_fixed_dt.svg",
        "stability_flip_noise.png",
        "stability_flip_kinetic.svg",
        "stability_ppc.png",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
}

/// A 3D scene gets the 2D study's particles per cell at the same spacing (4 per cell in 2D is
/// 8 in 3D), so the written scene builds: writing the study's 4 into a lattice-sampled 3D
/// body was refused ("need a perfect cube").
#[test]
fn advise_on_a_3d_snow_scene_writes_particles_per_cell_it_can_sample() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-advise-3d");
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let out = dir.join("snowball.advised.toml");
    let run = firn(&[
        "study",
        "advise",
        "scenes/snowball.toml",
        "--tolerance",
        "10%",
        "--out",
        out.to_str().expect("a UTF-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("like the study's snowball"), "{stdout}");
    assert!(stdout.contains("caveat"), "{stdout}");
    let text = std::fs::read_to_string(&out).expect("the advised scene");
    assert!(text.contains("particles_per_cell = 8"), "{text}");
}
