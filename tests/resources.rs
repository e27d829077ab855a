//! The resource plan: scenes that cannot run are refused before anything large is allocated,
//! by `firn info` and `firn run` alike, with exit status 1 and the field that drives them;
//! and the plan's estimates agree with what a build measures. Each reproduction of issue 13
//! is a test named after the failure it pins. Every refusal runs under a 1 GiB address-space
//! limit (`ulimit -v`), so one that allocated before refusing would abort instead.

mod common;

use common::{firn, tempdir};
use std::path::{Path, PathBuf};
use std::process::Output;

/// `firn ARGS...` under `ulimit -v` of 1 GiB.
fn firn_limited(args: &[&str]) -> Output {
    let bin = env!("CARGO_BIN_EXE_firn");
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 1048576 && exec '{bin}' {}",
            quoted.join(" ")
        ))
        .output()
        .unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `firn info` and `firn run` on `scene` both exit 1 with a message naming `field`; returns
/// the message.
fn refused(scene: &Path, field: &str) -> String {
    let s = scene.to_str().unwrap();
    let out = scene.with_extension("out");
    let o = out.to_str().unwrap();
    let mut last = String::new();
    for args in [
        vec!["info", s],
        vec!["run", s, "--out", o, "--quiet", "--threads", "1"],
    ] {
        let r = firn_limited(&args);
        let err = String::from_utf8_lossy(&r.stderr).to_string();
        assert_eq!(r.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(&format!("field `{field}`")), "{args:?}: {err}");
        assert!(err.contains(s), "names the file: {err}");
        last = err;
    }
    last
}

const SAND_2D: &str = r#"dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
[sim]
frames = 4
[[body]]
name = "sand"
preset = "sand"
[[emitter]]
body = "sand"
min = [0.4, 0.4]
max = [0.6, 0.6]
flow_rate = FLOW
"#;

