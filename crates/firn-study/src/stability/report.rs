//! The study's `summary.md`: the limits, what fails first, the failure modes, and what a user
//! should do.

use super::drop::{BLOCK, FREE_FALL, GAP, IMPACT, Material, Run};
use super::map::{CflMap, Entry};
use super::modes::{EDGES, Failures, FixedDt, PPCS, SAFE_CFL, edge_stem};
use super::sampling::Sampled;
use super::{
    BUDGET, CFL_HI, CFL_LO, FLIP_ALPHA, KERNELS, PPC, Plan, REBOUND, TRANSFERS, failure, rebound,
    transfer_label, transfer_name,
};
use crate::Point;
use firn_math::KernelKind;
use firn_sim::Transfer;

/// A limit as a table cell.
fn limit_cell(e: Option<&Entry>) -> String {
    match e {
        None => "-".into(),
        Some(e) => match (e.found.passed, e.found.failed) {
            (None, _) => "none".into(),
            (Some(l), None) => format!(">= {l:.2}"),
            (Some(l), Some(_)) => format!("{l:.2} {}", if e.energy_first() { "E" } else { "G" }),
        },
    }
}

/// The introduction: the problem, the pass criterion, the bisection.
fn intro(plan: &Plan) -> String {
    format!(
        "# stability{quick}\n\n\
         Where explicit MPM fails. A {BLOCK} m square block of each material (the presets of \
         the same names: water, jelly, rubber, snow, sand) is dropped {GAP} m onto the floor of \
         a 0.5 m x 0.6 m box (2D, separating walls, g = 9.8 m/s^2) and simulated for \
         {duration} s: it lands at 1.4 m/s after {IMPACT} s, then bounces, splashes or \
         settles. dx = {dx} m ({cells} cells across the block), {PPC} jittered particles per \
         cell. The CFL number k sets every step: dt = k dx / (c + |v|max), the simulator's \
         adaptive rule with c the fastest wave speed (the study steps the simulation itself, \
         so k may exceed the scene file's limit of 1).\n\n\
         A run **passes** when it reaches its end with the divergence guard silent and its \
         mechanical energy E = kinetic + gravitational potential never more than {budget}% of \
         the reference scale above E(0). The scale is the initial potential energy above the \
         floor, M g (y_cm - y_floor); E(0) is all potential (the block starts at rest and \
         undeformed). Stored elastic energy is left out, so E is a lower bound of the total \
         energy, which physics only dissipates: E above E(0) is energy the scheme made. \
         (Symplectic Euler loses 1/2 g^2 dt^2 per unit mass per step in free fall, so a large \
         step has some slack before it shows.)\n\n\
         The largest passing k of each combination is found by bisection of [{CFL_LO}, \
         {CFL_HI}], halved geometrically until the failing k is within {width}% of the passing \
         one: {CFL_HI} first, {CFL_LO} only if every midpoint failed. Bisection assumes that \
         passing is monotone in k; every trial is in `points.csv` (sweep `cfl`). A limit is \
         where this scene stays sound for this long: an instability that grows slowly can \
         outlast a short run, so a longer run's limit can be lower.\n\n",
        quick = if plan.quick { " (--quick)" } else { "" },
        duration = plan.duration,
        dx = plan.dx,
        cells = BLOCK / plan.dx,
        budget = 100.0 * BUDGET,
        width = 100.0 * plan.width,
    )
}

/// The table of limits: rows materials, columns transfer and kernel.
fn limits_table(map: &CflMap) -> String {
    let mut s = format!(
        "## Largest stable CFL number\n\n\
         E: the first failure just above the limit was the energy budget; G: the divergence \
         guard. FLIP is FLIP {FLIP_ALPHA}.\n\n| material | model |"
    );
    for kernel in KERNELS {
        for t in TRANSFERS {
            s += &format!(" {} {kernel} |", transfer_label(t));
        }
    }
    s += "\n|---|---|";
    s += &"---|".repeat(KERNELS.len() * TRANSFERS.len());
    s += "\n";
    for m in Material::ALL {
        s += &format!("| {} | {} |", m.name(), m.model());
        for kernel in KERNELS {
            for t in TRANSFERS {
                s += &format!(" {} |", limit_cell(map.get(m, t, kernel)));
            }
        }
        s += "\n";
    }
    s
}

