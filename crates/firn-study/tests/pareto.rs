//! `firn study pareto --quick`: a non-empty, non-dominated front for each of four problems,
//! what the points show, and files that agree and decode.

use firn_study::pareto::{PROBLEMS, ParetoSummary};
use firn_study::{Point, StudyReport};
use std::path::PathBuf;
use std::sync::OnceLock;

mod common;

fn quick() -> &'static (StudyReport, PathBuf) {
    static RUN: OnceLock<(StudyReport, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| common::run_quick("pareto"))
}

fn summary() -> ParetoSummary {
    serde_json::from_str(&quick().0.summary).expect("the summary line is JSON")
}

/// The points of `problem` the front is drawn over (the reference runs are not among them).
fn swept(problem: &str) -> Vec<&'static Point> {
    quick()
        .0
        .points
        .iter()
        .filter(|p| p.problem == problem && p.sweep != "reference")
        .collect()
}

/// `a` is no worse than `b` on both wall time and `error`, and better on one.
fn beats(a: &Point, b: &Point, error: &str) -> bool {
    let (ea, eb) = (
        a.error(error).expect("measured"),
        b.error(error).expect("measured"),
    );
    a.wall_s <= b.wall_s && ea <= eb && (a.wall_s < b.wall_s || ea < eb)
}

#[test]
fn every_problem_has_a_front_of_points_nothing_beats() {
    let s = summary();
    assert_eq!(s.study, "pareto");
    assert_eq!(
        s.problems,
        ["vibrating-bar", "column-collapse", "dam-break", "snowball"]
    );
    for problem in PROBLEMS {
        let points = swept(problem.name);
        assert!(
            points.len() >= 10,
            "{}: {} points",
            problem.name,
            points.len()
        );
        let front: Vec<&Point> = s
            .front
            .iter()
            .filter(|f| f.problem == problem.name)
            .map(|f| {
                *points
                    .iter()
                    .find(|p| p.settings() == f.settings && p.wall_s == f.wall_s)
                    .unwrap_or_else(|| panic!("front point {f:?} is not a point"))
            })
            .collect();
        assert!(!front.is_empty(), "{}: an empty front", problem.name);
        for f in &front {
            assert!(
                !points.iter().any(|p| beats(p, f, problem.error)),
                "{}: {} is beaten",
                problem.name,
                f.settings()
            );
        }
        for p in &points {
            let on_front = front.iter().any(|f| std::ptr::eq(*f, *p));
            assert!(
                on_front || front.iter().any(|f| beats(f, p, problem.error)),
                "{}: {} is off the front but nothing on it beats it",
                problem.name,
                p.settings()
            );
        }
        let walls: Vec<f64> = front.iter().map(|f| f.wall_s).collect();
        assert!(
            walls.windows(2).all(|w| w[0] <= w[1]),
            "in order of wall time"
        );
    }
}

/// The error of `problem`'s dx-sweep point at `cells` with `transfer` (quadratic kernel).
fn error_at(problem: &str, error: &str, cells: f64, transfer: &str) -> f64 {
    swept(problem)
        .iter()
        .find(|p| {
            p.sweep == "dx" && p.cells == cells && p.kernel == "quadratic" && p.transfer == transfer
        })
        .and_then(|p| p.error(error))
        .unwrap_or_else(|| panic!("no {problem} point at {cells} cells, {transfer}"))
}

/// PIC's dissipation costs the most accuracy where material flows far: measured on the quick
/// sweep, its dam-break front error is 6 to 12 times MLS's and its sand runout error 1.8
/// times.
#[test]
fn pic_falls_behind_where_material_flows() {
    for cells in [8.0, 16.0] {
        let (pic, mls) = (
            error_at("dam-break", "front", cells, "pic"),
            error_at("dam-break", "front", cells, "mls"),
        );
        assert!(
            pic > 3.0 * mls,
            "dam break at {cells}: PIC {pic:.3e}, MLS {mls:.3e}"
        );
    }
    for cells in [10.0, 20.0] {
        let (pic, mls) = (
            error_at("column-collapse", "runout", cells, "pic"),
            error_at("column-collapse", "runout", cells, "mls"),
        );
        assert!(
            pic > 1.3 * mls,
            "column at {cells}: PIC {pic:.3e}, MLS {mls:.3e}"
        );
    }
}

/// The dam break converges toward its reference run, but the reference and every MLS run lead
/// Martin and Moyce's front by 15 to 25% (the experiment's gate; docs/accuracy.md): against
/// the experiment, refining does not help.
#[test]
fn the_dam_break_converges_but_leads_the_experiment() {
    let (coarse, fine) = (
        error_at("dam-break", "front", 8.0, "mls"),
        error_at("dam-break", "front", 16.0, "mls"),
    );
    assert!(
        fine < 0.6 * coarse,
        "front error {coarse:.3e} -> {fine:.3e}"
    );
    let reference = quick()
        .0
        .points
        .iter()
        .find(|p| p.problem == "dam-break" && p.sweep == "reference")
        .expect("the reference run is a point");
    for p in [reference].into_iter().chain(
        swept("dam-break")
            .into_iter()
            .filter(|p| p.transfer == "mls" && p.ppc == 4),
    ) {
        let e = p.error("front_experiment").expect("measured");
        assert!((0.12..0.3).contains(&e), "{}: {e:.3e}", p.settings());
    }
}

/// A snowball 8 cells across barely spreads on impact (its standard deviation in x stays
/// within 10% of the round ball's); at 16 cells it spreads nearly as far as at 32, the
/// reference: measured on the quick sweep, the spread error falls from 33% to 9% (MLS) and
/// 12% (APIC); FLIP 0.95 only to 17%, and PIC not at all (36% and 35%: its dissipation stops
/// the spreading). The height, which compaction sets within the first 10 ms, converges too
/// (MLS 8.5% to 2.6%).
#[test]
fn the_snowball_spreads_only_once_resolved() {
    for transfer in ["mls", "apic"] {
        let (coarse, fine) = (
            error_at("snowball", "spread", 8.0, transfer),
            error_at("snowball", "spread", 16.0, transfer),
        );
        assert!(
            fine < 0.5 * coarse,
            "{transfer}: spread error {coarse:.3e} -> {fine:.3e}"
        );
    }
    let (coarse, fine) = (
        error_at("snowball", "height", 8.0, "mls"),
        error_at("snowball", "height", 16.0, "mls"),
    );
    assert!(fine < coarse, "height error {coarse:.3e} -> {fine:.3e}");
    let (pic, mls) = (
        error_at("snowball", "spread", 16.0, "pic"),
        error_at("snowball", "spread", 16.0, "mls"),
    );
    assert!(pic > 2.0 * mls, "PIC {pic:.3e}, MLS {mls:.3e} at 16 cells");
}

#[test]
fn csv_and_json_hold_the_same_points() {
    let (report, dir) = quick();
    common::assert_files_agree(report, dir);
}

#[test]
fn the_charts_decode_and_label_the_front() {
    let dir = &quick().1;
    for problem in PROBLEMS {
        let texts = common::decode_chart(dir, &format!("pareto_{}", problem.name));
        assert!(texts.iter().any(|t| t.contains("Pareto front")));
        assert!(texts.iter().any(|t| t.contains("cells")), "front labels");
    }
}
