//! `firn study stability --quick`: the bisection brackets every limit, the physics it measured,
//! and files that agree and decode.

use firn_study::stability::{BUDGET, CFL_HI, CFL_LO, Limit, StabilitySummary};
use firn_study::{Point, StudyReport};
use std::path::PathBuf;
use std::sync::OnceLock;

mod common;

/// The bisection's relative width on the quick run.
const WIDTH: f64 = 0.05;

/// The quick study, run once for every test of this file, and the directory it was written to.
fn quick() -> &'static (StudyReport, PathBuf) {
    static RUN: OnceLock<(StudyReport, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| common::run_quick("stability"))
}

fn summary() -> StabilitySummary {
    serde_json::from_str(&quick().0.summary).expect("the summary line is JSON")
}

/// The limit of one combination.
fn limit(material: &str, kernel: &str, transfer: &str) -> f64 {
    summary()
        .limits
        .iter()
        .find(|l| l.material == material && l.kernel == kernel && l.transfer == transfer)
        .and_then(|l| l.cfl_max)
        .unwrap_or_else(|| panic!("no limit for {material} {kernel} {transfer}"))
}

/// The bisection trials of one limit's combination.
fn trials(l: &Limit) -> Vec<&'static Point> {
    quick()
        .0
        .points
        .iter()
        .filter(|p| {
            p.sweep == "cfl"
                && p.material == l.material
                && p.kernel == l.kernel
                && p.transfer == l.transfer
        })
        .collect()
}

/// The trial of one limit's combination at the smallest failing CFL number.
fn first_failure(l: &Limit) -> &'static Point {
    trials(l)
        .into_iter()
        .filter(|p| !p.completed())
        .min_by(|a, b| a.cfl.total_cmp(&b.cfl))
        .expect("a failing trial")
}

/// One of the failure modes' points: `sweep` and its transfer or particles per cell.
fn mode(sweep: &str, transfer: &str, ppc: u32) -> &'static Point {
    quick()
        .0
        .points
        .iter()
        .find(|p| p.sweep == sweep && p.transfer == transfer && p.ppc == ppc)
        .unwrap_or_else(|| panic!("no {sweep} point for {transfer}, {ppc} ppc"))
}

fn measured(p: &Point, name: &str) -> f64 {
    p.error(name)
        .unwrap_or_else(|| panic!("{name} not measured: {}", p.settings()))
}

/// Every combination has a finite limit, bracketed by the trials themselves: the trial at the
/// limit passed, one at most 5% above it failed, and the trials agree with the bracket (every
/// pass at or below the limit, every failure above it), so the bisection's invariant held.
#[test]
fn the_bisection_brackets_a_finite_limit_for_every_combination() {
    let s = summary();
    assert_eq!(s.study, "stability");
    assert_eq!(s.limits.len(), 5 * 2 * 4, "materials x kernels x transfers");
    for l in &s.limits {
        let cfl = l.cfl_max.unwrap_or_else(|| panic!("{l:?}: no limit"));
        assert!((CFL_LO..CFL_HI).contains(&cfl), "{l:?}");
        let tried = trials(l);
        assert!(tried.len() >= 2, "{l:?}: {} trials", tried.len());
        let at = tried
            .iter()
            .find(|p| p.cfl == cfl)
            .unwrap_or_else(|| panic!("{l:?}: no trial at the limit"));
        assert!(at.completed(), "{l:?}: {}", at.outcome);
        assert!(measured(at, "energy_growth") <= BUDGET, "{l:?}");
        let above = first_failure(l);
        assert!(
            above.cfl > cfl && above.cfl <= cfl * (1.0 + WIDTH) * (1.0 + 1e-12),
            "{l:?}: first failure at {}",
            above.cfl
        );
        for p in &tried {
            assert_eq!(
                p.completed(),
                p.cfl <= cfl,
                "{l:?}: cfl {} {}",
                p.cfl,
                p.outcome
            );
        }
    }
}

