//! Known failure modes, measured: what a run just under and just over its limit looks like
//! (adaptive step), a stiff material at a fixed dt just over its limit, FLIP's noise in a
//! sloshing fluid, and one particle per cell against four and nine in an elastic drop.

use super::bisect::{Bisection, Found};
use super::drop::{Material, Problem, Run, Setup, Stepping, Stop, Watch};
use super::map::{CflMap, bisect, setup, trial_watch};
use super::{BUDGET, CFL_HI, CFL_LO, FLIP_ALPHA, PPC, Plan, Tally, transfer_label};
use crate::StudyError;
use crate::chart::{Chart, Scale, Series, Style};
use firn_math::KernelKind;
use firn_sim::Transfer;
use plotters::chart::SeriesLabelPosition;
use plotters::style::RGBColor;

/// The combinations whose runs just under and just over the limit are charted: one that fails
/// by its energy, one by the guard (on the measured map).
pub(super) const EDGES: [(Material, Transfer, KernelKind); 2] = [
    (Material::Rubber, Transfer::Mls, KernelKind::Quadratic),
    (Material::Water, Transfer::Mls, KernelKind::Quadratic),
];
/// Where a charted run over its limit stops: energy growth of 25% of the scale.
const EDGE_CAP: f64 = 0.25;
/// The transfers of the sloshing column.
pub(super) const SLOSH_TRANSFERS: [Transfer; 4] = [
    Transfer::Apic,
    Transfer::Flip { alpha: FLIP_ALPHA },
    Transfer::Flip { alpha: 1.0 },
    Transfer::Pic,
];
/// The CFL number of the sloshing column and of the particles-per-cell drops: the simulator's
/// default, well under every limit.
pub(super) const SAFE_CFL: f64 = 0.5;
/// Particles per cell of the elastic drops.
pub(super) const PPCS: [u32; 3] = [1, PPC, 9];
/// How much longer than the map's drop the particles-per-cell drops run (several bounces).
const PPC_DURATION: f64 = 2.0;

/// A run with its history and the CFL number it ran at.
#[derive(Clone, Debug)]
pub(super) struct Curve {
    /// The CFL number.
    pub cfl: f64,
    /// The run.
    pub run: Run,
}

/// A combination's runs just under and just over its limit.
#[derive(Clone, Debug)]
pub(super) struct Edge {
    /// The material.
    pub material: Material,
    /// The run at the largest passing CFL.
    pub under: Curve,
    /// The run at the smallest failing CFL.
    pub over: Curve,
}

/// Rubber at a fixed dt: the limit and the runs on each side of it.
#[derive(Clone, Debug)]
pub(super) struct FixedDt {
    /// What the bisection found.
    pub found: Found,
    /// How the smallest failing trial failed.
    pub fails_by: Option<String>,
    /// The runs just under and just over the limit (when it was bracketed).
    pub edge: Option<(Curve, Curve)>,
}

/// Every failure mode's measurements.
#[derive(Clone, Debug)]
pub(super) struct Failures {
    /// Just under and just over the limit, adaptive step.
    pub edges: Vec<Edge>,
    /// Rubber at a fixed dt.
    pub fixed: FixedDt,
    /// The sloshing column per transfer.
    pub slosh: Vec<(Transfer, Run)>,
    /// The jelly drop per particles per cell.
    pub ppc: Vec<(u32, Run)>,
    /// Every material's drop at the lowest CFL number, MLS quadratic.
    pub low: Vec<(Material, Run)>,
}

/// The most runs [`run`] makes.
pub(super) fn runs(plan: &Plan) -> usize {
    2 * EDGES.len()
        + Bisection::max_trials(CFL_LO, CFL_HI, plan.width)
        + 2
        + SLOSH_TRANSFERS.len()
        + PPCS.len()
        + Material::ALL.len()
}

/// The watch of a charted run: sampled, stopped only by the guard or `stop_above`.
fn history(plan: &Plan, stop_above: f64) -> Watch {
    Watch {
        budget: BUDGET,
        stop_above,
        samples: plan.samples,
    }
}

