//! The `convergence` study's manufactured solution: a 2D neo-Hookean square deformed by up to
//! 32% by the body force that makes a chosen displacement field exact (`mms_run` in
//! `firn-validate`), its RMS position error at three quarters of a period against dx, for
//! both kernels and the MLS, APIC and PIC transfers.

use crate::convergence::{Fit, cell};
use crate::point::{OK, Point, Run, errors};
use crate::{Progress, StudyError, StudyOptions};
use firn_math::{KernelKind, Real};
use firn_sim::Transfer;
use firn_validate::{
    MMS_AMPLITUDE, MMS_E, MMS_END_PERIODS, MMS_LENGTH, MMS_NU, MMS_RHO, Numerics, mms_run,
};

/// The problem's name in the points and fits.
pub const PROBLEM: &str = "mms-2d";
/// The error the fits and the chart use.
pub const MEASURE: &str = "displacement";

/// Cells along the square's side (dx = L / n).
fn cells(quick: bool) -> &'static [f64] {
    if quick {
        &[8.0, 16.0, 32.0, 64.0]
    } else {
        &[8.0, 16.0, 32.0, 64.0, 128.0]
    }
}

/// The kernels and transfers of the sweep: quadratic MLS alone when quick (the quick study
/// runs in the test suite), every pair of the bar's sweep otherwise.
fn schemes(quick: bool) -> &'static [(KernelKind, Transfer)] {
    use {KernelKind::*, Transfer::*};
    if quick {
        &[(Quadratic, Mls)]
    } else {
        &[
            (Quadratic, Mls),
            (Quadratic, Apic),
            (Quadratic, Pic),
            (Cubic, Mls),
            (Cubic, Apic),
            (Cubic, Pic),
        ]
    }
}

/// How many runs the sweep makes.
pub fn len(quick: bool) -> usize {
    cells(quick).len() * schemes(quick).len()
}

/// Runs the sweep; `done` counts the study's points finished before it.
pub fn sweep(
    opts: &StudyOptions,
    done: usize,
    total: usize,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Vec<Point>, StudyError> {
    let mut points = Vec::new();
    for &(kernel, transfer) in schemes(opts.quick) {
        for &n in cells(opts.quick) {
            let num = Numerics {
                kernel,
                transfer,
                ..Numerics::at((MMS_LENGTH / n) as Real)
            };
            let run = Run {
                study: crate::convergence::NAME,
                problem: PROBLEM,
                sweep: "dx",
                material: "neo-hookean",
                num,
                cells: n,
            };
            let started = std::time::Instant::now();
            let m = mms_run(&num, opts.pool.clone()).map_err(|e| run.failed(e))?;
            let p = run.point(
                errors([
                    (MEASURE, m.error),
                    ("displacement_max", m.max_error),
                    ("rotation", m.rotation.abs()),
                ]),
                OK,
                started.elapsed().as_secs_f64(),
                m.cost,
            );
            crate::record(&mut points, p, (done, total), progress);
        }
    }
    Ok(points)
}

/// The sweep's section of `summary.md`: the problem, the fitted orders and every point's
/// errors.
pub fn markdown(points: &[Point], fits: &[Fit]) -> String {
    let mut s = format!(
        "\n## Manufactured solution in 2D with large deformation (`{PROBLEM}`)\n\n\
         A {MMS_LENGTH} m square of neo-Hookean material (E = {MMS_E} Pa, nu = {MMS_NU}, \
         rho = {MMS_RHO} kg/m^3), free edges, driven by the body force that makes \
         `u_x = A sin(omega t) f(X) g(Y)`, `u_y = -A sin(omega t) g(X) f(Y)` exact \
         (`f = sin^2(pi s / L)`, `g = 2 sin^3(pi s / L) cos(pi s / L)`, A = {MMS_AMPLITUDE} m, \
         omega = pi c_s / L; principal stretches 0.68 to 1.32). Error: the RMS over the \
         particles of the distance to the exact position at t = {MMS_END_PERIODS} T, over A; 4 \
         particles per cell, CFL 0.5. `rotation` is the rigid rotation (rad) that fits the errors best.\n\n\
         | kernel | transfer | fitted order |\n|---|---|---|\n"
    );
    for f in fits.iter().filter(|f| f.problem == PROBLEM) {
        s += &format!(
            "| {} | {} | {} |\n",
            f.kernel,
            f.transfer,
            f.order.map_or("-".into(), |p| format!("{p:.2}"))
        );
    }
    s += "\n| kernel | transfer | cells along L | displacement error | max error | rotation (rad) \
          | particles | steps | wall (s) |\n|---|---|---|---|---|---|---|---|---|\n";
    for p in points.iter().filter(|p| p.problem == PROBLEM) {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} |\n",
            p.kernel,
            p.transfer,
            p.cells,
            cell(p.error(MEASURE)),
            cell(p.error("displacement_max")),
            cell(p.error("rotation")),
            p.particles,
            p.substeps,
            p.wall_s
        );
    }
    s
}
