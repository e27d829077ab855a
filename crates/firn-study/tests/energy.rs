//! `firn study energy --quick`: PIC dissipates more than APIC and MLS on both problems, the
//! time-centred energy never rises above its start, and the files (points, time histories, the
//! `--json` line, charts) agree and decode.

use firn_study::energy::{EnergySummary, HISTORY_COLUMNS, HISTORY_FILE, PROBLEMS, SCHEMES};
use firn_study::{Point, StudyReport};
use std::path::PathBuf;
use std::sync::OnceLock;

mod common;

fn quick() -> &'static (StudyReport, PathBuf) {
    static RUN: OnceLock<(StudyReport, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let started = std::time::Instant::now();
        let run = common::run_quick("energy");
        eprintln!(
            "quick energy study: {:.1} s\n{}",
            started.elapsed().as_secs_f64(),
            run.0.markdown
        );
        run
    })
}

/// The point of `problem` at `cells` with transfer `label`.
fn point(problem: &str, cells: f64, label: &str) -> &'static Point {
    quick()
        .0
        .points
        .iter()
        .find(|p| p.problem == problem && p.cells == cells && p.transfer == label)
        .unwrap_or_else(|| panic!("no point {problem}, {cells} cells, {label}"))
}

/// `error` of the point of `problem` at `cells` with transfer `label`.
fn measured(problem: &str, cells: f64, label: &str, error: &str) -> f64 {
    point(problem, cells, label)
        .error(error)
        .unwrap_or_else(|| panic!("{problem}, {cells} cells, {label}: no {error}"))
}

#[test]
fn every_problem_runs_every_transfer_to_its_end() {
    let points = &quick().0.points;
    assert_eq!(points.len(), 3 * SCHEMES.len());
    for p in points {
        assert!(
            p.completed(),
            "{} {}: {}",
            p.problem,
            p.settings(),
            p.outcome
        );
        assert_eq!(p.study, "energy");
    }
    for problem in PROBLEMS {
        assert!(points.iter().any(|p| p.problem == problem.name));
    }
}

/// PIC's projection onto the grid and back every step is the most dissipative transfer.
/// Measured at the quick settings: on the collision it loses 46.0% at 8 cells and 38.0% at
/// 16 against MLS's 20.5% and 10.6% and APIC's 21.8% and 11.0% (2.1 and 3.4 times the larger);
/// on the dam break (8 cells), 59.3% before the surge reaches the far wall against MLS's 11.6%
/// and APIC's 14.8% (4.0 times), and 93.3% over the whole second against 66.4% and 68.9%.
#[test]
fn pic_dissipates_more_than_apic_and_mls_on_both_problems() {
    for cells in [8.0, 16.0] {
        let loss = |label| measured("elastic-collision", cells, label, "energy_loss");
        let (pic, mls, apic) = (loss("pic"), loss("mls"), loss("apic"));
        assert!(
            pic > 1.8 * mls.max(apic),
            "collision at {cells} cells: PIC {pic:.4}, MLS {mls:.4}, APIC {apic:.4}"
        );
    }
    let surge = |label| measured("dam-break", 8.0, label, "energy_loss_surge");
    let (pic, mls, apic) = (surge("pic"), surge("mls"), surge("apic"));
    assert!(
        pic > 3.0 * mls.max(apic),
        "dam break before the far wall: PIC {pic:.4}, MLS {mls:.4}, APIC {apic:.4}"
    );
    let end = |label| measured("dam-break", 8.0, label, "energy_loss");
    let (pic, mls, apic) = (end("pic"), end("mls"), end("apic"));
    assert!(
        pic > 1.2 * mls.max(apic),
        "dam break at its end: PIC {pic:.4}, MLS {mls:.4}, APIC {apic:.4}"
    );
}

/// Neither problem can gain energy: the collision keeps it, the dam break only loses it. With
/// the time-centred total, the largest rise above the start at the quick settings is 6.0e-7
/// (the collision at 16 cells, MLS, before the discs touch: f32 rounding of the velocities),
/// bounded here by 1e-5. The plain total after each step rises by up to 0.6% (pure FLIP on
/// the collision at 8 cells): the staggered stepper's swing, which is why the study centres it.
#[test]
fn the_time_centred_energy_never_rises_above_its_start() {
    for p in &quick().0.points {
        let gain = p.error("energy_gain_max").expect("measured");
        assert!(
            (0.0..1e-5).contains(&gain),
            "{} {}: {gain:e}",
            p.problem,
            p.settings()
        );
        let loss = p.error("energy_loss").expect("measured");
        assert!(
            loss > 0.0 && loss < 1.0,
            "{} {}: {loss}",
            p.problem,
            p.transfer
        );
    }
}