/// The table of the first failure of every combination.
fn failures_table(map: &CflMap) -> String {
    let mut s = "\n## What fails first\n\nThe trial at the smallest failing CFL number of each \
                 combination (just above its limit), and what stopped it.\n\n\
                 | material | kernel | transfer | limit | failed at | failure |\n\
                 |---|---|---|---|---|---|\n"
        .to_string();
    for e in &map.entries {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            e.material.name(),
            e.kernel,
            transfer_name(e.transfer),
            e.found.passed.map_or("none".into(), |l| format!("{l:.3}")),
            e.found.failed.map_or("-".into(), |f| format!("{f:.3}")),
            e.fails_by.as_deref().unwrap_or("-"),
        );
    }
    s
}

/// The names of the materials with an entry that `pick` selects, or `none`.
fn materials_where(map: &CflMap, pick: impl Fn(&Entry) -> bool) -> String {
    let names: Vec<&str> = Material::ALL
        .iter()
        .filter(|&&m| map.entries.iter().any(|e| e.material == m && pick(e)))
        .map(|m| m.name())
        .collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// The range and the comparisons of the limits.
fn limit_observations(map: &CflMap) -> String {
    let limits: Vec<(&Entry, f64)> = map
        .entries
        .iter()
        .filter_map(|e| e.found.passed.map(|l| (e, l)))
        .collect();
    let mut s = String::new();
    if let Some((e, l)) = limits.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
        let under_one = limits.iter().filter(|x| x.1 < 1.0).count();
        s += &format!(
            "- The smallest limit is {l:.2} ({} {} {}), the largest {:.2}. The default cfl \
             {SAFE_CFL} is {}; the scene file's cap of 1 is over {under_one} of the {} limits \
             ({}).\n",
            e.material.name(),
            transfer_name(e.transfer),
            e.kernel,
            limits.iter().map(|x| x.1).fold(0.0, f64::max),
            if *l > SAFE_CFL {
                format!("under every limit, by {:.2} times at least", l / SAFE_CFL)
            } else {
                "over the smallest".into()
            },
            map.entries.len(),
            materials_where(map, |e| e.found.passed.is_some_and(|l| l < 1.0)),
        );
    }
    let none = map
        .entries
        .iter()
        .filter(|e| e.found.passed.is_none())
        .count();
    if none > 0 {
        s += &format!("- {none} combinations failed even at CFL {CFL_LO}.\n");
    }
    let ratios: Vec<f64> = map
        .entries
        .iter()
        .filter(|e| e.kernel == KernelKind::Quadratic)
        .filter_map(|e| {
            let cubic = map.get(e.material, e.transfer, KernelKind::Cubic)?;
            Some(cubic.found.passed? / e.found.passed?)
        })
        .collect();
    if !ratios.is_empty() {
        s += &format!(
            "- The cubic kernel's limit is {:.2} to {:.2} times the quadratic's (mean {:.2}) \
             at the same dx.\n",
            ratios.iter().copied().fold(f64::MAX, f64::min),
            ratios.iter().copied().fold(0.0, f64::max),
            ratios.iter().sum::<f64>() / ratios.len() as f64
        );
    }
    for kernel in KERNELS {
        let means: Vec<String> = TRANSFERS
            .iter()
            .filter_map(|&t| {
                let l: Vec<f64> = Material::ALL
                    .iter()
                    .filter_map(|&m| map.get(m, t, kernel)?.found.passed)
                    .collect();
                let mean = l.iter().sum::<f64>() / l.len().max(1) as f64;
                (!l.is_empty()).then(|| format!("{} {mean:.2}", transfer_label(t)))
            })
            .collect();
        s += &format!(
            "- Mean limit over the materials, {kernel}: {}.\n",
            means.join(", ")
        );
    }
    s
}