/// Runs every failure mode after the map.
pub(super) fn run(
    plan: &Plan,
    map: &CflMap,
    tally: &mut Tally<'_>,
) -> Result<Failures, StudyError> {
    let mut left = runs(plan);
    let mut next = || {
        left = left.saturating_sub(1);
        left
    };
    let mut edges = Vec::new();
    for (material, transfer, kernel) in EDGES {
        let entry = map.get(material, transfer, kernel);
        let (under, over) = (next(), next());
        let Some((lo, hi)) = entry.and_then(|e| e.found.passed.zip(e.found.failed)) else {
            continue;
        };
        let at = |cfl| setup(plan, material, transfer, kernel, Stepping::Cfl(cfl));
        let watch = history(plan, EDGE_CAP);
        let u = tally.run(&at(lo), watch, "cfl-history", under)?;
        let o = tally.run(&at(hi), watch, "cfl-history", over)?;
        edges.push(Edge {
            material,
            under: Curve { cfl: lo, run: u },
            over: Curve { cfl: hi, run: o },
        });
    }
    let rest = 2 + SLOSH_TRANSFERS.len() + PPCS.len() + Material::ALL.len();
    let rubber = |stepping| {
        setup(
            plan,
            Material::Rubber,
            Transfer::Mls,
            KernelKind::Quadratic,
            stepping,
        )
    };
    let b = bisect(plan, tally, "fixed-dt", rest, &|cfl| {
        rubber(Stepping::FixedCfl(cfl))
    })?;
    let (found, fails_by) = (b.found, b.fails_by);
    left = rest;
    let mut next = || {
        left = left.saturating_sub(1);
        left
    };
    let (under, over) = (next(), next());
    let edge = match found.passed.zip(found.failed) {
        Some((lo, hi)) => {
            let watch = history(plan, f64::INFINITY);
            let stepping = Stepping::FixedCfl;
            let u = tally.run(&rubber(stepping(lo)), watch, "fixed-dt-history", under)?;
            let o = tally.run(&rubber(stepping(hi)), watch, "fixed-dt-history", over)?;
            Some((Curve { cfl: lo, run: u }, Curve { cfl: hi, run: o }))
        }
        None => None,
    };
    let mut slosh = Vec::new();
    for transfer in SLOSH_TRANSFERS {
        let s = Setup {
            problem: Problem::Slosh,
            material: Material::Water,
            transfer,
            kernel: KernelKind::Quadratic,
            dx: plan.dx,
            ppc: PPC,
            duration: plan.slosh,
            stepping: Stepping::Cfl(SAFE_CFL),
        };
        let watch = history(plan, f64::INFINITY);
        slosh.push((transfer, tally.run(&s, watch, "transfer", next())?));
    }
    let mut ppc = Vec::new();
    for n in PPCS {
        let s = Setup {
            ppc: n,
            duration: PPC_DURATION * plan.duration,
            ..setup(
                plan,
                Material::Jelly,
                Transfer::Mls,
                KernelKind::Quadratic,
                Stepping::Cfl(SAFE_CFL),
            )
        };
        let watch = history(plan, f64::INFINITY);
        ppc.push((n, tally.run(&s, watch, "ppc", next())?));
    }
    // The bracket's lower end, which the bisection assumes passes and tries only when every
    // midpoint failed: does any material gain energy at a small step?
    let mut low = Vec::new();
    for material in Material::ALL {
        let s = setup(
            plan,
            material,
            Transfer::Mls,
            KernelKind::Quadratic,
            Stepping::Cfl(CFL_LO),
        );
        low.push((material, tally.run(&s, trial_watch(), "cfl-low", next())?));
    }
    Ok(Failures {
        edges,
        fixed: FixedDt {
            found,
            fails_by,
            edge,
        },
        slosh,
        ppc,
        low,
    })
}

/// The stem of the chart of `material`'s runs just under and just over its limit.
pub(super) fn edge_stem(material: Material) -> String {
    format!("stability_edge_{}", material.name())
}

/// The energy of one combination's runs just under and just over its limit.
fn edge_chart(e: &Edge) -> Chart {
    let mut series: Vec<Series> = [&e.under, &e.over]
        .into_iter()
        .enumerate()
        .map(|(k, c)| {
            let label = format!("cfl {:.3}: {}", c.cfl, verdict(&c.run));
            path(label, &c.run, k, |s| 100.0 * s.energy)
        })
        .collect();
    let end = e.under.run.time.max(e.over.run.time);
    series.push(Series {
        label: format!("budget: +{}%", 100.0 * BUDGET),
        points: vec![(0.0, 100.0 * BUDGET), (end, 100.0 * BUDGET)],
        colour: RGBColor(0, 0, 0),
        style: Style::Path,
        labels: Vec::new(),
    });
    Chart {
        stem: edge_stem(e.material),
        title: format!(
            "{} (MLS, quadratic) just under and just over its CFL limit",
            e.material.name()
        ),
        x_desc: "time (s); impact at 0.14 s".into(),
        y_desc: "E(t) - E(0), % of the initial potential energy".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Linear,
        series,
        // Where the histories leave room: a splashing fluid loses its energy steadily, a
        // bouncing solid keeps its level.
        legend: match e.material {
            Material::Water => SeriesLabelPosition::UpperRight,
            _ => SeriesLabelPosition::LowerRight,
        },
    }
}