/// The default cfl of scene files (0.5) is under every limit on the map (measured: the
/// smallest is 0.71, water with FLIP and the quadratic kernel).
#[test]
fn the_default_cfl_is_under_every_limit() {
    for l in &summary().limits {
        assert!(l.cfl_max.expect("a limit") > 0.5 * 1.2, "{l:?}");
    }
}

/// No material gains energy at the bracket's lower end, k = 0.05 (MLS quadratic): the largest
/// growth measured is 4.8e-8 of the scale (rubber), the rounding of the f64 sums.
#[test]
fn nothing_gains_energy_at_the_lowest_cfl() {
    let low: Vec<&Point> = quick()
        .0
        .points
        .iter()
        .filter(|p| p.sweep == "cfl-low")
        .collect();
    assert_eq!(low.len(), 5, "one per material");
    for p in low {
        assert_eq!(p.cfl, CFL_LO);
        assert!(p.completed(), "{}: {}", p.material, p.outcome);
        assert!(measured(p, "energy_growth") < 1e-6, "{}", p.material);
    }
}

/// The cubic kernel allows a larger CFL number than the quadratic at the same dx in every
/// combination (measured 1.08 to 1.37 times).
#[test]
fn the_cubic_kernel_is_stable_at_a_larger_cfl_than_the_quadratic() {
    for l in summary().limits.iter().filter(|l| l.kernel == "quadratic") {
        let cubic = limit(&l.material, "cubic", &l.transfer);
        let quadratic = l.cfl_max.expect("a limit");
        assert!(cubic > quadratic, "{l:?}: cubic {cubic}");
    }
}

/// Water with FLIP 0.95 has the smallest limit of the four transfers with either kernel
/// (measured 0.85 and 0.76 of the next); for the elastic bodies MLS allows at least one
/// bisection step more than PIC (measured 1.13 to 1.27 times).
#[test]
fn flip_limits_water_most_and_mls_beats_pic_on_elastic_bodies() {
    for kernel in ["quadratic", "cubic"] {
        let flip = limit("water", kernel, "flip");
        for other in ["mls", "apic", "pic"] {
            let l = limit("water", kernel, other);
            assert!(flip < 0.95 * l, "{kernel}: flip {flip}, {other} {l}");
        }
        for material in ["jelly", "rubber"] {
            let (mls, pic) = (
                limit(material, kernel, "mls"),
                limit(material, kernel, "pic"),
            );
            assert!(
                mls >= pic * (1.0 + WIDTH),
                "{material} {kernel}: mls {mls}, pic {pic}"
            );
        }
    }
}

/// What fails first: snow gains energy before any particle inverts in every combination (it
/// goes unstable in free fall); water, jelly and sand trip the guard first in every one.
#[test]
fn snow_fails_by_energy_and_water_jelly_and_sand_by_the_guard() {
    for l in &summary().limits {
        let outcome = &first_failure(l).outcome;
        let energy = outcome.starts_with("energy");
        match l.material.as_str() {
            "snow" => assert!(energy, "{l:?}: {outcome}"),
            "water" | "jelly" | "sand" => assert!(!energy, "{l:?}: {outcome}"),
            _ => {}
        }
    }
}

/// Rubber at a fixed dt just over its limit blows up: its fastest particle gets over five
/// times faster than just under it (measured 31 times), and the guard fires.
#[test]
fn rubber_over_its_fixed_dt_limit_blows_up() {
    let runs: Vec<&Point> = quick()
        .0
        .points
        .iter()
        .filter(|p| p.sweep == "fixed-dt-history")
        .collect();
    assert_eq!(runs.len(), 2);
    let (under, over) = (runs[0], runs[1]);
    assert!(under.cfl < over.cfl);
    assert!(under.completed(), "{}", under.outcome);
    assert!(over.outcome.contains("diverged"), "{}", over.outcome);
    assert!(measured(over, "energy_growth") > 10.0 * BUDGET);
}

