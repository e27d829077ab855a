//! The `energy` study's `summary.md`: the table of losses and what the measured numbers say,
//! every statement computed from the points.

use super::{COLLISION, DAM, Kind, PROBLEMS, Problem, SCHEMES};
use crate::point::Point;
use firn_validate::{COLLISION_END, DAM_END, DAM_SURGE_TIME};

/// `x` as a percentage with three significant digits, `-` if not measured.
fn pct(x: Option<f64>) -> String {
    match x {
        Some(0.0) => "0".into(),
        Some(x) if x.abs() >= 0.1 => format!("{:.1}%", 100.0 * x),
        Some(x) if x.abs() >= 0.01 => format!("{:.2}%", 100.0 * x),
        Some(x) => format!("{:.2e}", x),
        None => "-".into(),
    }
}

/// The point of `problem` at `cells` with transfer `label`.
fn find<'a>(points: &'a [Point], problem: &str, cells: f64, label: &str) -> Option<&'a Point> {
    points
        .iter()
        .find(|p| p.problem == problem && p.cells == cells && p.transfer == label)
}

/// The resolutions `problem` ran at, coarsest first.
fn resolutions(points: &[Point], problem: &str) -> Vec<f64> {
    let mut cells: Vec<f64> = points
        .iter()
        .filter(|p| p.problem == problem)
        .map(|p| p.cells)
        .collect();
    cells.sort_by(f64::total_cmp);
    cells.dedup();
    cells
}

/// The table of every point.
fn table(points: &[Point]) -> String {
    let mut s = String::from(
        "| problem | cells | transfer | energy loss | loss before the far wall | largest gain \
         (time-centred) | largest gain (plain) | largest affine share | steps | wall (s) | \
         outcome |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {} |\n",
            p.problem,
            p.cells,
            p.transfer,
            pct(p.error("energy_loss")),
            pct(p.error("energy_loss_surge")),
            pct(p.error("energy_gain_max")),
            pct(p.error("energy_gain_max_plain")),
            pct(p.error("affine_max")),
            p.substeps,
            p.wall_s,
            p.outcome
        );
    }
    s
}

/// What the losses of `problem` under `error` show: the transfers in order of loss at the
/// finest resolution, PIC against MLS and APIC at every resolution, and each transfer's loss
/// from the coarsest resolution to the finest.
fn findings(points: &[Point], problem: &Problem, error: &str, what: &str) -> String {
    let cells = resolutions(points, problem.name);
    let (Some(&coarse), Some(&fine)) = (cells.first(), cells.last()) else {
        return String::new();
    };
    let loss = |c: f64, label: &str| find(points, problem.name, c, label)?.error(error);
    let mut ranked: Vec<(&str, f64)> = SCHEMES
        .iter()
        .filter_map(|s| loss(fine, s.label).map(|l| (s.label, l)))
        .collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
    let order: Vec<String> = ranked
        .iter()
        .map(|(l, x)| format!("{} {}", l.to_uppercase(), pct(Some(*x))))
        .collect();
    let mut s = format!(
        "- {what} at {fine} cells, least to most: {}.\n",
        order.join(", ")
    );
    let ratios: Vec<String> = cells
        .iter()
        .filter_map(|&c| {
            let pic = loss(c, "pic")?;
            Some(format!(
                "{:.1} and {:.1} times at {c} cells",
                pic / loss(c, "mls")?,
                pic / loss(c, "apic")?
            ))
        })
        .collect();
    if !ratios.is_empty() {
        s += &format!(
            "- PIC's loss over MLS's and over APIC's: {} ({what}).\n",
            ratios.join(", ")
        );
    }
    if coarse < fine {
        let trend: Vec<String> = SCHEMES
            .iter()
            .filter_map(|sc| {
                let (a, b) = (loss(coarse, sc.label)?, loss(fine, sc.label)?);
                Some(format!(
                    "{} {} -> {}",
                    sc.label.to_uppercase(),
                    pct(Some(a)),
                    pct(Some(b))
                ))
            })
            .collect();
        s += &format!(
            "- From {coarse} to {fine} cells: {} ({what}).\n",
            trend.join(", ")
        );
    }
    s
}

/// The largest of `error` over `points`.
fn largest<'a>(points: &'a [Point], error: &str) -> Option<(f64, &'a Point)> {
    points
        .iter()
        .filter_map(|p| p.error(error).map(|e| (e, p)))
        .max_by(|a, b| a.0.total_cmp(&b.0))
}