#[test]
fn csv_and_json_hold_the_same_points() {
    let (report, dir) = quick();
    common::assert_files_agree(report, dir);
    // The two FLIP runs differ in the fraction column, not only in their labels.
    for (label, alpha) in [("flip-0.95", 0.95), ("flip-1", 1.0)] {
        assert_eq!(
            point("dam-break", 8.0, label).flip_alpha,
            Some(alpha),
            "{label}"
        );
    }
}

/// The time histories' file has every run from its start to its last step, and its
/// time-centred totals give the points' losses to the bit.
#[test]
fn the_history_file_agrees_with_the_points() {
    let (report, dir) = quick();
    let bytes = std::fs::read(dir.join(HISTORY_FILE)).expect("the history file reads");
    let mut r = csv::Reader::from_reader(bytes.as_slice());
    let header: Vec<String> = r
        .headers()
        .expect("a header")
        .iter()
        .map(String::from)
        .collect();
    assert_eq!(header, HISTORY_COLUMNS);
    let rows: Vec<csv::StringRecord> = r.records().map(|r| r.expect("a row")).collect();
    let num = |row: &csv::StringRecord, k: usize| -> f64 { row[k].parse().expect("a number") };
    for p in &report.points {
        let mine: Vec<&csv::StringRecord> = rows
            .iter()
            .filter(|row| row[0] == p.problem && num(row, 1) == p.cells && row[2] == *p.transfer)
            .collect();
        let (first, last) = (mine[0], mine[mine.len() - 1]);
        assert_eq!(&first[3], "0");
        assert_eq!(last[3].parse::<u64>().expect("a step"), p.substeps);
        let (c0, end) = (num(first, 10), num(last, 10));
        assert_eq!((c0 - end) / c0, p.error("energy_loss").expect("measured"));
        assert_eq!(num(first, 11), 1.0);
        let highest = mine
            .iter()
            .map(|row| (num(row, 10) - c0) / c0)
            .fold(f64::MIN, f64::max);
        assert!(highest <= p.error("energy_gain_max").expect("measured"));
        for row in &mine {
            let parts = num(row, 5) + num(row, 6) + num(row, 7) + num(row, 8);
            assert!((parts - num(row, 9)).abs() <= 1e-12 * c0.abs(), "{row:?}");
        }
    }
    assert_eq!(
        rows.len(),
        report
            .points
            .iter()
            .map(|p| rows
                .iter()
                .filter(|r| r[0] == p.problem && num(r, 1) == p.cells && r[2] == *p.transfer)
                .count())
            .sum::<usize>(),
        "every row belongs to a point"
    );
}

#[test]
fn the_json_line_lists_every_runs_loss() {
    let (report, _) = quick();
    assert_eq!(report.summary.lines().count(), 1);
    let s: EnergySummary = serde_json::from_str(&report.summary).expect("the line is JSON");
    assert_eq!(s.study, "energy");
    assert_eq!(s.losses.len(), report.points.len());
    for (l, p) in s.losses.iter().zip(&report.points) {
        assert_eq!(
            (&l.problem, l.cells, &l.transfer),
            (&p.problem, p.cells, &p.transfer)
        );
        assert_eq!(l.energy_loss, p.error("energy_loss"));
    }
    let v: serde_json::Value = serde_json::from_str(&report.summary).expect("JSON");
    for l in v["losses"].as_array().expect("losses") {
        for key in ["problem", "transfer"] {
            assert!(l[key].is_string(), "{l}");
        }
        assert!(l["energy_loss"].is_f64(), "{l}");
    }
}

#[test]
fn the_charts_decode_and_name_every_transfer() {
    let dir = &quick().1;
    for problem in PROBLEMS {
        let texts = common::decode_chart(dir, &format!("energy_{}", problem.name));
        for s in SCHEMES {
            let label = s.label.to_uppercase();
            assert!(
                texts
                    .iter()
                    .any(|t| t.trim().starts_with(&format!("{label}:"))),
                "{}: no {label} in {texts:?}",
                problem.name
            );
        }
        let texts = common::decode_chart(dir, &format!("energy_budget_{}", problem.name));
        assert!(texts.iter().any(|t| t.contains("kinetic")), "{texts:?}");
        assert!(
            texts.iter().any(|t| t.contains("time-centred")),
            "{texts:?}"
        );
    }
}