/// A distinct colour per index (Tableau 10).
pub(super) fn colour(k: usize) -> RGBColor {
    let [r, g, b] = firn_io::categorical(k);
    RGBColor(r, g, b)
}

/// A time history of `run` as a path.
fn path(label: String, run: &Run, k: usize, y: impl Fn(&super::drop::Sample) -> f64) -> Series {
    Series {
        label,
        points: run.history.iter().map(|s| (s.t, y(s))).collect(),
        colour: colour(k),
        style: Style::Path,
        labels: Vec::new(),
    }
}

/// `passed` or how the run failed, in short, for a legend.
fn verdict(run: &Run) -> String {
    let mut parts = Vec::new();
    if let Some(t) = run.energy_exceeded_at {
        parts.push(format!("energy over budget at {t:.3} s"));
    }
    if let Some(Stop::Guard(e)) = &run.stop {
        let cause = super::guard_cause(e);
        let cause = cause.trim_start_matches("guard: ");
        parts.push(format!("{cause} at {:.3} s", run.time));
    }
    if parts.is_empty() {
        "passed".into()
    } else {
        parts.join(", then ")
    }
}

impl Failures {
    /// The charts of the failure modes.
    pub(super) fn charts(&self) -> Vec<Chart> {
        let mut charts: Vec<Chart> = self.edges.iter().map(edge_chart).collect();
        if let Some(c) = self.fixed_chart() {
            charts.push(c);
        }
        charts.extend(self.slosh_charts());
        charts.push(self.ppc_chart());
        charts
    }

    fn fixed_chart(&self) -> Option<Chart> {
        let (under, over) = self.fixed.edge.as_ref()?;
        let series = [under, over]
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let label = format!("dt = {:.3} dx / c: {}", c.cfl, verdict(&c.run));
                path(label, &c.run, k, |s| s.max_speed)
            })
            .collect();
        Some(Chart {
            stem: "stability_fixed_dt".into(),
            title: format!(
                "Rubber (c = {:.1} m/s) at a fixed dt just under and just over its limit",
                under.run.wave_speed
            ),
            x_desc: "time (s); impact at 0.14 s".into(),
            y_desc: "fastest particle speed (m/s)".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Log,
            series,
            legend: SeriesLabelPosition::UpperLeft,
        })
    }

    fn slosh_charts(&self) -> [Chart; 2] {
        let name = transfer_label;
        let noise = self
            .slosh
            .iter()
            .enumerate()
            .map(|(k, (t, r))| path(name(*t), r, k, |s| s.noise))
            .collect();
        let kinetic = self
            .slosh
            .iter()
            .enumerate()
            .map(|(k, (t, r))| path(name(*t), r, k, |s| s.kinetic))
            .collect();
        let x_desc = "time (s)".to_string();
        [
            Chart {
                stem: "stability_flip_noise".into(),
                title: format!(
                    "Collapsing water column: particle velocity noise (cfl {SAFE_CFL}, quadratic)"
                ),
                x_desc: x_desc.clone(),
                y_desc: "RMS of v_p minus its neighbours' mean (m/s)".into(),
                x_scale: Scale::Linear,
                y_scale: Scale::Log,
                series: noise,
                legend: SeriesLabelPosition::LowerRight,
            },
            Chart {
                stem: "stability_flip_kinetic".into(),
                title: "Collapsing water column: kinetic energy as it settles".into(),
                x_desc,
                y_desc: "kinetic energy / initial potential energy".into(),
                x_scale: Scale::Linear,
                y_scale: Scale::Log,
                series: kinetic,
                legend: SeriesLabelPosition::LowerLeft,
            },
        ]
    }

    fn ppc_chart(&self) -> Chart {
        let series = self
            .ppc
            .iter()
            .enumerate()
            .map(|(k, (n, r))| path(format!("{n} per cell"), r, k, |s| 100.0 * s.energy))
            .collect();
        Chart {
            stem: "stability_ppc".into(),
            title: format!("Jelly drop: energy against particles per cell (MLS, cfl {SAFE_CFL})"),
            x_desc: "time (s); impact at 0.14 s".into(),
            y_desc: "E(t) - E(0), % of the initial potential energy".into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            series,
            legend: SeriesLabelPosition::LowerLeft,
        }
    }
}
