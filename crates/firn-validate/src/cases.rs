//! The verification cases. Each is small enough for the test suite (seconds in release).

use crate::collapse::{column_runout, lube_2005_runout};
use crate::numerics::Numerics;
use crate::report::{CaseReport, ValidateError, Worst, rel};
use firn_material::{Constitutive, FixedCorotated, Fluid, NeoHookean, Sand, Snapshot};
use firn_math::{Matrix2, Matrix3, Real, Vector2, Vector3};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, Emitter, SimConfig, Simulation, Transfer, WallKind};
use std::sync::Arc;

/// Names of all cases, in the order `firn validate --all` runs them.
pub const CASES: &[&str] = &[
    "zero-stress-at-rest",
    "mass-conservation",
    "linear-momentum",
    "angular-momentum-mls",
    "angular-momentum-apic",
    "angular-momentum-pic",
    "rigid-translation",
    "hydrostatic-column",
    "vibrating-bar",
    "thread-determinism",
    "sparse-domain",
    "column-collapse",
    "angle-of-repose",
    "critical-slope",
    "flow-friction",
    "inertial-flow",
    "viscous-shear-decay",
    "column-collapse-3d",
    "fracture-energy-balance",
    "fracture-notch",
    "fracture-fragments",
    "fracture-energy-resolution",
];

