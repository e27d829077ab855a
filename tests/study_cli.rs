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
    let list = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(list.starts_with("convergence "), "{list}");
    assert!(list.lines().any(|l| l.starts_with("stability ")), "{list}");
    let out = firn(&["study", "no-such-study"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("convergence"));
}

#[test]
fn quick_convergence_writes_its_files_and_one_json_line() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-study-quick");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("a UTF-8 path");
    let out = firn(&[
        "study",
        "convergence",
        "--quick",
        "--out",
        d,
        "--threads",
        "2",
        "--json",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let line: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    assert_eq!(line["study"], "convergence");
    let fits = line["fits"].as_array().expect("fits");
    assert_eq!(fits.len(), 12);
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
        stderr.contains(&format!("[{rows}/{rows}] vibrating-bar")),
        "{stderr}"
    );
    for f in [
        "points.json",
        "summary.md",
        "convergence_period.png",
        "convergence_period.svg",
        "convergence_period_free.png",
        "convergence_period_free.svg",
        "convergence_amplitude.png",
        "convergence_amplitude.svg",
        "convergence_ppc.png",
        "convergence_ppc.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn quick_stability_writes_its_files_and_one_json_line() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-stability-quick");
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().expect("a UTF-8 path");
    let started = std::time::Instant::now();
    let out = firn(&[
        "study",
        "stability",
        "--quick",
        "--out",
        d,
        "--threads",
        "2",
        "--json",
    ]);
    let wall = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    eprintln!("firn study stability --quick: {wall:.1} s");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let line: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    assert_eq!(line["study"], "stability");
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