/// How and when the combinations fail.
fn failure_observations(map: &CflMap) -> String {
    let n = map.entries.len();
    let energy = map.entries.iter().filter(|e| e.energy_first()).count();
    let early = |e: &Entry| e.fails_at.is_some_and(|t| t < FREE_FALL);
    let in_fall = map.entries.iter().filter(|e| early(e)).count();
    format!(
        "- The energy budget failed first in {energy} of {n} combinations ({}); the guard in \
         the rest. A stiff body that goes unstable gains energy before any particle inverts, \
         and only the energy check sees it then (see the fixed-dt failure below).\n\
         - {in_fall} of {n} first failures came in free fall, before the floor was in any \
         stencil's reach (t < {FREE_FALL} s; {}): a stress-free body went unstable on its own. \
         The others failed at the impact (from {IMPACT} s, or a little before through the \
         stencils) or while settling.\n",
        materials_where(map, Entry::energy_first),
        materials_where(map, early),
    )
}

/// What the trials that passed gained, and the runs at the lowest CFL number.
fn growth_observations(points: &[Point], f: &Failures) -> String {
    let grew: Vec<&Point> = points
        .iter()
        .filter(|p| p.sweep == "cfl" && p.completed())
        .filter(|p| p.error("energy_growth").is_some_and(|g| g > 0.0))
        .collect();
    let passed = points
        .iter()
        .filter(|p| p.sweep == "cfl" && p.completed())
        .count();
    let mut s = match grew.iter().min_by(|a, b| a.cfl.total_cmp(&b.cfl)) {
        None => format!("- No passing trial ({passed}) gained any energy over E(0).\n"),
        Some(first) => {
            let mut names: Vec<&str> = grew.iter().map(|p| p.material.as_str()).collect();
            names.sort();
            names.dedup();
            format!(
                "- {} of {passed} passing trials gained some energy over E(0), within the \
                 budget ({}), the smallest k {:.3} ({} {} {}, +{:.2}%): an instability that \
                 starts under the limit but stays small (snow's plasticity caps the burst), so \
                 there the limit is where the burst stays under {}%.\n",
                grew.len(),
                names.join(", "),
                first.cfl,
                first.material,
                first.transfer,
                first.kernel,
                100.0 * first.error("energy_growth").unwrap_or(0.0),
                100.0 * BUDGET,
            )
        }
    };
    let low: Vec<String> = f
        .low
        .iter()
        .map(|(m, r)| match failure(r) {
            None => format!("{} {:+.1e}", m.name(), r.energy_growth),
            Some(x) => format!("{} failed: {x}", m.name()),
        })
        .collect();
    s += &format!(
        "- At k = {CFL_LO} (MLS quadratic, sweep `cfl-low`) the largest energy growth over \
         E(0), relative to the scale, is: {}.\n",
        low.join(", ")
    );
    s
}

/// The runs just under and just over the limit.
fn edges(f: &Failures) -> String {
    let mut s = String::new();
    for e in &f.edges {
        s += &format!(
            "- **Just under and just over the limit** (`{}`), {} MLS quadratic, rerun with \
             its history: at k = {:.3} it {}; at k = {:.3} it failed: {}.\n",
            edge_stem(e.material),
            e.material.name(),
            e.under.cfl,
            failure(&e.under.run).map_or("passed".into(), |x| format!("failed: {x}")),
            e.over.cfl,
            failure(&e.over.run).unwrap_or_else(|| "(passed when rerun)".into()),
        );
    }
    s + &format!(
        "  What to do: stay well under the limit (the default {SAFE_CFL} is); near it a run \
         can gain energy for a while before the guard fires.\n"
    )
}

