//! `firn study convergence --quick`: the physics it shows, and files that agree and decode.

use firn_study::StudyReport;
use firn_study::convergence::{ConvergenceSummary, Fit};
use std::path::PathBuf;
use std::sync::OnceLock;

mod common;

/// The quick study, run once for every test of this file, and the directory it was written to.
fn quick() -> &'static (StudyReport, PathBuf) {
    static RUN: OnceLock<(StudyReport, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| common::run_quick("convergence"))
}

fn summary() -> ConvergenceSummary {
    serde_json::from_str(&quick().0.summary).expect("the summary line is JSON")
}

fn fit<'a>(fits: &'a [Fit], problem: &str, kernel: &str, transfer: &str) -> &'a Fit {
    fits.iter()
        .find(|f| f.problem == problem && f.kernel == kernel && f.transfer == transfer)
        .unwrap_or_else(|| panic!("no fit for {problem} {kernel} {transfer}"))
}

/// The period error of the point at dx = 0.25 m with `ppc`, `kernel`, MLS and `cfl`.
fn probe(ppc: u32, kernel: &str, cfl: f64) -> f64 {
    quick()
        .0
        .points
        .iter()
        .find(|p| {
            p.problem == "vibrating-bar"
                && p.dx == 0.25
                && p.ppc == ppc
                && p.kernel == kernel
                && p.transfer == "mls"
                && p.cfl == cfl
        })
        .and_then(|p| p.error("period"))
        .unwrap_or_else(|| panic!("no measured point at {ppc} ppc, {kernel}, cfl {cfl}"))
}

/// The period error of `problem`'s dx sweep at `dx` with `kernel` and MLS.
fn dx_period(problem: &str, dx: f64, kernel: &str) -> f64 {
    quick()
        .0
        .points
        .iter()
        .find(|p| {
            p.problem == problem
                && p.sweep == "dx"
                && p.dx == dx
                && p.kernel == kernel
                && p.transfer == "mls"
        })
        .and_then(|p| p.error("period"))
        .unwrap_or_else(|| panic!("no measured {problem} point at dx {dx}, {kernel} MLS"))
}

/// The period error converges at first order, not second, for every transfer with the
/// quadratic kernel: measured 1.01-1.02 (docs/accuracy.md says why).
#[test]
fn the_bar_period_converges_at_first_order_with_the_quadratic_kernel() {
    let s = summary();
    assert_eq!(s.study, "convergence");
    // The three bars for every kernel and transfer, and the quick manufactured solution's
    // quadratic MLS.
    assert_eq!(s.fits.len(), 19);
    for transfer in ["mls", "apic", "pic"] {
        let f = fit(&s.fits, "vibrating-bar", "quadratic", transfer);
        assert_eq!((f.problem.as_str(), f.points), ("vibrating-bar", 4));
        let order = f.order.expect("a fitted order");
        assert!((0.9..=1.1).contains(&order), "{transfer}: order {order}");
    }
}

/// Without the collider, the same mode converges at second order: the free-free bar, each half
/// of which is the fixed-free bar held at its centre by symmetry. Measured on the quick sweep
/// (dx = 1 to 0.125 m): quadratic MLS 1.78, APIC and PIC above 1.5 too; the fixed-free bar's
/// error is 4 to 100 times larger at every dx.
#[test]
fn without_the_collider_the_bar_converges_at_second_order_with_the_quadratic_kernel() {
    let s = summary();
    for transfer in ["mls", "apic", "pic"] {
        let f = fit(&s.fits, "free-free-bar", "quadratic", transfer);
        assert_eq!(f.points, 4);
        let order = f.order.expect("a fitted order");
        assert!(order >= 1.5, "{transfer}: order {order}");
    }
    let period = |problem: &str, dx: f64| dx_period(problem, dx, "quadratic");
    for dx in [1.0, 0.5, 0.25, 0.125] {
        let (fixed, free) = (period("vibrating-bar", dx), period("free-free-bar", dx));
        assert!(
            free < 0.25 * fixed,
            "dx {dx}: free-free {free:.3e}, fixed-free {fixed:.3e}"
        );
    }
}

