//! One particle per cell's ringing: the jelly drop of the particles-per-cell runs at 1, 4 and
//! 9 particles per cell, through the flight after its first bounce, with the particle-scale
//! noise of its strain (each particle's Hencky strain against its neighbours' mean, the
//! pattern of deformation the grid cannot see) and of its velocity.

use super::drop::{Material, Problem, Run, Setup, Stepping, Watch};
use super::modes::{SAFE_CFL, colour};
use super::{BUDGET, Plan, REBOUND, Tally, flight_mean};
use crate::StudyError;
use crate::chart::{Chart, Scale, Series};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use plotters::chart::SeriesLabelPosition;

/// Particles per cell of the runs.
pub(super) const PPCS: [u32; 3] = [1, 4, 9];
/// Grid spacing (m), in the quick study too: 12.8 cells across the block (at 6.4, the quick
/// study's dx, one particle per cell is no noisier than four).
const DX: Real = 1.0 / 64.0;

/// How many runs [`run`] makes.
pub(super) fn runs() -> usize {
    PPCS.len()
}

/// The drop at `ppc` particles per cell, to the end of the flight after the first bounce.
fn setup(ppc: u32) -> Setup {
    Setup {
        problem: Problem::Drop,
        material: Material::Jelly,
        transfer: Transfer::Mls,
        kernel: KernelKind::Quadratic,
        dx: DX,
        ppc,
        duration: REBOUND.1,
        stepping: Stepping::Cfl(SAFE_CFL),
    }
}

/// Runs the drops; `after` runs of the study follow them.
pub(super) fn run(
    plan: &Plan,
    tally: &mut Tally<'_>,
    after: usize,
) -> Result<Vec<(u32, Run)>, StudyError> {
    let watch = Watch {
        budget: BUDGET,
        stop_above: f64::INFINITY,
        samples: plan.samples,
    };
    let mut out = Vec::new();
    for (k, &ppc) in PPCS.iter().enumerate() {
        let left = after + PPCS.len() - k - 1;
        out.push((ppc, tally.run(&setup(ppc), watch, "ringing", left)?));
    }
    Ok(out)
}

/// The strain noise over time per particles per cell.
pub(super) fn chart(rings: &[(u32, Run)]) -> Chart {
    let series = rings
        .iter()
        .enumerate()
        .map(|(k, (n, r))| {
            let points = r.history.iter().map(|s| (s.t, s.strain_noise)).collect();
            Series::path(format!("{n} per cell"), points, colour(k))
        })
        .collect();
    Chart {
        stem: "stability_ppc_ringing".into(),
        title: format!(
            "Jelly drop: particle-scale strain noise (MLS, cfl {SAFE_CFL}, 12.8 cells across)"
        ),
        x_desc: format!(
            "time (s); impact at 0.14 s, flight after the bounce {} to {} s",
            REBOUND.0, REBOUND.1
        ),
        y_desc: "RMS of Hencky strain minus its neighbours' mean (1)".into(),
        x_scale: Scale::Linear,
        y_scale: Scale::Log,
        series,
        legend: SeriesLabelPosition::LowerRight,
    }
}

/// The summary's paragraph on the ringing.
pub(super) fn paragraph(rings: &[(u32, Run)]) -> String {
    let of = |f: fn(&super::drop::Sample) -> f64| -> Vec<String> {
        rings
            .iter()
            .map(|(n, r)| format!("{:.1e} at {n} ppc", flight_mean(r, f)))
            .collect()
    };
    let strain = of(|s| s.strain_noise);
    let velocity = of(|s| s.noise);
    let ratio = match (rings.first(), rings.last()) {
        (Some((_, one)), Some((_, fine))) => {
            flight_mean(one, |s| s.strain_noise) / flight_mean(fine, |s| s.strain_noise)
        }
        _ => f64::NAN,
    };
    format!(
        "- **One particle per cell's ringing** (`stability_ppc_ringing`): the jelly drop, MLS \
         quadratic, cfl {SAFE_CFL}, dx = 1/{} m (12.8 cells across the block), at {PPCS:?} \
         particles per cell, to the end of the flight after its first bounce. Mean over that \
         flight ({} to {} s) of the particle-scale strain noise (RMS of each particle's Hencky \
         strain minus the mean of its neighbours in the 3 x 3 cells around it): {}; one \
         particle per cell carries {ratio:.1} times the strain noise of {} per cell. The \
         velocity noise over the same flight: {}. The grid interpolates every particle's \
         velocity, so the null space shows in the deformation the particles carry, which sets \
         their stress. What to do: use at least 4 particles per cell where stresses matter.\n",
        (1.0 / DX).round(),
        REBOUND.0,
        REBOUND.1,
        strain.join(", "),
        PPCS[PPCS.len() - 1],
        velocity.join(", "),
    )
}