/// `p` in words: `dam-break, 8 cells, mls`.
fn name(p: &Point) -> String {
    format!("{}, {} cells, {}", p.problem, p.cells, p.transfer)
}

/// The budget's checks over every run: the largest gains with either total, and the largest
/// affine share (what the diagnostics' kinetic energy would leave out).
fn checks(points: &[Point]) -> String {
    let mut s = String::new();
    if let Some((g, p)) = largest(points, "energy_gain_max") {
        s += &format!(
            "- The time-centred total never rose above its start by more than {} ({}).",
            pct(Some(g)),
            name(p)
        );
    }
    if let Some((g, p)) = largest(points, "energy_gain_max_plain") {
        s += &format!(
            " The plain total after each step rose by up to {} ({}): the swing of the \
             staggered stepper, which the time-centred sum removes.\n",
            pct(Some(g)),
            name(p)
        );
    }
    if let Some((a, p)) = largest(points, "affine_max") {
        s += &format!(
            "- The affine kinetic energy of APIC and MLS, `1/2 m D_s |C|^2`, reached {} of the \
             initial total ({}); the budget counts it (the simulation's diagnostics do not), \
             so those transfers are not charged with it as a loss.\n",
            pct(Some(a)),
            name(p)
        );
    }
    let failed: Vec<String> = points
        .iter()
        .filter(|p| !p.completed())
        .map(|p| format!("{}: {}", name(p), p.outcome))
        .collect();
    if !failed.is_empty() {
        s += &format!(
            "- Runs stopped early (no loss given): {}.\n",
            failed.join("; ")
        );
    }
    s
}

/// The dam break's loss at impact: the loss at the end less the loss before the far wall, per
/// transfer at the finest resolution.
fn impact(points: &[Point]) -> String {
    let Some(&fine) = resolutions(points, DAM.name).last() else {
        return String::new();
    };
    let parts: Vec<String> = SCHEMES
        .iter()
        .filter_map(|sc| {
            let p = find(points, DAM.name, fine, sc.label)?;
            let (end, surge) = (p.error("energy_loss")?, p.error("energy_loss_surge")?);
            Some(format!(
                "{} {}",
                sc.label.to_uppercase(),
                pct(Some(end - surge))
            ))
        })
        .collect();
    format!(
        "- From t = {DAM_SURGE_TIME:.3} s to the end (the impact on the far wall, the run-up and \
         the fall back onto the floor) the dam break loses, at {fine} cells: {}.\n",
        parts.join(", ")
    )
}

/// The study's `summary.md`.
pub(super) fn markdown(points: &[Point], quick: bool) -> String {
    let mut s = format!(
        "# energy{}\n\nThe energy budget over time of every transfer (quadratic kernel, 4 \
         particles per cell, CFL 0.5), on two problems:\n\n\
         - **{}**: Sulsky, Chen and Schreyer's 1994 test, two neo-Hookean discs (radius 0.2 m, \
         E = 1000 Pa, nu = 0.3, rho = 1000 kg/m^3) meeting at 0.1414 m/s each, no gravity, no \
         wall touched, for {COLLISION_END} s: they touch, rebound and part. The continuum \
         keeps its energy; every loss is the numerics'.\n\
         - **{}**: the `dam_break_run` water column (0.1 m wide, 0.2 m high, Tait water of \
         sound speed 10 m/s) collapsing in a tank with slip walls, for {DAM_END} s. The walls \
         are still and the fluid has no viscosity, so the total can only decrease; what it \
         loses is numerical dissipation plus the impact on the far wall (its slip nodes zero \
         the water's normal velocity: an inelastic contact, as the real splash dissipates in \
         turbulence). `loss before the far wall` is at t = {DAM_SURGE_TIME:.3} s, while the \
         surge still runs over the dry floor, where the ideal flow loses nothing: that part \
         is numerical only. Gravitational energy is measured above y = 3 dx, the top of the \
         floor's wall nodes where the column stands; settling water sinks up to a cell below \
         it into the wall layer, which counts as a loss.\n\n\
         Cells count across {} and {}. Energies are relative to the initial total `E0`; the \
         total is time-centred, `K(v^n+1) + (U^n + U^n+1) / 2` with `K` the kinetic energy \
         after the step (with APIC's and MLS's affine part) and `U` the elastic plus \
         gravitational energy before and after it. `energy loss` is `(E0 - E_end) / E0`, the \
         largest gain the largest `(E(t) - E0) / E0` (0: never above the start), `plain` the \
         same of the total after each step.\n\n## Losses\n\n",
        if quick { " (--quick)" } else { "" },
        COLLISION.name,
        DAM.name,
        COLLISION.length_scale,
        DAM.length_scale,
    );
    s += &table(points);
    s += "\n## What the numbers show\n\n";
    for problem in PROBLEMS {
        s += &format!("### {}\n\n", problem.name);
        s += &findings(points, &problem, "energy_loss", "energy loss");
        if problem.kind == Kind::Dam {
            s += &findings(
                points,
                &problem,
                "energy_loss_surge",
                "loss before the far wall",
            );
            s += &impact(points);
        }
        s += "\n";
    }
    s += "### The budget\n\n";
    s += &checks(points);
    s += "\n## For a user\n\n";
    s += &advice(points);
    s += "\nCharts: `energy_elastic-collision`, `energy_dam-break` (the time-centred total of \
          every transfer at the finest resolution), `energy_budget_elastic-collision`, \
          `energy_budget_dam-break` (kinetic, elastic, gravitational and total of MLS) as \
          `.png` and `.svg`; every point in `points.csv` and `points.json`; the time series in \
          `energy_history.csv`.\n";
    s
}

