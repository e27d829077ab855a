//! `firn study advise`: the cheapest settings that a study measured to meet a tolerance, for
//! a body of a kind the study covers, and the error a study expects of a body's own settings.
//!
//! The method: a body is matched to the `pareto` study's problem of its kind (an elastic body
//! to the vibrating bar, sand to the column collapse, a fluid to the dam break, snow to the
//! snowball), and its resolution is counted in the problem's terms, as cells across the
//! body's length scale ([`length_scale`]); particles per cell are counted as the 2D study's
//! at the same spacing ([`equivalent_ppc`]). Errors are assumed to depend on the settings and
//! on that cell count only, not on the body's size or speed; the cost of a setting is
//! modelled as `(ppc^(1/2))^D cells^(D+1) / cfl` times the seconds per particle-step the
//! study measured for its kernel and transfer.

use crate::pareto::{BAR, COLLAPSE, DAM, Kind, Problem, SNOWBALL};
use crate::{Point, StudyError};
use serde::Serialize;

/// The numerical settings of one body, its resolution counted as cells across its length
/// scale.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Settings {
    /// Cells across the body's length scale.
    pub cells: f64,
    /// Particles per cell.
    pub ppc: u32,
    /// Kernel (`quadratic`, `cubic`).
    pub kernel: String,
    /// Transfer (`mls`, `apic`, `pic`, `flip`).
    pub transfer: String,
    /// CFL number.
    pub cfl: f64,
}

impl Settings {
    /// The settings of study point `p`.
    pub fn of(p: &Point) -> Settings {
        Settings {
            cells: p.cells,
            ppc: p.ppc,
            kernel: p.kernel.clone(),
            transfer: p.transfer.clone(),
            cfl: p.cfl,
        }
    }

    /// Whether `p` ran these settings at any resolution.
    fn scheme_of(&self, p: &Point) -> bool {
        p.ppc == self.ppc
            && p.kernel == self.kernel
            && p.transfer == self.transfer
            && p.cfl == self.cfl
    }
}

/// What `advise` proposes for one body.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Advice {
    /// The study problem the body was matched to.
    pub problem: String,
    /// The error measure.
    pub measure: String,
    /// The tolerance asked for (relative).
    pub tolerance: f64,
    /// The body's own settings.
    pub own: Settings,
    /// The error the study expects of the body's own settings, if it ran their scheme.
    pub own_error: Option<f64>,
    /// The proposed settings.
    pub proposed: Settings,
    /// The study point that measured the proposed settings (`None`: the body's own settings
    /// are kept, on the strength of [`Advice::own_error`]).
    pub evidence: Option<Point>,
    /// The proposed settings' modelled cost over the body's own.
    pub cost_ratio: f64,
}

/// The problem of the `pareto` study that covers bodies of `model`, if one does.
pub fn problem_for(model: &str) -> Option<Problem> {
    match model {
        "fixed-corotated" | "neo-hookean" => Some(BAR),
        "sand" => Some(COLLAPSE),
        "fluid" => Some(DAM),
        "snow" => Some(SNOWBALL),
        _ => None,
    }
}

/// A body's length scale in `problem`'s terms (m), from its bounding box `extent` and the
/// scene's `gravity`: an elastic body's longest side (the bar's length), a sand body's height
/// along gravity (the column's height), a fluid or snow body's shortest side (the column's
/// width, the ball's diameter).
pub fn length_scale(problem: &Problem, extent: &[f64], gravity: &[f64]) -> f64 {
    let longest = extent.iter().copied().fold(0.0, f64::max);
    match problem.kind {
        Kind::Bar => longest,
        Kind::Collapse => {
            let down = (0..gravity.len())
                .max_by(|&a, &b| gravity[a].abs().total_cmp(&gravity[b].abs()))
                .filter(|&a| gravity[a] != 0.0);
            down.and_then(|a| extent.get(a).copied()).unwrap_or(longest)
        }
        Kind::Dam | Kind::Snowball => extent.iter().copied().fold(f64::INFINITY, f64::min),
    }
}

