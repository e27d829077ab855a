//! Energy budget of a simulation ([`Diagnostics::total_energy`]): an oscillating elastic disc
//! keeps its kinetic + elastic energy, a falling body its kinetic + gravitational energy.

use firn_material::FixedCorotated;
use firn_math::{Real, Vector2};
use firn_sim::{AnyBody, Body, Diagnostics, SimConfig, Simulation, Transfer};
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool"),
    )
}

/// Particles of a lattice of spacing `dx / 2` (2 x 2 per cell) inside the disc of `radius`
/// (m) about `centre`, and the particle volume.
fn disc(centre: Vector2, radius: Real, dx: Real) -> (Vec<Vector2>, Real) {
    let h = dx / 2.0;
    let n = (radius / h).ceil() as i32;
    let mut x = Vec::new();
    for i in -n..n {
        for j in -n..n {
            let p = Vector2::new((i as Real + 0.5) * h, (j as Real + 0.5) * h);
            if p.norm() < radius {
                x.push(centre + p);
            }
        }
    }
    (x, h * h)
}

/// Energies of a run, one entry per step: `(t, plain, centred, kinetic)`, each divided by the
/// initial total. `plain` is [`Diagnostics::total_energy`] after the step; `centred` takes the
/// potential part (elastic + gravitational) as the mean of its values before and after the
/// step, `KE(v^n+1) + (U^n + U^n+1) / 2`: the stepper is symplectic Euler (velocity first,
/// then positions and `F` with the new velocity), whose plain energy after a step oscillates
/// by `+-omega dt / 2` (first order) and drifts by `-M g^2 dt t / 2` in free fall; the
/// time-centred sum has neither (exact for free fall at a fixed `dt`).
fn energies(sim: &mut Simulation<2>, t_end: f64) -> Vec<(f64, f64, f64, f64)> {
    let potential = |d: &Diagnostics| d.elastic_energy + d.gravitational_energy;
    let mut prev = sim.diagnostics();
    let e0 = prev.total_energy();
    let mut out = Vec::new();
    while sim.time() < t_end {
        let dt = sim.config().fixed_dt.unwrap_or_else(|| sim.stable_dt());
        sim.step(dt).expect("a stable step");
        let d = sim.diagnostics();
        let centred = d.kinetic_energy + 0.5 * (potential(&d) + potential(&prev));
        out.push((
            sim.time(),
            d.total_energy() / e0 - 1.0,
            centred / e0 - 1.0,
            d.kinetic_energy / e0,
        ));
        prev = d;
    }
    out
}

/// Smallest and largest of one column of [`energies`].
fn range(
    series: &[(f64, f64, f64, f64)],
    column: impl Fn(&(f64, f64, f64, f64)) -> f64,
) -> (f64, f64) {
    series
        .iter()
        .map(column)
        .fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)))
}

#[test]
fn an_oscillating_elastic_disc_keeps_its_kinetic_plus_elastic_energy() {
    // A fixed-corotated disc (radius 0.3 m, E = 1e4 Pa, 2 x 2 particles per cell of 1/64 m)
    // squeezed by v = -0.5 (x - c): it breathes with a period of 0.24 s at 2% strain, well
    // clear of the walls, no gravity, MLS at the default cfl 0.5; one period.
    let dx = 1.0 / 64.0;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.gravity = [0.0, 0.0];
    cfg.transfer = Transfer::Mls;
    let centre = Vector2::new(0.5, 0.5);
    let (x, vol) = disc(centre, 0.3, dx);
    let v: Vec<Vector2> = x.iter().map(|p| (p - centre) * -0.5).collect();
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("disc", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).expect("a valid scene");
    let e0 = sim.diagnostics();
    assert_eq!((e0.elastic_energy, e0.gravitational_energy), (0.0, 0.0));
    let series = energies(&mut sim, 0.25);
    // The energy goes back and forth: all kinetic, then almost all elastic, twice.
    let (ke_min, _) = range(&series, |s| s.3);
    assert!(ke_min < 0.02, "{ke_min}");
    let plain = range(&series, |s| s.1);
    let centred = range(&series, |s| s.2);
    eprintln!(
        "disc, {} steps: total [{:.2e}, {:.2e}], time-centred [{:.2e}, {:.2e}]",
        series.len(),
        plain.0,
        plain.1,
        centred.0,
        centred.1
    );
    // Measured: the time-centred energy within [-9.3e-3, -3.6e-3] of the initial one, never
    // above it. It loses 0.35% in the first step (the particles start with C = 0 under an
    // affine velocity, and the affine part's energy 1/2 m D_s |C|^2 is not counted), the rest
    // is MLS's transfer dissipation at 19 cells per radius.
    assert!(
        centred.0 > -1.5e-2 && centred.1 < 1e-3,
        "time-centred energy {centred:?}"
    );
    // The plain sum after each step oscillates by the first-order +-omega dt / 2 of the
    // staggering (omega = 26 rad/s, dt = 2.1 ms: 2.8%), measured [-3.4e-2, +2.1e-2].
    assert!(
        plain.0 > -5e-2 && plain.1 < 3e-2,
        "kinetic + elastic energy {plain:?}"
    );
}

#[test]
fn a_falling_body_keeps_its_kinetic_plus_gravitational_energy() {
    // A 0.1 m square falls freely from y = 0.75-0.85 m for 0.3 s (0.44 m) at a fixed
    // dt = 1e-4 s; it reaches nothing.
    let dx = 1.0 / 64.0;
    let mut cfg = SimConfig::<2>::unit_box(dx);
    cfg.fixed_dt = Some(1e-4);
    let (x, vol) = {
        let (mut x, vol) = disc(Vector2::zeros(), 0.1, dx);
        x.retain(|p| p.x.abs() < 0.05 && p.y.abs() < 0.05);
        let at = Vector2::new(0.5, 0.8);
        (x.into_iter().map(|p| p + at).collect::<Vec<_>>(), vol)
    };
    let v = vec![Vector2::zeros(); x.len()];
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("block", m, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool()).expect("a valid scene");
    let e0 = sim.diagnostics().total_energy();
    let series = energies(&mut sim, 0.3);
    let d = sim.diagnostics();
    // Relative to the kinetic energy gained (the potential energy's origin is arbitrary).
    let gained = d.kinetic_energy;
    let plain = (d.total_energy() - e0) / gained;
    let centred = range(&series, |s| s.2 * e0 / gained);
    eprintln!(
        "fall, {} steps: total {plain:.2e}, time-centred [{:.2e}, {:.2e}] of the kinetic \
         energy gained",
        series.len(),
        centred.0,
        centred.1
    );
    // Symplectic Euler's first-order error: the fall is dt g t / 2 deeper than the velocity
    // says, the total drifts by -M g^2 dt t / 2 = -dt / t of the energy gained (-3.3e-4;
    // measured -3.7e-4, the rest is f32 rounding of the velocity over 3000 steps).
    assert!(
        plain < 0.0 && plain > -5e-4,
        "kinetic + gravitational energy {plain:e}"
    );
    // The time-centred sum has no such error: measured within [-3.7e-5, 7e-6].
    assert!(
        centred.0 > -1e-4 && centred.1 < 1e-4,
        "time-centred energy {centred:?}"
    );
    // A falling body is not deformed.
    assert!(
        d.elastic_energy.abs() < 1e-9 * gained,
        "{}",
        d.elastic_energy
    );
}