/// A clamped plane (mirror nodes behind it, and the images of the particles in front folded
/// into the nodes in front) holds the fixed end at second order: the clamped bar converges as
/// the free-free bar does, with its error (the images make it the free-free bar's half).
/// Measured on the quick sweep, quadratic MLS: 3.9e-4, 1.0e-4, 2.5e-5, 1.1e-5 (order 1.73;
/// 2.0 down to dx = 0.25 m, then the `f32` floor), against the sticky plane's 7.3e-3 to 8.8e-4.
#[test]
fn a_clamped_plane_holds_the_fixed_end_at_second_order() {
    let s = summary();
    for transfer in ["mls", "apic", "pic"] {
        let f = fit(&s.fits, "clamped-bar", "quadratic", transfer);
        assert_eq!(f.points, 4);
        let order = f.order.expect("a fitted order");
        assert!(order >= 1.5, "{transfer}: order {order}");
    }
    for kernel in ["quadratic", "cubic"] {
        for dx in [1.0, 0.5, 0.25] {
            let clamped = dx_period("clamped-bar", dx, kernel);
            let (fixed, free) = (
                dx_period("vibrating-bar", dx, kernel),
                dx_period("free-free-bar", dx, kernel),
            );
            assert!(
                clamped < 0.1 * fixed && clamped < 2.0 * free,
                "{kernel} dx {dx}: clamped {clamped:.3e}, sticky {fixed:.3e}, free-free {free:.3e}"
            );
        }
    }
}

/// What sets the first order: the sticky plane zeroes the node one cell behind it, which every
/// quadratic stencil of a particle closer than dx/2 to the plane reaches. One particle per
/// cell (at the cell centre) puts no particle there and the error falls 70-fold; the cubic
/// stencil reaches that node from every particle within dx, so one particle per cell barely
/// helps it. The time step is not the cause: a quarter of the CFL number changes the error by
/// under 1%.
#[test]
fn the_first_order_error_comes_from_the_fixed_end_not_the_time_step() {
    let (q1, q4) = (probe(1, "quadratic", 0.5), probe(4, "quadratic", 0.5));
    assert!(q1 < 0.05 * q4, "quadratic: 1 ppc {q1:.3e}, 4 ppc {q4:.3e}");
    let (c1, c4) = (probe(1, "cubic", 0.5), probe(4, "cubic", 0.5));
    assert!(c1 > 0.3 * c4, "cubic: 1 ppc {c1:.3e}, 4 ppc {c4:.3e}");
    let fine_dt = probe(4, "quadratic", 0.125);
    assert!(
        (fine_dt - q4).abs() < 0.01 * q4,
        "cfl 0.125 {fine_dt:.3e} vs 0.5 {q4:.3e}"
    );
}

/// PIC's dissipation: its amplitude error is first order and over ten times MLS's at every dx.
#[test]
fn pic_loses_amplitude_at_first_order() {
    let s = summary();
    let order = fit(&s.amplitude_fits, "vibrating-bar", "quadratic", "pic")
        .order
        .expect("a fit");
    assert!((0.8..=1.2).contains(&order), "PIC amplitude order {order}");
    let amp = |transfer: &str| -> Vec<f64> {
        quick()
            .0
            .points
            .iter()
            .filter(|p| {
                p.problem == "vibrating-bar"
                    && p.sweep == "dx"
                    && p.kernel == "quadratic"
                    && p.transfer == transfer
            })
            .map(|p| p.error("amplitude").expect("measured"))
            .collect()
    };
    for (pic, mls) in amp("pic").iter().zip(amp("mls")) {
        assert!(*pic > 10.0 * mls, "PIC {pic:.3e} vs MLS {mls:.3e}");
    }
}