/// FLIP's noise in the collapsing water column: pure FLIP is several times noisier than APIC
/// (measured 6.6 times), FLIP 0.95 is as quiet as APIC (1.03 times), PIC quieter still
/// (a ninth).
#[test]
fn pure_flip_is_noisy_and_flip_095_is_not() {
    let noise = |t: &str| measured(mode("transfer", t, 4), "late_noise");
    let (apic, flip, pure, pic) = (noise("apic"), noise("flip"), noise("flip-1"), noise("pic"));
    assert!(pure > 3.0 * apic, "FLIP 1 {pure:.3e}, APIC {apic:.3e}");
    assert!(flip < 1.5 * apic, "FLIP 0.95 {flip:.3e}, APIC {apic:.3e}");
    assert!(pic < 0.3 * apic, "PIC {pic:.3e}, APIC {apic:.3e}");
    for t in ["apic", "flip", "flip-1", "pic"] {
        assert!(mode("transfer", t, 4).completed());
    }
}

/// One particle per cell damps the jelly's bounce: after it, E - E(0) is -25% of the scale at
/// 1 particle per cell, -14% at 4 and -11% at 9 (measured).
#[test]
fn one_particle_per_cell_damps_the_bounce() {
    let kept = |ppc| measured(mode("ppc", "mls", ppc), "rebound_energy");
    let (one, four, nine) = (kept(1), kept(4), kept(9));
    assert!(one < four - 0.05, "1 ppc {one:.3}, 4 ppc {four:.3}");
    assert!(four <= nine + 0.01, "4 ppc {four:.3}, 9 ppc {nine:.3}");
}

/// The points of one sweep, one per particles per cell (or kernel), in the order run.
fn sweep(name: &str) -> Vec<&'static Point> {
    quick()
        .0
        .points
        .iter()
        .filter(|p| p.sweep == name)
        .collect()
}

/// Numerical fracture: a jelly bar pulled to 1.8 times its gauge length tears (a gap of more
/// than 3 cells, no grid node shared across it) at 1 particle per cell first (measured at a
/// stretch of 1.22), at 4 later (1.51), and holds at 9 (widest gap 0.57 cells, the sampling's
/// own).
#[test]
fn a_stretched_bar_tears_at_one_particle_per_cell_and_holds_at_nine() {
    let bars = sweep("fracture");
    let at = |ppc: u32| {
        *bars
            .iter()
            .find(|p| p.ppc == ppc)
            .unwrap_or_else(|| panic!("no pulled bar at {ppc} ppc"))
    };
    let (one, four, nine) = (at(1), at(4), at(9));
    for p in [one, four, nine] {
        assert!(p.completed(), "{} ppc: {}", p.ppc, p.outcome);
        assert!(measured(p, "final_stretch") > 1.79, "{} ppc", p.ppc);
    }
    let tore = |p: &Point| measured(p, "tear_stretch");
    assert!(tore(one) < 1.45, "1 ppc tore at {}", tore(one));
    assert!(
        measured(one, "final_gap") > 5.0,
        "the tear opens with the pull"
    );
    assert!(
        four.error("tear_stretch")
            .is_none_or(|s| s > tore(one) + 0.1),
        "4 ppc tore at {:?}, 1 ppc at {}",
        four.error("tear_stretch"),
        tore(one)
    );
    assert!(nine.error("tear_stretch").is_none(), "9 ppc tore");
    assert!(measured(nine, "final_gap") < 1.5, "9 ppc's widest gap");
}