#[test]
fn an_emitter_of_flow_rate_1e30_is_refused_instead_of_a_capacity_overflow_panic() {
    let d = tempdir("res-emit");
    for flow in ["1.0e30", "1.0e9"] {
        let p = write(&d, "emit.toml", &SAND_2D.replace("FLOW", flow));
        let err = refused(&p, "emitter[0].flow_rate");
        assert!(err.contains("distinct ids"), "{err}");
        assert!(!err.contains("000000000000"), "readable numbers: {err}");
    }
    // A modest rate still runs.
    let p = write(&d, "ok.toml", &SAND_2D.replace("FLOW", "0.01"));
    let r = firn_limited(&["info", p.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(text.contains("emitted"), "{text}");
}

const JELLY_3D: &str = r#"dim = 3
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
dx = DX
[[body]]
name = "jelly"
preset = "jelly"
PPC
shape = { type = "box", min = [0.1, 0.1, 0.1], max = [0.9, 0.9, 0.9] }
"#;

#[test]
fn a_fine_dx_is_refused_before_firn_info_allocates_6_gib() {
    let d = tempdir("res-dx");
    let p = write(
        &d,
        "fine.toml",
        &JELLY_3D.replace("DX", "0.0009765625").replace("PPC", ""),
    );
    let err = refused(&p, "domain.dx");
    assert!(err.contains("particles"), "{err}");
}

#[test]
fn a_thousand_particles_per_cell_is_refused_over_the_machine_memory() {
    let d = tempdir("res-ppc");
    let p = write(
        &d,
        "ppc.toml",
        &JELLY_3D
            .replace("DX", "0.0078125")
            .replace("PPC", "particles_per_cell = 1000"),
    );
    let err = refused(&p, "body[0].particles_per_cell");
    assert!(err.contains("GiB"), "{err}");
}

#[test]
fn a_voxel_size_of_1e_4_is_refused_before_the_vdb_writer_aborts() {
    let d = tempdir("res-voxel");
    let scene =
        JELLY_3D.replace("DX", "0.03125").replace("PPC", "") + "[output]\nvoxel_size = 1e-4\n";
    let p = write(&d, "voxel.toml", &scene);
    let err = refused(&p, "output.voxel_size");
    assert!(err.contains("VDB frame"), "{err}");
    assert!(err.contains("= 0.0001"), "the value: {err}");
}

#[test]
fn runs_that_would_never_finish_are_refused_naming_dt_cfl_or_fps() {
    let d = tempdir("res-steps");
    let base = SAND_2D.replace("FLOW", "0.01");
    for (line, field) in [
        ("dt = 1e-30", "sim.dt"),
        ("cfl = 1e-30", "sim.cfl"),
        ("fps = 1e-9", "sim.fps"),
    ] {
        let p = write(
            &d,
            "steps.toml",
            &base.replace("[sim]\n", &format!("[sim]\n{line}\n")),
        );
        let err = refused(&p, field);
        assert!(err.contains("sim.max_steps"), "{err}");
        assert!(!err.contains("0000000"), "readable numbers: {err}");
    }
    // The limit is the scene's to raise: dt = 1e-7 over 4 frames needs 1.7e6 steps.
    let p = write(
        &d,
        "limit.toml",
        &base.replace("[sim]\n", "[sim]\ndt = 1e-7\nmax_steps = 1000\n"),
    );
    refused(&p, "sim.dt");
}

#[test]
fn a_memory_budget_refuses_a_scene_that_fits_the_machine() {
    let d = tempdir("res-budget");
    let p = write(
        &d,
        "ball.toml",
        &JELLY_3D.replace("DX", "0.015625").replace("PPC", ""),
    );
    let s = p.to_str().unwrap();
    let r = firn_limited(&["info", s, "--max-memory", "1MiB"]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("sim.max_memory (or --max-memory) is 1.0 MiB"),
        "{err}"
    );
    let r = firn_limited(&["info", s, "--max-memory", "1GiB"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(text.contains("of 1.0 GiB allowed"), "{text}");
    // The scene's own field, and a bad value of it.
    let with = |v: &str| {
        JELLY_3D.replace("DX", "0.015625").replace("PPC", "")
            + &format!("[sim]\nmax_memory = {v}\n")
    };
    let p = write(&d, "small.toml", &with("\"2 MiB\""));
    let err = refused(&p, "domain.dx");
    assert!(err.contains("is 2.0 MiB"), "{err}");
    let p = write(&d, "bad.toml", &with("\"lots\""));
    let r = firn_limited(&["info", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("field `sim.max_memory` = \"lots\""), "{err}");
    let r = firn()
        .args(["info", s, "--max-memory", "lots"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2), "clap refuses the option");
}

#[test]
fn messages_name_the_field_for_duplicate_extras_a_tiny_density_and_a_huge_dx() {
    let d = tempdir("res-msg");
    let ball = JELLY_3D.replace("DX", "0.03125").replace("PPC", "");
    let p = write(
        &d,
        "extras.toml",
        &(ball.clone() + "[output]\nvdb_extras = [\"J\", \"J\"]\n"),
    );
    assert!(refused(&p, "output.vdb_extras").contains("listed twice"));
    let dense = ball.replace(
        "preset = \"jelly\"",
        "[body.material]\nmodel = \"neo-hookean\"\nyoungs_modulus = 1e5\npoisson_ratio = 0.3\n\
         density = 1e-30",
    );
    // The material table must come after the body's plain keys.
    let dense = dense.replace(
        "shape = { type = \"box\", min = [0.1, 0.1, 0.1], max = [0.9, 0.9, 0.9] }\n",
        "",
    );
    let dense = dense.replace(
        "name = \"jelly\"\n",
        "name = \"jelly\"\nshape = { type = \"box\", min = [0.1, 0.1, 0.1], max = [0.9, 0.9, 0.9] }\n",
    );
    let p = write(&d, "dense.toml", &dense);
    let err = refused(&p, "body[0].material.density");
    assert!(err.contains("= 1e-30") && err.contains("kg/m^3"), "{err}");
    let p = write(&d, "dx.toml", &ball.replace("0.03125", "1e30"));
    let err = refused(&p, "domain.dx");
    assert!(err.contains("= 1e30") && err.contains("extent"), "{err}");
}

/// The plan's particle counts and bytes against what a build of every shipped scene holds
/// (scenes without emitters, whose plan is of the start; the 100M-particle scene aside).
#[test]
fn the_plan_agrees_with_the_built_scenes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut checked = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let (scene, src) = firn::scene::Scene::load(&path).unwrap();
        if !scene.emitters.is_empty() {
            continue;
        }
        let dim = scene.dimension(&src, &path).unwrap();
        let plan = match dim {
            2 => scene.plan::<2>(&src, &path).unwrap(),
            _ => scene.plan::<3>(&src, &path).unwrap(),
        };
        if plan.particles > 2e6 {
            continue;
        }
        let info = firn::run::info(&path, None).unwrap();
        let name = path.display();
        let ratio = plan.particles / info.particles as f64;
        assert!((0.95..1.05).contains(&ratio), "{name}: particles {ratio}");
        let planned: f64 = plan.bodies.iter().map(|b| b.bytes).sum::<f64>() + plan.grid_bytes;
        let ratio = planned / info.estimated_bytes as f64;
        assert!((0.6..2.5).contains(&ratio), "{name}: bytes {ratio}");
        assert!(plan.min_steps >= info.frames as f64, "{name}");
        checked += 1;
    }
    assert!(checked >= 8, "{checked}");
}

#[test]
fn a_fine_voxel_within_the_budget_is_run_with_a_warning_not_silence() {
    let d = tempdir("res-warn");
    let scene =
        JELLY_3D.replace("DX", "0.03125").replace("PPC", "") + "[output]\nvoxel_size = 1.5e-3\n";
    let p = write(&d, "fine_voxel.toml", &scene);
    let r = firn_limited(&["info", p.to_str().unwrap(), "--max-memory", "64GiB"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("warning") && text.contains("output.voxel_size"),
        "{text}"
    );
    // The default voxel (dx) warns of nothing.
    let p = write(
        &d,
        "dx_voxel.toml",
        &JELLY_3D.replace("DX", "0.03125").replace("PPC", ""),
    );
    let r = firn_limited(&["info", p.to_str().unwrap()]);
    assert!(!String::from_utf8_lossy(&r.stdout).contains("warning"));
}