/// Run the case called `name` on `pool`.
pub fn run_case(name: &str, pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    match name {
        "zero-stress-at-rest" => Ok(zero_stress()),
        "mass-conservation" => mass_conservation(pool),
        "linear-momentum" => linear_momentum(pool),
        "angular-momentum-mls" => angular_momentum(pool, Transfer::Mls, name),
        "angular-momentum-apic" => angular_momentum(pool, Transfer::Apic, name),
        "angular-momentum-pic" => angular_momentum(pool, Transfer::Pic, name),
        "rigid-translation" => rigid_translation(pool),
        "hydrostatic-column" => hydrostatic_column(pool),
        "vibrating-bar" => crate::bar::vibrating_bar(pool),
        "thread-determinism" => thread_determinism(),
        "sparse-domain" => sparse_domain(pool),
        "column-collapse" => column_collapse(pool),
        "angle-of-repose" => angle_of_repose(pool),
        "viscous-shear-decay" => crate::viscous::viscous_shear_decay(pool),
        "column-collapse-3d" => crate::granular::column_collapse_3d(pool),
        "critical-slope" => crate::granular::critical_slope(pool),
        "flow-friction" => crate::granular::flow_friction(pool),
        "inertial-flow" => crate::granular::inertial_flow(pool),
        "fracture-energy-balance" => crate::fracture::energy_balance_case(pool),
        "fracture-notch" => crate::fracture::notch_case(pool),
        "fracture-fragments" => crate::fracture::fragments_case(pool),
        "fracture-energy-resolution" => crate::fracture::resolution_case(pool),
        other => Err(ValidateError::UnknownCase(other.to_string())),
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A 2D config in the unit box without gravity.
fn free_2d(dx: Real, transfer: Transfer) -> SimConfig<2> {
    let mut c = SimConfig::<2>::unit_box(dx);
    c.gravity = [0.0, 0.0];
    c.transfer = transfer;
    c
}

/// An elastic disc of radius `r` at the box centre, velocities from `vel(x - centre)`.
fn disc(r: Real, dx: Real, vel: impl Fn(Vector2) -> Vector2) -> AnyBody<2> {
    let centre = Vector2::new(0.5, 0.5);
    let (x, vol) = sample(
        &Shape::Sphere { centre, radius: r },
        dx,
        4,
        Sampling::Jittered,
        3,
    );
    let v = x.iter().map(|p| vel(p - centre)).collect();
    let m = NeoHookean::new(1e4, 0.3, 1000.0).expect("valid constants");
    Box::new(Body::new("disc", m, x, v, vol))
}

fn run_steps<const D: usize>(sim: &mut Simulation<D>, steps: u32) -> Result<(), ValidateError> {
    for _ in 0..steps {
        let dt = sim.stable_dt();
        sim.step(dt)?;
    }
    Ok(())
}

/// Kirchhoff stress of every model at F = I (and J = 1) is zero.
fn zero_stress() -> CaseReport {
    let nh = NeoHookean::new(1e5, 0.3, 1000.0).expect("valid constants");
    let fc = FixedCorotated::new(1e5, 0.3, 1000.0).expect("valid constants");
    let fl = Fluid::new(1e5, 7.0, 1000.0).expect("valid constants");
    let norms = [
        <NeoHookean as Constitutive<3>>::kirchhoff(&nh, &Matrix3::identity()).norm(),
        <FixedCorotated as Constitutive<3>>::kirchhoff(&fc, &Constitutive::<3>::rest_state(&fc))
            .norm(),
        <Fluid as Constitutive<3>>::kirchhoff(&fl, &1.0).norm(),
        <NeoHookean as Constitutive<2>>::kirchhoff(&nh, &Matrix2::identity()).norm(),
        <FixedCorotated as Constitutive<2>>::kirchhoff(&fc, &Matrix2::identity()).norm(),
    ];
    let worst = norms.iter().copied().fold(0.0, Real::max) as f64;
    // Relative to the stress of a 1% strain, E * 0.01 = 1e3 Pa.
    CaseReport::new(
        "zero-stress-at-rest",
        "max |tau(F = I)| / (E * 1%)",
        worst,
        0.0,
        worst / 1e3,
        1e-6,
        format!("|tau| per model (Pa): {norms:?}"),
    )
}

/// Particle mass is constant and the grid receives exactly the particle mass (to rounding).
fn mass_conservation(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    cfg.walls.kind = WallKind::Sticky;
    let body = disc(0.15, cfg.dx, |_| Vector2::new(0.0, -1.0));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let m0 = sim.diagnostics().mass;
    run_steps(&mut sim, 300)?;
    let m1 = sim.diagnostics().mass;
    let grid_mass: f64 = {
        let g = sim.grid();
        let np = firn_grid::SparseGrid::<2>::NODES;
        (0..g.num_blocks())
            .map(|s| g.block(s)[..np].iter().map(|&m| m as f64).sum::<f64>())
            .sum()
    };
    let err = rel(grid_mass, m1).max(rel(m1, m0));
    Ok(CaseReport::new(
        "mass-conservation",
        "grid and particle mass vs initial (kg)",
        grid_mass,
        m0,
        err,
        1e-5,
        format!("particle mass before {m0:.9e}, after {m1:.9e}"),
    ))
}

/// No gravity, no contact: linear momentum is conserved over 500 steps.
fn linear_momentum(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let cfg = free_2d(1.0 / 64.0, Transfer::Mls);
    // Translation plus a shearing, stretching field: internal forces act, walls are never hit.
    let body = disc(0.12, cfg.dx, |r| {
        Vector2::new(0.05 + 0.3 * r.y, -0.03 + 0.4 * r.x * r.x)
    });
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let p0 = sim.diagnostics().momentum;
    run_steps(&mut sim, 500)?;
    let p1 = sim.diagnostics().momentum;
    let diff: Vec<f64> = p0.iter().zip(&p1).map(|(a, b)| a - b).collect();
    let err = norm(&diff) / norm(&p0);
    Ok(CaseReport::new(
        "linear-momentum",
        "|P(500 steps) - P(0)| / |P(0)|",
        norm(&p1),
        norm(&p0),
        err,
        1e-5,
        String::new(),
    ))
}

/// A spinning free disc keeps its angular momentum with APIC and MLS; PIC loses it.
fn angular_momentum(
    pool: Arc<rayon::ThreadPool>,
    transfer: Transfer,
    name: &str,
) -> Result<CaseReport, ValidateError> {
    let cfg = free_2d(1.0 / 64.0, transfer);
    let omega = 2.0;
    let body = disc(0.15, cfg.dx, |r| Vector2::new(-omega * r.y, omega * r.x));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let l0 = sim.diagnostics().angular_momentum[0];
    run_steps(&mut sim, 1000)?;
    let l1 = sim.diagnostics().angular_momentum[0];
    let loss = (l0 - l1) / l0;
    Ok(if transfer == Transfer::Pic {
        // PIC must lose more than 10%: the verdict is loss > 0.1.
        let mut r = CaseReport::new(
            name,
            "angular momentum lost over 1000 steps (fraction)",
            l1,
            l0,
            loss,
            0.1,
            "PIC is expected to LOSE more than 10%".into(),
        );
        r.pass = loss > 0.1;
        r
    } else {
        CaseReport::new(
            name,
            "|L(1000 steps) - L(0)| / |L(0)|",
            l1,
            l0,
            loss.abs(),
            1e-4,
            String::new(),
        )
    })
}

/// A body moving uniformly keeps its velocity and stays undeformed.
fn rigid_translation(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let mut cfg = SimConfig::<3>::unit_box(1.0 / 32.0);
    cfg.gravity = [0.0; 3];
    let v0 = Vector3::new(0.3, -0.2, 0.1);
    let shape = Shape::Box {
        min: Vector3::new(0.3, 0.4, 0.3),
        max: Vector3::new(0.5, 0.6, 0.5),
    };
    let (x, vol) = sample(&shape, cfg.dx, 8, Sampling::Jittered, 5);
    let x0_mean = x.iter().fold(Vector3::zeros(), |s, p| s + p) / x.len() as Real;
    let v = vec![v0; x.len()];
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
    let body: AnyBody<3> = Box::new(Body::new("box", m, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    run_steps(&mut sim, 200)?;
    let b = &sim.bodies()[0];
    let mut dv: Real = 0.0;
    let mut dj: Real = 0.0;
    for (i, v) in b.velocities().iter().enumerate() {
        dv = dv.max((v - v0).norm() / v0.norm());
        dj = dj.max((b.volume_ratio(i) - 1.0).abs());
    }
    let mean = b.positions().iter().fold(Vector3::zeros(), |s, p| s + p) / b.len() as Real;
    let shift =
        (mean - x0_mean - v0 * sim.time() as Real).norm() / (v0.norm() * sim.time() as Real);
    let err = dv.max(dj).max(shift) as f64;
    Ok(CaseReport::new(
        "rigid-translation",
        "max rel. velocity change, |J - 1|, drift",
        dv as f64,
        0.0,
        err,
        1e-4,
        format!("max |dv|/|v| {dv:.2e}, max |J-1| {dj:.2e}, centroid drift {shift:.2e}"),
    ))
}

/// A fluid column at rest: sigma_yy = -(weight of the material above) per unit width,
/// i.e. -rho g (H - y) (Jiang et al. 2016 course, hydrostatic test).
fn hydrostatic_column(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    // PIC damps the start-up sloshing so the column settles; equilibrium is transfer independent.
    let num = Numerics {
        transfer: Transfer::Pic,
        ..Numerics::at(1.0 / 64.0)
    };
    let m = crate::hydrostatic::hydrostatic_run(&num, pool)?;
    Ok(CaseReport::new(
        "hydrostatic-column",
        "max |sigma_yy - sigma_ref| / (rho g H)",
        m.deepest.0,
        m.deepest.1,
        m.error,
        0.02,
        format!(
            "{} snapshots; measured/reference at the deepest compared layer (Pa)",
            m.snapshots
        ),
    ))
}

/// The same scene on 1 and 2 threads gives the same bits.
fn thread_determinism() -> Result<CaseReport, ValidateError> {
    let run = |threads: usize| -> Result<Vec<u32>, ValidateError> {
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| ValidateError::Setup(e.to_string()))?,
        );
        let mut cfg = SimConfig::<3>::unit_box(1.0 / 32.0);
        cfg.walls.kind = WallKind::Separate;
        let water = Shape::Box {
            min: Vector3::new(0.1, 0.1, 0.1),
            max: Vector3::new(0.9, 0.3, 0.9),
        };
        let (x, vol) = sample(&water, cfg.dx, 8, Sampling::Jittered, 1);
        let v = vec![Vector3::zeros(); x.len()];
        let fluid = Fluid::new(2e4, 7.0, 1000.0).expect("valid constants");
        let jelly = Shape::Sphere {
            centre: Vector3::new(0.5, 0.55, 0.5),
            radius: 0.15,
        };
        let (xj, volj) = sample(&jelly, cfg.dx, 8, Sampling::Jittered, 2);
        let vj = vec![Vector3::new(0.5, -2.0, 0.0); xj.len()];
        let solid = FixedCorotated::new(1e5, 0.3, 500.0).expect("valid constants");
        let bodies: Vec<AnyBody<3>> = vec![
            Box::new(Body::new("water", fluid, x, v, vol)),
            Box::new(Body::new("jelly", solid, xj, vj, volj)),
        ];
        let mut sim = Simulation::new(cfg, bodies, pool)?;
        run_steps(&mut sim, 60)?;
        Ok(sim
            .bodies()
            .iter()
            .flat_map(|b| {
                b.positions()
                    .iter()
                    .chain(b.velocities())
                    .flat_map(|p| p.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
                    .collect::<Vec<_>>()
            })
            .collect())
    };
    let one = run(1)?;
    let two = run(2)?;
    let differing =
        one.iter().zip(&two).filter(|(a, b)| a != b).count() + one.len().abs_diff(two.len());
    Ok(CaseReport::new(
        "thread-determinism",
        "floats differing between 1 and 2 threads",
        differing as f64,
        0.0,
        differing as f64,
        0.0,
        format!("{} floats compared after 60 steps", one.len()),
    ))
}

/// A small body in a 4096^3-cell domain allocates only the blocks it touches.
fn sparse_domain(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let make = |cells: Real| -> Result<Simulation<3>, ValidateError> {
        let dx = 1.0 / 64.0;
        let mut cfg = SimConfig::<3>::unit_box(dx);
        cfg.domain_max = [cells * dx; 3];
        let shape = Shape::Sphere {
            centre: Vector3::new(0.5, 0.5, 0.5),
            radius: 0.1,
        };
        let (x, vol) = sample(&shape, dx, 8, Sampling::Jittered, 9);
        let v = vec![Vector3::zeros(); x.len()];
        let m = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
        let mut sim = Simulation::new(
            cfg,
            vec![Box::new(Body::new("ball", m, x, v, vol)) as AnyBody<3>],
            pool.clone(),
        )?;
        run_steps(&mut sim, 5)?;
        Ok(sim)
    };
    let tight = make(64.0)?;
    let huge = make(4096.0)?;
    let (bt, bh) = (tight.grid().num_blocks(), huge.grid().num_blocks());
    let (mt, mh) = (tight.heap_bytes(), huge.heap_bytes());
    let ratio = mh as f64 / mt as f64;
    let mut r = CaseReport::new(
        "sparse-domain",
        "memory ratio, 4096^3 vs 64^3 cell domain",
        ratio,
        1.0,
        (ratio - 1.0).abs(),
        0.2,
        format!("active blocks {bh} vs {bt}; heap {mh} vs {mt} bytes"),
    );
    r.pass = r.pass && bh == bt;
    Ok(r)
}

/// Granular column collapse against Lube et al. 2005, for a = 0.5, 1, 2, 4, 8.
fn column_collapse(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let mut worst = Worst::default();
    let mut detail = Vec::new();
    for a in [0.5, 1.0, 2.0, 4.0, 8.0] {
        let measured = column_runout(pool.clone(), a, 0.08, 1.0 / 256.0)?;
        let reference = lube_2005_runout(a);
        worst.record(measured, reference);
        detail.push(format!(
            "a={a}: {measured:.2} vs {reference:.2} ({:+.0}%)",
            100.0 * (measured - reference) / reference
        ));
    }
    Ok(worst.report(
        "column-collapse",
        "normalised runout (L-L0)/L0, worst aspect ratio",
        0.15,
        detail.join("; "),
    ))
}

/// Left and right flank angles (degrees) and height (m) of a pile.
pub type FlankAngles = (f64, f64, f32);

/// Flank angles (degrees, left and right) and pile height (m), at each of `settle` (seconds
/// after the pour stops, increasing), of a 2D pile of `sand` poured at `flow` m^2/s for `pour`
/// seconds from a 2 cm emitter 0.3 m above a rough floor; dx = 1/256 m. The surface is the
/// highest particle per column of width dx; each flank's slope is the least-squares fit
/// between 20% and 80% of the pile's height. Also returns the particle count.
pub fn repose_angles<M: Snapshot<2>>(
    pool: Arc<rayon::ThreadPool>,
    sand: M,
    flow: f64,
    pour: f64,
    settle: &[f64],
) -> Result<(Vec<FlankAngles>, usize), ValidateError> {
    let dx: Real = 1.0 / 256.0;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.domain_max = [1.0, 0.5];
    cfg.walls.kind = WallKind::Sticky;
    cfg.transfer = Transfer::Apic;
    let vol = dx * dx / 4.0;
    cfg.emitters.push(Emitter {
        body: 0,
        min: [0.49, 0.30],
        max: [0.51, 0.31],
        inside: None,
        velocity: [0.0, -0.5],
        rate: flow / vol as f64,
        start: 0.0,
        stop: pour,
        seed: 1,
    });
    let body: AnyBody<2> = Box::new(Body::new("sand", sand, Vec::new(), Vec::new(), vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let mut out = Vec::new();
    for t in settle {
        sim.advance_to(pour + t)?;
        out.push(flank_angles(&sim, dx));
    }
    Ok((out, sim.num_particles()))
}

/// Left and right flank angles (degrees) and height (m) of the pile in `sim`.
pub(crate) fn flank_angles(sim: &Simulation<2>, dx: Real) -> FlankAngles {
    let w = dx;
    let floor = 3.0 * dx;
    let mut top = vec![f32::MIN; (1.0 / w) as usize + 1];
    for p in sim.bodies()[0].positions() {
        let c = (p.x / w) as usize;
        top[c] = top[c].max(p.y - floor);
    }
    let h_max = top.iter().copied().fold(0.0, f32::max);
    let flank = |left: bool| -> f64 {
        let pts: Vec<(f64, f64)> = top
            .iter()
            .enumerate()
            .filter(|(c, h)| {
                **h > 0.2 * h_max && **h < 0.8 * h_max && ((*c as f32 * w) < 0.5) == left
            })
            .map(|(c, h)| ((c as f64 + 0.5) * w as f64, *h as f64))
            .collect();
        let n = pts.len().max(1) as f64;
        let (mx, my) = (
            pts.iter().map(|p| p.0).sum::<f64>() / n,
            pts.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        (sxy / sxx).abs().atan().to_degrees()
    };
    (flank(true), flank(false), h_max)
}

/// Angle of repose of a 2D pile of constant-friction (35 degree) sand poured slowly (the
/// quasi-static limit: 0.00167 m^2/s for 13.5 s, a pile about 40 cells high) against the angle at which its flow stops,
/// `atan(sqrt(2) alpha)` = 28.6 degrees ([`Sand::flow_friction`], measured by `flow-friction`):
/// a pile is built by avalanches, and an avalanche on this non-dilatant cone halts below that
/// slope. Heaps built at rest stand steeper, up to the cone's static Mohr-Coulomb angle
/// `asin(sqrt(2) alpha)` = 33.1 degrees (`critical-slope`). Measured 1 s after the pour stops;
/// the angle 0.2 s after it is in the detail (docs/validation.md).
fn angle_of_repose(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let sand = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        ..Sand::klar_2016()
    };
    let (angles, n) = repose_angles(pool, sand, 0.00167, 13.5, &[0.2, 1.0])?;
    let (l0, r0, h0) = angles[0];
    let (left, right, h_max) = angles[1];
    let measured = 0.5 * (left + right);
    let reference = (sand.flow_friction::<2>(0.0) as f64).atan().to_degrees();
    let mut r = CaseReport::new(
        "angle-of-repose",
        "pile flank angle (degrees), mean of both flanks",
        measured,
        reference,
        (measured - reference).abs(),
        4.0,
        format!(
            "reference: the flow-arrest angle; 1 s after the pour: left {left:.1}, right {right:.1}, height {h_max:.3} m; 0.2 s after: left {l0:.1}, right {r0:.1}, height {h0:.3} m; {n} particles; error in degrees"
        ),
    );
    r.pass = r.pass && left.is_finite() && right.is_finite();
    Ok(r)
}