/// The study points of `problem` that count as evidence: completed runs of its sweeps that
/// measured its error.
fn evidence<'a>(points: &'a [Point], problem: &Problem) -> Vec<&'a Point> {
    points
        .iter()
        .filter(|p| {
            p.problem == problem.name
                && p.sweep != "reference"
                && p.completed()
                && p.error(problem.error).is_some()
        })
        .collect()
}

/// The error the study expects of `own` on `problem`: interpolated in log-log between the two
/// study points of the same scheme around its cell count, or beyond them extrapolated from
/// the nearest at the order fitted to them all (at least 0: an error is never assumed to fall
/// with fewer cells). `None` if the study did not run the scheme.
pub fn expected_error(points: &[Point], problem: &Problem, own: &Settings) -> Option<f64> {
    let mut same: Vec<(f64, f64)> = evidence(points, problem)
        .into_iter()
        .filter(|p| own.scheme_of(p))
        .filter_map(|p| p.error(problem.error).map(|e| (p.cells, e)))
        .filter(|&(_, e)| e > 0.0)
        .collect();
    same.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (first, last) = (*same.first()?, *same.last()?);
    let c = own.cells;
    if let Some(w) = same.windows(2).find(|w| w[0].0 <= c && c <= w[1].0) {
        let ((c0, e0), (c1, e1)) = (w[0], w[1]);
        if c1 == c0 {
            return Some(e0.max(e1));
        }
        let s = (c.ln() - c0.ln()) / (c1.ln() - c0.ln());
        return Some((e0.ln() + s * (e1.ln() - e0.ln())).exp());
    }
    // In dx, not cells: the fitted order of the error.
    let order = crate::fitted_order(&same.iter().map(|&(c, e)| (1.0 / c, e)).collect::<Vec<_>>())
        .unwrap_or(0.0)
        .max(0.0);
    let (cn, en) = if c < first.0 { first } else { last };
    Some(en * (cn / c).powf(order))
}

/// Seconds per particle-step the study measured for `kernel` and `transfer` on `problem`
/// (the median over its points), or over all its points if none ran them.
fn seconds_per_particle_step(points: &[&Point], kernel: &str, transfer: &str) -> f64 {
    let rate = |p: &&&Point| p.wall_s / p.particle_steps.max(1) as f64;
    let mut mine: Vec<f64> = points
        .iter()
        .filter(|p| p.kernel == kernel && p.transfer == transfer)
        .map(|p| rate(&p))
        .collect();
    if mine.is_empty() {
        mine = points.iter().map(|p| rate(&p)).collect();
    }
    mine.sort_by(f64::total_cmp);
    mine.get(mine.len() / 2).copied().unwrap_or(1.0)
}

/// The modelled cost of `s` in `dim` dimensions: `(ppc^(1/2))^dim cells^(dim+1) / cfl`
/// particle-steps (`s.ppc` counts a 2D study's particles per cell, so `ppc^(1/2)` per axis;
/// particles grow as cells^dim, steps as cells / cfl) at the measured seconds per
/// particle-step.
fn cost(s: &Settings, dim: usize, points: &[&Point]) -> f64 {
    f64::from(s.ppc).sqrt().powi(dim as i32) * s.cells.powi(dim as i32 + 1) / s.cfl
        * seconds_per_particle_step(points, &s.kernel, &s.transfer)
}

/// The particles per cell in `to` dimensions with the spacing of `ppc` in `from` (the same
/// count per axis): 8 in 3D is 4 in 2D, 9 in 2D is 27 in 3D. `None` when the spacing gives no
/// whole count (a random sampling's 5 per cell in 3D has no 2D lattice like it).
pub fn equivalent_ppc(ppc: u32, from: usize, to: usize) -> Option<u32> {
    let per_axis = f64::from(ppc).powf(1.0 / from as f64).round();
    let back = per_axis.powi(from as i32);
    (back == f64::from(ppc)).then(|| per_axis.powi(to as i32) as u32)
}

