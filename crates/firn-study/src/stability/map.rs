//! The CFL map: for every material, kernel and transfer, the largest CFL number at which the
//! dropped block passes, found by bisection; and its heatmap.

use super::bisect::{Bisection, Found};
use super::drop::{Material, Problem, Setup, Stepping, Watch};
use super::{
    BUDGET, CFL_HI, CFL_LO, KERNELS, Limit, PPC, Plan, TRANSFERS, Tally, failure, passed,
    transfer_label, transfer_name,
};
use crate::{Heatmap, StudyError};
use firn_math::KernelKind;
use firn_sim::Transfer;

/// The bisection of one combination.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Entry {
    /// The material.
    pub material: Material,
    /// The transfer.
    pub transfer: Transfer,
    /// The kernel.
    pub kernel: KernelKind,
    /// What the bisection found.
    pub found: Found,
    /// How the trial at the smallest failing CFL failed (`None` if none failed).
    pub fails_by: Option<String>,
    /// When it failed (s): where its energy left the budget, or the guard fired.
    pub fails_at: Option<f64>,
}

impl Entry {
    /// Whether the first failure above the limit was the energy budget (not the guard).
    pub(super) fn energy_first(&self) -> bool {
        self.fails_by
            .as_deref()
            .is_some_and(|f| f.starts_with("energy"))
    }
}

/// Every combination's bisection, in the map's order (material, kernel, transfer).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct CflMap {
    /// The entries.
    pub entries: Vec<Entry>,
}

impl CflMap {
    /// The entry of one combination.
    pub(super) fn get(
        &self,
        material: Material,
        transfer: Transfer,
        kernel: KernelKind,
    ) -> Option<&Entry> {
        self.entries
            .iter()
            .find(|e| e.material == material && e.transfer == transfer && e.kernel == kernel)
    }

    /// The `--json` line's limits.
    pub(super) fn limits(&self) -> Vec<Limit> {
        self.entries
            .iter()
            .map(|e| Limit {
                transfer: transfer_name(e.transfer),
                kernel: e.kernel.to_string(),
                material: e.material.name().into(),
                cfl_max: e.found.passed,
            })
            .collect()
    }
}

/// The combinations in the map's order.
fn combos() -> Vec<(Material, KernelKind, Transfer)> {
    let mut out = Vec::new();
    for material in Material::ALL {
        for kernel in KERNELS {
            for transfer in TRANSFERS {
                out.push((material, kernel, transfer));
            }
        }
    }
    out
}

/// The drop of the map at `cfl`.
pub(super) fn setup(
    plan: &Plan,
    material: Material,
    transfer: Transfer,
    kernel: KernelKind,
    stepping: Stepping,
) -> Setup {
    Setup {
        problem: Problem::Drop,
        material,
        transfer,
        kernel,
        dx: plan.dx,
        ppc: PPC,
        duration: plan.duration,
        stepping,
    }
}

/// The watch of a bisection trial: it stops at the first step over the budget.
pub(super) fn trial_watch() -> Watch {
    Watch {
        budget: BUDGET,
        stop_above: BUDGET,
        samples: 0,
    }
}

/// What a bisection found, with the first failure above the limit.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Bracketed {
    /// The bracket.
    pub found: Found,
    /// How the trial at the smallest failing CFL failed.
    pub fails_by: Option<String>,
    /// When it failed (s).
    pub fails_at: Option<f64>,
}

/// Bisects the CFL number of `setup_at` (a setup for each CFL number) to `plan.width`,
/// recording each trial in `sweep`, with `after` runs at most still to come once it is done.
pub(super) fn bisect(
    plan: &Plan,
    tally: &mut Tally<'_>,
    sweep: &str,
    after: usize,
    setup_at: &dyn Fn(f64) -> Setup,
) -> Result<Bracketed, StudyError> {
    let mut b = Bisection::new(CFL_LO, CFL_HI, plan.width);
    let mut failures: Vec<(f64, Option<String>, Option<f64>)> = Vec::new();
    while let Some(cfl) = b.next() {
        let rest = b.remaining().saturating_sub(1) + after;
        let run = tally.run(&setup_at(cfl), trial_watch(), sweep, rest)?;
        b.record(passed(&run));
        failures.push((cfl, failure(&run), run.failed_at()));
    }
    let found = b.found().unwrap_or(Found {
        passed: None,
        failed: None,
    });
    let first = found
        .failed
        .and_then(|hi| failures.into_iter().find(|(cfl, _, _)| *cfl == hi));
    let (fails_by, fails_at) = first.map_or((None, None), |(_, by, at)| (by, at));
    Ok(Bracketed {
        found,
        fails_by,
        fails_at,
    })
}

/// Runs the map, with `after` runs at most to come once it is done.
pub(super) fn run(plan: &Plan, tally: &mut Tally<'_>, after: usize) -> Result<CflMap, StudyError> {
    let combos = combos();
    let max = Bisection::max_trials(CFL_LO, CFL_HI, plan.width);
    let mut entries = Vec::with_capacity(combos.len());
    for (k, &(material, kernel, transfer)) in combos.iter().enumerate() {
        let later = (combos.len() - k - 1) * max + after;
        let b = bisect(plan, tally, "cfl", later, &|cfl| {
            setup(plan, material, transfer, kernel, Stepping::Cfl(cfl))
        })?;
        entries.push(Entry {
            material,
            transfer,
            kernel,
            found: b.found,
            fails_by: b.fails_by,
            fails_at: b.fails_at,
        });
    }
    Ok(CflMap { entries })
}

/// A column's name on the heatmap: `MLS/quadratic`.
fn column(transfer: Transfer, kernel: KernelKind) -> String {
    format!("{}/{kernel}", transfer_label(transfer))
}

/// The map as a heatmap: rows materials, columns transfer and kernel, colour the limit.
pub(super) fn heatmap(map: &CflMap) -> Heatmap {
    let cols: Vec<(KernelKind, Transfer)> = KERNELS
        .iter()
        .flat_map(|&k| TRANSFERS.iter().map(move |&t| (k, t)))
        .collect();
    let mut values = Vec::new();
    let mut texts = Vec::new();
    for material in Material::ALL {
        let (mut vrow, mut trow) = (Vec::new(), Vec::new());
        for &(kernel, transfer) in &cols {
            let e = map.get(material, transfer, kernel);
            let limit = e.and_then(|e| e.found.passed);
            vrow.push(limit);
            trow.push(match (e, limit) {
                (None, _) => String::new(),
                (Some(_), None) => "none".into(),
                (Some(e), Some(l)) if e.found.failed.is_none() => format!(">= {l:.2}"),
                (Some(e), Some(l)) => {
                    format!("{l:.2} {}", if e.energy_first() { "E" } else { "G" })
                }
            });
        }
        values.push(vrow);
        texts.push(trow);
    }
    Heatmap {
        stem: "stability_cfl_map".into(),
        title: "Largest stable CFL number of a dropped block (dt = cfl dx / (c + |v|max))".into(),
        rows: Material::ALL.iter().map(|m| m.name().to_string()).collect(),
        columns: cols.iter().map(|&(k, t)| column(t, k)).collect(),
        values,
        texts,
        value_desc: "CFL max".into(),
        note: "first failure just above the limit: E energy +1% over its start, G the divergence \
               guard; grey: even CFL 0.05 failed"
            .into(),
    }
}