/// One particle per cell rings: over the flight after the jelly's first bounce its
/// particle-scale strain noise is well above 9 particles per cell's (measured 1.8 times: 4.9e-2
/// against 2.7e-2).
#[test]
fn one_particle_per_cell_rings_in_its_strain() {
    let drops = sweep("ringing");
    assert_eq!(drops.len(), 3);
    let noise = |ppc: u32| {
        let p = drops.iter().find(|p| p.ppc == ppc).expect("a drop");
        assert!(p.completed(), "{ppc} ppc: {}", p.outcome);
        measured(p, "flight_strain_noise")
    };
    let (one, nine) = (noise(1), noise(9));
    assert!(one > 1.5 * nine, "1 ppc {one:.3e}, 9 ppc {nine:.3e}");
}

/// The kernels next to a wall: in the settled water column the stress of the particles within
/// a cell of the floor is wrong by a large part of the foot pressure with both kernels (mean
/// of the two layers measured 0.42 quadratic, 0.55 cubic at dx = 1/16 m), several times the
/// error two or more cells up, and the cubic's is the larger.
#[test]
fn the_stress_at_the_floor_is_wrong_and_worse_with_the_cubic_kernel() {
    let columns = sweep("wall");
    let of = |kernel: &str| {
        let p = columns
            .iter()
            .find(|p| p.kernel == kernel)
            .unwrap_or_else(|| panic!("no {kernel} column"));
        assert!(p.completed(), "{kernel}: {}", p.outcome);
        p
    };
    let (q, c) = (of("quadratic"), of("cubic"));
    for p in [q, c] {
        let floor = measured(p, "floor_stress");
        let above = measured(p, "third_cell_stress").abs();
        assert!(floor > 0.2, "{}: {floor}", p.kernel);
        assert!(floor > 3.0 * above, "{}: {floor} against {above}", p.kernel);
    }
    let (fq, fc) = (measured(q, "floor_stress"), measured(c, "floor_stress"));
    assert!(fc > 1.05 * fq, "cubic {fc:.3}, quadratic {fq:.3}");
}

#[test]
fn csv_and_json_hold_the_same_points() {
    let (report, dir) = quick();
    common::assert_files_agree(report, dir);
    assert!(report.points.iter().all(|p| p.study == "stability"));
}

#[test]
fn the_heatmap_and_charts_decode_as_png_and_svg() {
    let texts = common::decode_figure(&quick().1, "stability_cfl_map", (1000, 560));
    for name in [
        "water",
        "jelly",
        "rubber",
        "snow",
        "sand",
        "MLS",
        "FLIP 0.95",
        "cubic",
    ] {
        assert!(
            texts.iter().any(|t| t == name),
            "no `{name}` on the heatmap"
        );
    }
    let mls = format!("{:.2} G", limit("water", "quadratic", "mls"));
    assert!(
        texts.contains(&mls),
        "the cell carries the limit: {mls} in {texts:?}"
    );
    for stem in [
        "stability_edge_rubber",
        "stability_edge_water",
        "stability_fixed_dt",
        "stability_flip_noise",
        "stability_flip_kinetic",
        "stability_ppc",
        "stability_ppc_ringing",
    ] {
        let texts = common::decode_chart(&quick().1, stem);
        assert!(texts.iter().any(|t| t.contains("time (s)")), "{stem}");
    }
    for (stem, axis) in [
        ("stability_fracture", "stretch of the gauge"),
        ("stability_wall_stress", "height of the layer"),
    ] {
        let texts = common::decode_chart(&quick().1, stem);
        assert!(texts.iter().any(|t| t.contains(axis)), "{stem}");
    }
}

#[test]
fn the_summary_tables_every_limit() {
    let md = &quick().0.markdown;
    assert!(md.starts_with("# stability (--quick)"));
    for needle in [
        "## Largest stable CFL number",
        "## What fails first",
        "## Failure modes",
        "| rubber | neo-hookean |",
    ] {
        assert!(md.contains(needle), "summary.md lacks `{needle}`");
    }
    let rows = md.lines().filter(|l| l.starts_with("| water | ")).count();
    assert_eq!(
        rows,
        1 + 8,
        "one limits row and eight failure rows for water"
    );
}