/// The losses (one error) of every transfer of one problem at one resolution, by label.
type Losses<'a> = &'a dyn Fn(&str) -> Option<f64>;

/// Whether `holds` is true of the losses (`error`) of every problem at every resolution where
/// it could be judged, and was judged at least once.
fn everywhere(points: &[Point], error: &str, holds: fn(Losses<'_>) -> Option<bool>) -> bool {
    let mut seen = false;
    for problem in PROBLEMS {
        for c in resolutions(points, problem.name) {
            let loss = |label: &str| find(points, problem.name, c, label)?.error(error);
            match holds(&loss) {
                Some(true) => seen = true,
                Some(false) => return false,
                None => {}
            }
        }
    }
    seen
}

/// Whether PIC loses at least as much as every other transfer.
fn pic_loses_most(loss: Losses<'_>) -> Option<bool> {
    let pic = loss("pic")?;
    Some(
        SCHEMES
            .iter()
            .all(|s| loss(s.label).is_none_or(|l| l <= pic)),
    )
}

/// Whether PIC loses more than twice what MLS and APIC lose.
fn pic_loses_twice(loss: Losses<'_>) -> Option<bool> {
    Some(loss("pic")? > 2.0 * loss("mls")?.max(loss("apic")?))
}

/// Whether pure FLIP loses no more than any other transfer.
fn flip_loses_least(loss: Losses<'_>) -> Option<bool> {
    let flip = loss("flip-1")?;
    Some(
        SCHEMES
            .iter()
            .all(|s| loss(s.label).is_none_or(|l| l >= flip)),
    )
}

/// Whether `label`'s loss falls with every refinement of the collision.
fn falls_with_refinement(points: &[Point], label: &str) -> bool {
    let losses: Vec<f64> = resolutions(points, COLLISION.name)
        .into_iter()
        .filter_map(|c| find(points, COLLISION.name, c, label)?.error("energy_loss"))
        .collect();
    losses.len() > 1 && losses.windows(2).all(|w| w[1] < w[0])
}

/// What the measured losses mean for choosing a transfer; each statement only where every
/// problem and resolution measured it.
fn advice(points: &[Point]) -> String {
    let mut s = String::new();
    if everywhere(points, "energy_loss", pic_loses_most) {
        s += "- PIC, which averages the particles' velocities onto the grid and back every \
              step, loses the most energy on every problem and resolution here";
        if everywhere(points, "energy_loss_surge", pic_loses_twice) {
            s += " (on the dam break's surge, more than twice what MLS and APIC lose)";
        }
        s += ": use it where damping is wanted, not to keep a vibration or a splash.\n";
    }
    if ["mls", "apic"]
        .iter()
        .all(|l| falls_with_refinement(points, l))
    {
        s += "- MLS's and APIC's losses on the collision fall with every refinement: a finer \
              grid buys their dissipation down.\n";
    }
    if everywhere(points, "energy_loss", flip_loses_least) {
        s += "- Pure FLIP (fraction 1) loses the least energy on every problem and resolution \
              here (its particles keep their own velocities and take only the grid's change); \
              the noise it is known for is not measured by this study.\n";
    }
    s += "- A dam break's water comes to rest by its impact as well as by the numerics; the \
          loss before the far wall is the part an ideal fluid would not have.\n";
    s
}