/// The fewest particles per cell `advise` proposes: one particle per cell breaks down (the
/// vibrating bar at dx = 0.0625 m; docs/accuracy.md), however well it scores where it runs.
pub const MIN_PPC: u32 = 2;

/// The cheapest settings that meet `tolerance` on `problem` for a body with settings `own`
/// in `dim` dimensions: the body's own, if the study expects them to meet it and nothing
/// measured is cheaper, else the cheapest study point measured to meet it with at least
/// [`MIN_PPC`] particles per cell.
pub fn advise(
    points: &[Point],
    problem: &Problem,
    own: &Settings,
    dim: usize,
    tolerance: f64,
) -> Result<Advice, StudyError> {
    if !(tolerance > 0.0 && tolerance.is_finite()) {
        return Err(StudyError::Tolerance(tolerance));
    }
    let all = evidence(points, problem);
    if all.is_empty() {
        return Err(StudyError::NoEvidence(problem.name.into()));
    }
    let own_error = expected_error(points, problem, own);
    let own_cost = cost(own, dim, &all);
    let best = all
        .iter()
        .filter(|p| p.ppc >= MIN_PPC && p.error(problem.error).is_some_and(|e| e <= tolerance))
        .map(|p| (cost(&Settings::of(p), dim, &all), *p))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let keep = own_error.is_some_and(|e| e <= tolerance) && best.is_none_or(|(c, _)| own_cost <= c);
    let advice = |proposed, evidence, c: f64| Advice {
        problem: problem.name.into(),
        measure: problem.error.into(),
        tolerance,
        own: own.clone(),
        own_error,
        proposed,
        evidence,
        cost_ratio: c / own_cost,
    };
    if keep {
        return Ok(advice(own.clone(), None, own_cost));
    }
    match best {
        Some((c, p)) => Ok(advice(Settings::of(p), Some(p.clone()), c)),
        None => {
            let closest = all
                .iter()
                .filter(|p| p.ppc >= MIN_PPC)
                .filter_map(|p| p.error(problem.error).map(|e| (e, *p)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let (e, p) = closest.ok_or_else(|| StudyError::NoEvidence(problem.name.into()))?;
            Err(StudyError::Unreachable {
                problem: problem.name.into(),
                tolerance,
                best: e,
                settings: p.settings(),
                cells: p.cells,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn point(cells: f64, ppc: u32, transfer: &str, error: f64, wall_s: f64) -> Point {
        Point {
            study: "pareto".into(),
            problem: DAM.name.into(),
            sweep: "dx".into(),
            material: "fluid".into(),
            dx: 0.1 / cells,
            cells,
            ppc,
            kernel: "quadratic".into(),
            transfer: transfer.into(),
            flip_alpha: (transfer == "flip").then_some(0.95),
            cfl: 0.5,
            errors: BTreeMap::from([("front".to_string(), error)]),
            outcome: "ok".into(),
            wall_s,
            particles: (f64::from(ppc) * cells * cells) as u64,
            substeps: (cells * 100.0) as u64,
            particle_steps: (f64::from(ppc) * cells * cells * cells * 100.0) as u64,
            peak_memory_bytes: 0,
        }
    }

    fn own(cells: f64, transfer: &str) -> Settings {
        Settings {
            cells,
            ppc: 4,
            kernel: "quadratic".into(),
            transfer: transfer.into(),
            cfl: 0.5,
        }
    }

    /// A first-order problem: error 0.8 / cells for MLS, twice that for PIC.
    fn study() -> Vec<Point> {
        let mut v = Vec::new();
        for cells in [8.0f64, 16.0, 32.0] {
            let t = cells.powi(3) * 1e-5;
            v.push(point(cells, 4, "mls", 0.8 / cells, t));
            v.push(point(cells, 4, "pic", 1.6 / cells, 0.8 * t));
            v.push(point(cells, 1, "mls", 0.01 / cells, 0.25 * t));
        }
        v
    }

    #[test]
    fn expected_error_interpolates_and_extrapolates_at_the_fitted_order() {
        let pts = study();
        let e = |cells| expected_error(&pts, &DAM, &own(cells, "mls")).expect("a scheme run");
        assert!((e(16.0) - 0.05).abs() < 1e-12);
        assert!((e(11.3137) - 0.8 / 11.3137).abs() < 1e-4, "{}", e(11.3137));
        assert!((e(64.0) - 0.0125).abs() < 1e-9, "{}", e(64.0));
        assert!((e(4.0) - 0.2).abs() < 1e-9, "{}", e(4.0));
        let cubic = Settings {
            kernel: "cubic".into(),
            ..own(16.0, "mls")
        };
        assert_eq!(expected_error(&pts, &DAM, &cubic), None);
    }

    #[test]
    fn a_loose_tolerance_keeps_or_cheapens_and_a_tight_one_takes_a_measured_point() {
        let pts = study();
        let mine = own(32.0, "mls");
        let loose = advise(&pts, &DAM, &mine, 2, 0.2).expect("advice");
        assert!(loose.cost_ratio <= 1.0, "{loose:?}");
        assert!(loose.proposed.cells < 32.0, "{loose:?}");
        let tight = advise(&pts, &DAM, &own(8.0, "pic"), 2, 0.03).expect("advice");
        let p = tight.evidence.expect("a measured point");
        assert!(p.error("front").expect("measured") <= 0.03);
        assert_eq!((p.cells, p.transfer.as_str(), p.ppc), (32.0, "mls", 4));
        // One particle per cell scores best but is never proposed.
        assert!(tight.proposed.ppc >= MIN_PPC);
        let kept = advise(&pts, &DAM, &own(8.0, "mls"), 2, 0.15).expect("advice");
        assert_eq!((kept.evidence, kept.cost_ratio), (None, 1.0));
    }

    #[test]
    fn an_unreachable_tolerance_names_the_best_measured() {
        let err = advise(&study(), &DAM, &own(8.0, "mls"), 2, 1e-4).expect_err("too tight");
        let text = err.to_string();
        assert!(text.contains("2.500e-2"), "{text}");
        assert!(matches!(
            advise(&study(), &DAM, &own(8.0, "mls"), 2, -1.0),
            Err(StudyError::Tolerance(_))
        ));
    }

    #[test]
    fn particles_per_cell_carry_their_spacing_across_dimensions() {
        assert_eq!(equivalent_ppc(8, 3, 2), Some(4));
        assert_eq!(equivalent_ppc(27, 3, 2), Some(9));
        assert_eq!(equivalent_ppc(4, 2, 3), Some(8));
        assert_eq!(equivalent_ppc(1, 2, 3), Some(1));
        assert_eq!(equivalent_ppc(9, 2, 2), Some(9));
        assert_eq!(equivalent_ppc(5, 3, 2), None);
        // In 3D, 9 per cell (2D terms) costs 27 / 8 times 4 per cell, not 9 / 4.
        let p = [point(32.0, 4, "mls", 0.1, 1.0)];
        let refs: Vec<&Point> = p.iter().collect();
        let at = |ppc| {
            cost(
                &Settings {
                    ppc,
                    ..own(32.0, "mls")
                },
                3,
                &refs,
            )
        };
        assert!((at(9) / at(4) - 27.0 / 8.0).abs() < 1e-9);
    }

    #[test]
    fn length_scales_follow_the_problem() {
        let g = [0.0, -9.8];
        assert_eq!(length_scale(&BAR, &[25.0, 1.0], &g), 25.0);
        assert_eq!(length_scale(&COLLAPSE, &[0.08, 0.16], &g), 0.16);
        assert_eq!(length_scale(&DAM, &[0.1, 0.2], &g), 0.1);
        assert_eq!(problem_for("sand"), Some(COLLAPSE));
        assert_eq!(length_scale(&SNOWBALL, &[0.2, 0.2], &g), 0.2);
        assert_eq!(problem_for("snow"), Some(SNOWBALL));
        assert_eq!(problem_for("von-mises"), None);
    }
}
