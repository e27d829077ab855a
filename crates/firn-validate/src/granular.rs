//! Granular cases beyond the 2D column: the 3D column collapse against Lube et al. 2004's
//! axisymmetric runout law, and the critical slope of a 2D sand heap against its friction angle.

use crate::cases::flank_angles;
use crate::report::{CaseReport, ValidateError, Worst};
use firn_material::{Cone, Sand};
use firn_math::{Real, Vector2, Vector3};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation, Transfer, WallKind};
use std::sync::Arc;

/// Lube, Huppert, Sparks and Hallworth 2004's normalised runout `(R_inf - R0) / R0` of an
/// axisymmetric granular column of aspect ratio `a = H0 / R0`: `1.24 a` for `a < 1.7`,
/// `1.6 a^(1/2)` above.
pub fn lube_2004_runout(a: f64) -> f64 {
    if a < 1.7 { 1.24 * a } else { 1.6 * a.sqrt() }
}

/// Run a collapsing column of initial height `h0` (m) until it is at rest: kinetic energy
/// below 1e-4 of its peak after six free-fall times of `h0`, or 3 s of simulated time.
pub(crate) fn settle<const D: usize>(
    sim: &mut Simulation<D>,
    h0: Real,
) -> Result<(), ValidateError> {
    let mut peak: f64 = 0.0;
    let settle = 6.0 * (h0 as f64 / 9.8).sqrt();
    while sim.time() < 3.0 {
        let t = sim.time() + 0.02;
        sim.advance_to(t)?;
        let ke = sim.diagnostics().kinetic_energy;
        peak = peak.max(ke);
        if sim.time() > settle && ke < 1e-4 * peak {
            break;
        }
    }
    Ok(())
}

/// Front (m from the wall) of the continuous deposit along one axis: particles binned at one
/// particle spacing, walked from the wall until more than two empty bins (grains that rolled
/// out alone do not count).
pub(crate) fn front(coords: impl Iterator<Item = Real>, spacing: Real, bins: usize) -> Real {
    let mut counts = vec![0u32; bins];
    for c in coords {
        counts[((c / spacing) as usize).min(bins - 1)] += 1;
    }
    let (mut last, mut gap) = (0usize, 0usize);
    for (i, &c) in counts.iter().enumerate() {
        if c > 0 {
            last = i;
            gap = 0;
        } else {
            gap += 1;
            if gap > 2 {
                break;
            }
        }
    }
    (last + 1) as Real * spacing
}