/// The fixed-dt paragraph.
fn fixed_dt(fixed: &FixedDt) -> String {
    let (Some((under, over)), Some(lo), Some(hi)) =
        (&fixed.edge, fixed.found.passed, fixed.found.failed)
    else {
        return format!(
            "- **A stiff material at a fixed dt**: the bisection did not bracket a limit \
             (found {:?}); no chart.\n",
            fixed.found
        );
    };
    let peak = |r: &Run| r.history.iter().map(|s| s.max_speed).fold(0.0, f64::max);
    let c = under.run.wave_speed;
    // At the impact speed a particle moves 1.4 dt / dx = 1.4 k / c cells per step.
    let cells = 1.4 * hi / c;
    let accepted = if hi <= 1.0 {
        "which is over this limit".to_string()
    } else if lo >= 1.0 {
        "which is under this limit here".to_string()
    } else {
        format!("which is at this limit (between the passing {lo:.3} and the failing {hi:.3})")
    };
    format!(
        "- **A stiff material at a fixed dt** (`stability_fixed_dt`): rubber (c = {c:.1} m/s), \
         MLS quadratic, dt = k dx / c held fixed. Its limit is k = {lo:.3} (the trial at \
         {hi:.3}: {}). Rerun with its history: just under, the fastest particle peaks at \
         {:.2} m/s; just over, at {:.1} m/s ({}). The simulator accepts a fixed dt up to cfl \
         dx / (c + |v|max) with cfl <= 1, that is up to dx / c, {accepted}; its fixed-dt check \
         (the fastest particle moving more than a cell per step) cannot see this failure: at \
         the impact speed a particle moves {cells:.3} cells per step. The elastic wave, not \
         the motion, sets the limit, and the guard speaks only once particles invert. What to \
         do: keep a fixed dt under about {lo:.2} dx / c of the stiffest material (half that for \
         margin), or use the adaptive step.\n",
        fixed.fails_by.as_deref().unwrap_or("-"),
        peak(&under.run),
        peak(&over.run),
        failure(&over.run).unwrap_or_else(|| "passed when rerun".into()),
    )
}

/// The sloshing column's noise paragraph.
fn flip_noise(f: &Failures) -> String {
    let of = |t: Transfer| {
        f.slosh
            .iter()
            .find(|(x, _)| *x == t)
            .map(|(_, r)| (r.late_noise, r.late_kinetic))
    };
    let (Some(apic), Some(flip), Some(pure), Some(pic)) = (
        of(Transfer::Apic),
        of(Transfer::Flip { alpha: FLIP_ALPHA }),
        of(Transfer::Flip { alpha: 1.0 }),
        of(Transfer::Pic),
    ) else {
        return String::new();
    };
    format!(
        "- **FLIP's noise** (`stability_flip_noise`, `stability_flip_kinetic`): a water column \
         (0.2 m x 0.3 m) collapsing in the box at cfl {SAFE_CFL}, quadratic. Over the last \
         fifth of the run, the particle velocity noise (RMS of each particle's velocity minus \
         the mean of its neighbours in the 3 x 3 cells around it) is {:.3} m/s for FLIP 1, \
         {:.3} for FLIP {FLIP_ALPHA}, {:.3} for APIC and {:.4} for PIC; the kinetic energy \
         {:.2e}, {:.2e}, {:.2e} and {:.2e} of the initial potential. Pure FLIP is {:.1} times \
         as noisy as APIC and does not settle: its kinetic energy is that noise (APIC's and \
         FLIP {FLIP_ALPHA}'s is the slosh, which rises and falls). What to do: keep flip_alpha \
         at or below {FLIP_ALPHA}, or use APIC or MLS; PIC is quiet because it damps the flow \
         itself.\n",
        pure.0,
        flip.0,
        apic.0,
        pic.0,
        pure.1,
        flip.1,
        apic.1,
        pic.1,
        pure.0 / apic.0.max(1e-12),
    )
}