#[test]
fn csv_and_json_hold_the_same_points() {
    let (report, dir) = quick();
    common::assert_files_agree(report, dir);
}

#[test]
fn the_charts_decode_as_png_and_svg() {
    let dir = &quick().1;
    for stem in [
        "convergence_period",
        "convergence_period_free",
        "convergence_period_clamped",
        "convergence_amplitude",
        "convergence_ppc",
        "convergence_mms",
        "convergence_runout",
        "convergence_hydrostatic",
    ] {
        let texts = common::decode_chart(dir, stem);
        assert!(texts.iter().any(|t| t.contains("particles per cell")
            || t.contains("dx (m)")
            || t.contains("cells over")));
    }
    let period = std::fs::read_to_string(dir.join("convergence_period.svg")).expect("reads");
    assert!(
        period.contains("quadratic MLS: order 1.0"),
        "the legend carries the fitted order"
    );
}

/// The 2D manufactured solution with large deformation (principal stretches 0.68 to 1.32)
/// converges at second order with quadratic MLS on the quick sweep: fitted order 1.82 over
/// 8 to 64 cells along the square (errors 7.47e-2, 2.33e-2, 6.30e-3, 1.71e-3 of the amplitude,
/// each halving of dx dividing the error by 3.2, 3.7 and 3.7). The bars: order at least 1.6 and
/// every halving dividing the error by at least 2.8, which a first-order scheme fails (2 per
/// halving; quadratic PIC, in a scratch run of the same dx, divides it by 2.3, 1.8 and 1.8,
/// fitted order 0.97).
#[test]
fn the_manufactured_solution_converges_at_second_order_with_quadratic_mls() {
    let f = fit(&summary().fits, "mms-2d", "quadratic", "mls").clone();
    assert_eq!((f.measure.as_str(), f.points), ("displacement", 4));
    let order = f.order.expect("a fitted order");
    assert!(order >= 1.6, "order {order}");
    let mut errors: Vec<(f64, f64)> = quick()
        .0
        .points
        .iter()
        .filter(|p| p.problem == "mms-2d")
        .map(|p| (p.dx, p.error("displacement").expect("measured")))
        .collect();
    errors.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert_eq!(errors.len(), 4);
    for pair in errors.windows(2) {
        let ((coarse_dx, coarse), (fine_dx, fine)) = (pair[0], pair[1]);
        assert_eq!(coarse_dx, 2.0 * fine_dx);
        assert!(
            coarse > 2.8 * fine,
            "dx {coarse_dx} -> {fine_dx}: {coarse:.3e} -> {fine:.3e}"
        );
    }
}

/// A sand column's runout is short of Lube et al. 2005's at 10 cells over its height and grows
/// with refinement (measured: 2.00 to 2.10 with MLS, 2.00 to 2.15 with APIC at 10 and 20
/// cells; the full sweep's 80 cells are in docs/accuracy.md).
#[test]
fn the_sand_runout_grows_toward_lube_with_refinement() {
    for transfer in ["apic", "mls"] {
        let error = |cells: f64| {
            quick()
                .0
                .points
                .iter()
                .find(|p| {
                    p.problem == "column-collapse" && p.cells == cells && p.transfer == transfer
                })
                .and_then(|p| p.error("runout"))
                .expect("measured")
        };
        let (coarse, fine) = (error(10.0), error(20.0));
        assert!(
            fine < coarse && coarse > 0.2,
            "{transfer}: {coarse:.3} -> {fine:.3}"
        );
    }
}

/// The settled water column's stress error falls at first order in dx (measured 2.7e-2 and
/// 1.3e-2 at dx = 1/32 and 1/64 m with PIC, order 1.09; 6.6e-3 at 1/128 in the full sweep).
#[test]
fn the_hydrostatic_stress_error_falls_with_dx() {
    let order = summary().hydrostatic_order.expect("a fitted order");
    assert!((0.7..1.5).contains(&order), "order {order}");
}