/// Normalised runout `(R - R0) / R0` of a quarter square column of `sand`, side `r0` (m) and
/// height `a r0`, in a corner of slip walls on a rough (sticky) floor: the slip walls are the
/// mirror planes that make it a square column of half-side `r0`. Measured along both walls'
/// axes.
pub fn column_runout_3d(
    pool: Arc<rayon::ThreadPool>,
    sand: Sand,
    a: f64,
    r0: Real,
    dx: Real,
) -> Result<(f64, f64), ValidateError> {
    let h0 = a as Real * r0;
    let wall = 3.0 * dx;
    let reach = (lube_2004_runout(a) as Real + 1.0) * r0 * 1.5 + wall + 4.0 * dx;
    let cells = |e: Real| (e / dx).ceil() * dx;
    let mut cfg = SimConfig::<3>::unit_box(dx);
    cfg.domain_max = [
        cells(reach),
        cells(wall + 1.2 * h0 + 4.0 * dx),
        cells(reach),
    ];
    cfg.walls.kind = WallKind::Sticky;
    cfg.walls.faces[0][0] = Some(WallKind::Slip);
    cfg.walls.faces[2][0] = Some(WallKind::Slip);
    cfg.transfer = Transfer::Apic;
    let shape = Shape::Box {
        min: Vector3::new(wall, wall, wall),
        max: Vector3::new(wall + r0, wall + h0, wall + r0),
    };
    let (x, vol) = sample(&shape, dx, 8, Sampling::Lattice, 0);
    let v = vec![Vector3::zeros(); x.len()];
    let body: AnyBody<3> = Box::new(Body::new("sand", sand, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    settle(&mut sim, h0)?;
    let spacing = 0.5 * dx;
    let bins = (reach / spacing) as usize + 2;
    let ps = sim.bodies()[0].positions();
    // Along x in the strip next to the z wall, and along z next to the x wall.
    let strip = 0.5 * r0;
    let fx = front(
        ps.iter()
            .filter(|p| p.z - wall < strip)
            .map(|p| (p.x - wall).max(0.0)),
        spacing,
        bins,
    );
    let fz = front(
        ps.iter()
            .filter(|p| p.x - wall < strip)
            .map(|p| (p.z - wall).max(0.0)),
        spacing,
        bins,
    );
    Ok((((fx - r0) / r0) as f64, ((fz - r0) / r0) as f64))
}

/// The 3D column (`scenes/sand_column_3d.toml`, coarser) for a = 1 and 2 against Lube 2004,
/// with Klar's sand on the plane-strain cone ([`Cone::PlaneStrain`]), whose flow friction
/// `sin(phi)` is within 0-12% of the 2D cone's `sqrt(2) alpha` that `column-collapse` checks:
/// the same sand in flow. Klar's default cone flows 1.5x rougher in 3D
/// ([`Sand::flow_friction`]); its runouts are in the detail, not judged.
pub(crate) fn column_collapse_3d(
    pool: Arc<rayon::ThreadPool>,
) -> Result<CaseReport, ValidateError> {
    let plane_strain = Sand {
        cone: Cone::PlaneStrain,
        ..Sand::klar_2016()
    };
    let mut worst = Worst::default();
    let mut detail = Vec::new();
    for a in [1.0, 2.0] {
        let reference = lube_2004_runout(a);
        let mut line = format!("a={a} (Lube {reference:.2}):");
        for (name, sand) in [
            ("plane-strain", plane_strain),
            ("compression", Sand::klar_2016()),
        ] {
            let (rx, rz) = column_runout_3d(pool.clone(), sand, a, 0.08, 1.0 / 128.0)?;
            let measured = 0.5 * (rx + rz);
            line += &format!(
                " {name} cone {measured:.2} (x {rx:.2}, z {rz:.2}, {:+.0}%)",
                100.0 * (measured - reference) / reference
            );
            if sand.cone == Cone::PlaneStrain {
                worst.record(measured, reference);
            }
        }
        detail.push(line);
    }
    Ok(worst.report(
        "column-collapse-3d",
        "normalised runout (R-R0)/R0 on the plane-strain cone, worst aspect ratio",
        0.2,
        format!(
            "quarter square column between slip walls on a rough floor, R0 = 0.08 m = 10 cells, 8 particles per cell; {}",
            detail.join("; ")
        ),
    ))
}

/// Mean flank angle (degrees) of a symmetric 2D heap of `sand`, 0.08 m high with flanks at
/// `theta0` degrees, sampled at rest (4 particles per cell, dx = 1/256 m) on a rough floor and
/// left 1 s under gravity (APIC).
pub fn heap_slope_after(
    pool: Arc<rayon::ThreadPool>,
    sand: Sand,
    theta0: f64,
) -> Result<f64, ValidateError> {
    let dx: Real = 1.0 / 256.0;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.domain_max = [1.0, 0.25];
    cfg.walls.kind = WallKind::Sticky;
    cfg.transfer = Transfer::Apic;
    let (floor, h) = (3.0 * dx, 0.08);
    let slope = (theta0 as Real).to_radians().tan();
    let half = h / slope;
    let shape = Shape::Box {
        min: Vector2::new(0.5 - half, floor),
        max: Vector2::new(0.5 + half, floor + h),
    };
    let (x, vol) = sample(&shape, dx, 4, Sampling::Lattice, 0);
    let x: Vec<Vector2> = x
        .into_iter()
        .filter(|p| p.y - floor < h - (p.x - 0.5).abs() * slope)
        .collect();
    let v = vec![Vector2::zeros(); x.len()];
    let body: AnyBody<2> = Box::new(Body::new("sand", sand, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    sim.advance_to(1.0)?;
    let (left, right, _) = flank_angles(&sim, dx);
    Ok(0.5 * (left + right))
}

/// The steepest slope a heap of constant 35 degree sand holds, by bisection on `[25, 41]`
/// degrees: a heap built at `theta0` stands if its flanks are within 1.5 degrees of `theta0`
/// after 1 s (one that fails runs out and ends well below: docs/validation.md). Against the
/// plane-strain Mohr-Coulomb angle of the cone, `asin(sqrt(2) alpha)` = 33.1 degrees.
pub(crate) fn critical_slope(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let sand = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        ..Sand::klar_2016()
    };
    let (mut stands, mut fails) = (25.0, 41.0);
    let mut detail = Vec::new();
    for _ in 0..4 {
        let theta0 = 0.5 * (stands + fails);
        let after = heap_slope_after(pool.clone(), sand, theta0)?;
        let held = after >= theta0 - 1.5;
        detail.push(format!(
            "{theta0:.0} -> {after:.1} ({})",
            if held { "stands" } else { "fails" }
        ));
        if held {
            stands = theta0;
        } else {
            fails = theta0;
        }
    }
    let measured = 0.5 * (stands + fails);
    let reference = ((2.0f64).sqrt() * sand.alpha::<2>(0.0) as f64)
        .asin()
        .to_degrees();
    Ok(CaseReport::new(
        "critical-slope",
        "steepest heap flank that stands (degrees)",
        measured,
        reference,
        (measured - reference).abs(),
        4.0,
        format!(
            "heaps 0.08 m high built at theta0 degrees, flank angle after 1 s: {}; error in degrees",
            detail.join(", ")
        ),
    ))
}

/// Mean downslope speed (m/s) of the middle third of a layer of `sand` on a rough incline at
/// `theta` degrees (gravity tilted, rough floor), at each of `times` (s, increasing): a slab
/// `depth` m deep and `length` m long (from 0.1 m) launched at `speed` m/s, in 3D 0.04 m wide
/// between slip walls, in a domain 0.3 m longer; `2^D` particles per cell.
pub fn sliding_layer<const D: usize>(
    pool: Arc<rayon::ThreadPool>,
    sand: Sand,
    theta: f64,
    (depth, length): (Real, Real),
    dx: Real,
    speed: Real,
    times: &[f64],
) -> Result<Vec<f64>, ValidateError> {
    let g = 9.8;
    let wall = 3.0 * dx;
    let mut cfg = SimConfig::<D>::unit_box(dx);
    cfg.domain_max[0] = ((length + 0.4) / dx).ceil() * dx;
    cfg.domain_max[1] = ((depth + 0.07) / dx).ceil() * dx;
    if D == 3 {
        cfg.domain_max[2] = ((2.0 * wall + 0.04) / dx).ceil() * dx;
        cfg.walls.faces[2] = [Some(WallKind::Slip); 2];
    }
    cfg.walls.kind = WallKind::Sticky;
    cfg.transfer = Transfer::Apic;
    let th = theta.to_radians();
    cfg.gravity = [0.0; D];
    cfg.gravity[0] = (g * th.sin()) as Real;
    cfg.gravity[1] = (-g * th.cos()) as Real;
    let top = cfg.domain_max;
    let shape = Shape::Box {
        min: firn_math::Vector::<D>::from_fn(|i, _| [0.1, wall, wall][i]),
        max: firn_math::Vector::<D>::from_fn(|i, _| [0.1 + length, wall + depth, top[i] - wall][i]),
    };
    let (x, vol) = sample(&shape, dx, 1 << D, Sampling::Lattice, 0);
    let mut v0 = firn_math::Vector::<D>::zeros();
    v0[0] = speed;
    let v = vec![v0; x.len()];
    let body: AnyBody<D> = Box::new(Body::new("sand", sand, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool)?;
    let mut out = Vec::new();
    for &t in times {
        sim.advance_to(t)?;
        let b = &sim.bodies()[0];
        let middle: Vec<f64> = b
            .positions()
            .iter()
            .zip(b.velocities())
            .filter(|(p, _)| p[0] > 0.1 + length / 3.0 && p[0] < 0.1 + 2.0 * length / 3.0)
            .map(|(_, v)| v[0] as f64)
            .collect();
        out.push(middle.iter().sum::<f64>() / middle.len().max(1) as f64);
    }
    Ok(out)
}

/// Effective friction coefficient of a layer of `sand` launched at 0.5 m/s down a rough
/// incline at `theta` degrees ([`sliding_layer`]): the mean speed is fitted by least squares
/// over 0.05-0.2 s, and a deceleration `a` means a friction `tan(theta) + a / (g cos(theta))`.
pub fn sliding_friction<const D: usize>(
    pool: Arc<rayon::ThreadPool>,
    sand: Sand,
    theta: f64,
    dx: Real,
) -> Result<f64, ValidateError> {
    let times: Vec<f64> = (0..=15).map(|k| 0.05 + 0.01 * k as f64).collect();
    let speeds = sliding_layer::<D>(pool, sand, theta, (0.03, 0.7), dx, 0.5, &times)?;
    let n = times.len() as f64;
    let (mt, mv) = (
        times.iter().sum::<f64>() / n,
        speeds.iter().sum::<f64>() / n,
    );
    let stt: f64 = times.iter().map(|t| (t - mt).powi(2)).sum();
    let stv: f64 = times
        .iter()
        .zip(&speeds)
        .map(|(t, v)| (t - mt) * (v - mv))
        .sum();
    let decel = -stv / stt;
    let th = theta.to_radians();
    Ok(th.tan() + decel / (9.8 * th.cos()))
}

/// The friction a flowing layer of constant 35 degree sand meets, in 2D and 3D, against the
/// cone's steady-shear friction `D alpha / sqrt(2)` ([`Sand::flow_friction`]): 0.546 in 2D,
/// 0.819 in 3D. The incline is 6 degrees below each flow angle, so the layer decelerates.
pub(crate) fn flow_friction(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let sand = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        ..Sand::klar_2016()
    };
    let mut worst = Worst::default();
    let mut detail = Vec::new();
    for d in [2, 3] {
        let reference = if d == 2 {
            sand.flow_friction::<2>(0.0)
        } else {
            sand.flow_friction::<3>(0.0)
        } as f64;
        let theta = reference.atan().to_degrees() - 6.0;
        let measured = if d == 2 {
            sliding_friction::<2>(pool.clone(), sand, theta, 1.0 / 256.0)?
        } else {
            sliding_friction::<3>(pool.clone(), sand, theta, 1.0 / 128.0)?
        };
        worst.record(measured, reference);
        detail.push(format!(
            "{d}D on {theta:.1} deg: {measured:.3} vs {reference:.3} ({:+.1}%)",
            100.0 * (measured - reference) / reference
        ));
    }
    Ok(worst.report(
        "flow-friction",
        "friction coefficient of a sliding sand layer, worst of 2D and 3D",
        0.1,
        format!(
            "slab 0.03 m deep launched at 0.5 m/s down a rough incline, dx = 1/256 m (2D), 1/128 m (3D); {}",
            detail.join("; ")
        ),
    ))
}

/// Steady flow of mu(I) sand down a 32 degree incline (2D) against Bagnold's profile: with
/// `tan(theta) = mu(I)` the inertial number is uniform, `I = I0 (tan(theta) - mu_s) /
/// (mu_s + delta_mu - tan(theta))`, and the depth-averaged speed of a layer `h` deep is
/// `(2/5) (I / d) sqrt(g cos(theta)) h^(3/2)` (GDR MiDi 2004). Grains of 5 mm, static flow
/// friction `mu_s` from [`Sand::flow_friction`]; a layer 0.06 m (15 cells) deep starts at rest
/// and is measured at 0.8-1.0 s, once its speed has nearly levelled off (it may still change
/// by less than 10% over that time). Without mu(I) the same layer runs faster by half and keeps
/// accelerating (asserted).
pub(crate) fn inertial_flow(pool: Arc<rayon::ThreadPool>) -> Result<CaseReport, ValidateError> {
    let plain = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        ..Sand::klar_2016()
    };
    let d = 1e-2;
    let inertial =
        firn_material::Inertial::jop_2006(d).map_err(|e| ValidateError::Setup(e.to_string()))?;
    let sand = plain.with_inertial(inertial);
    let (theta, h, g) = (32.0f64, 0.06f64, 9.8f64);
    let th = theta.to_radians();
    let mu_s = plain.flow_friction::<2>(0.0) as f64;
    let (dmu, i0) = (inertial.delta_mu as f64, inertial.i0 as f64);
    let i = i0 * (th.tan() - mu_s) / (mu_s + dmu - th.tan());
    let reference = 0.4 * i / d as f64 * (g * th.cos()).sqrt() * h.powf(1.5);
    let times = [0.6, 0.8, 0.9, 1.0];
    let dx = 1.0 / 256.0;
    let size = (h as Real, 1.5);
    let with = sliding_layer::<2>(pool.clone(), sand, theta, size, dx, 0.0, &times)?;
    let without = sliding_layer::<2>(pool, plain, theta, size, dx, 0.0, &times)?;
    let measured = (with[1] + with[2] + with[3]) / 3.0;
    let (plain_speed, plain_gain) = (
        (without[1] + without[2] + without[3]) / 3.0,
        without[3] - without[0],
    );
    let mut r = CaseReport::new(
        "inertial-flow",
        "depth-averaged speed (m/s) of a mu(I) sand layer in steady flow down a 32 degree incline",
        measured,
        reference,
        (measured - reference).abs() / reference,
        0.3,
        format!(
            "2D, layer 0.06 m = 15 cells deep and 1.5 m long, d = 10 mm, I = {i:.3}; speed at 0.6, 0.8, 0.9, 1.0 s: {:.3}, {:.3}, {:.3}, {:.3}; without mu(I): {:.3}, {:.3}, {:.3}, {:.3}",
            with[0], with[1], with[2], with[3], without[0], without[1], without[2], without[3]
        ),
    );
    r.pass = r.pass
        && plain_speed > 1.5 * measured
        && plain_gain > 0.0
        && (with[3] - with[1]).abs() < 0.1 * measured;
    Ok(r)
}