/// The particles-per-cell paragraph.
fn ppc(f: &Failures) -> String {
    let kept: Vec<String> = f
        .ppc
        .iter()
        .map(|(n, r)| {
            rebound(r).map_or(format!("{n} ppc -"), |e| {
                format!("{n} ppc {:+.0}%", 100.0 * e)
            })
        })
        .collect();
    let failed: Vec<String> = f
        .ppc
        .iter()
        .filter_map(|(n, r)| failure(r).map(|x| format!("{n} ppc: {x}")))
        .collect();
    format!(
        "- **Particles per cell** (`stability_ppc`): the jelly drop (MLS quadratic, cfl \
         {SAFE_CFL}) at {PPCS:?} particles per cell. E(t) - E(0) in the flight after the first \
         bounce ({} to {} s): {}. {}One particle per cell is stable here but damps the bounce \
         the most. What to do: use at least {PPC} particles per cell for bodies whose motion \
         should persist.\n",
        REBOUND.0,
        REBOUND.1,
        kept.join(", "),
        if failed.is_empty() {
            String::new()
        } else {
            format!("Failures: {}. ", failed.join("; "))
        },
    )
}

/// What a user should do, in short.
fn recommendations(map: &CflMap, f: &Failures) -> String {
    let smallest = map
        .entries
        .iter()
        .filter_map(|e| e.found.passed)
        .fold(f64::INFINITY, f64::min);
    let fixed = f
        .fixed
        .found
        .passed
        .map_or("-".into(), |l| format!("{l:.2}"));
    format!(
        "\n## Recommendations\n\n\
         - Keep the adaptive step's cfl at the default {SAFE_CFL}: the smallest limit here is \
         {smallest:.2}. Do not take it to 1 (the scene file's cap) with {}: they have limits \
         under 1 here.\n\
         - Prefer MLS or APIC: PIC and FLIP {FLIP_ALPHA} fail at smaller CFL numbers, FLIP \
         most of all with fluids. The cubic kernel tolerates a larger CFL number at the same dx \
         (and costs more per step).\n\
         - A fixed dt: at most about {fixed} dx / c of the stiffest material, better half \
         that.\n\
         - flip_alpha at most {FLIP_ALPHA}; pure FLIP never settles.\n\
         - At least {PPC} particles per cell for elastic bodies: one per cell damps them, \
         rings in its strain and tears first when stretched; 4 per cell tear past a stretch of \
         about 1.5, 9 past about 2 (`stability_fracture`).\n\
         - Read stresses and contact forces at least 2 cells (3 with the cubic kernel) from a \
         wall.\n\
         - A run that gains mechanical energy (kinetic + potential above its start) is over \
         its limit even while the guard is silent.\n",
        materials_where(map, |e| e.found.passed.is_some_and(|l| l < 1.0)),
    )
}

/// The study's `summary.md`.
pub(super) fn markdown(
    plan: &Plan,
    map: &CflMap,
    f: &Failures,
    sampled: &Sampled,
    points: &[Point],
) -> String {
    let mut s = intro(plan);
    s += &limits_table(map);
    s += &failures_table(map);
    s += "\n## Observations\n\n";
    s += &limit_observations(map);
    s += &failure_observations(map);
    s += &growth_observations(points, f);
    s += "\n## Failure modes\n\n";
    s += &edges(f);
    s += &fixed_dt(&f.fixed);
    s += &flip_noise(f);
    s += &ppc(f);
    s += &sampled.markdown(plan);
    s += &recommendations(map, f);
    let wall: f64 = points.iter().map(|p| p.wall_s).sum();
    s += &format!(
        "\n{} runs, {wall:.1} s of simulation wall time. Charts: `stability_cfl_map` (heatmap), \
         `{}` and `{}` (MLS quadratic), `stability_fixed_dt`, \
         `stability_flip_noise`, `stability_flip_kinetic`, `stability_ppc`, \
         `stability_ppc_ringing`, `stability_fracture`, `stability_wall_stress` (`.png`, \
         `.svg`); every run in `points.csv` and `points.json` (sweeps `cfl`, `cfl-history`, \
         `fixed-dt`, `fixed-dt-history`, `transfer`, `ppc`, `cfl-low`, `ringing`, `fracture`, \
         `wall`).\n",
        points.len(),
        edge_stem(EDGES[0].0),
        edge_stem(EDGES[1].0),
    );
    s
}
