//! Every model's [`Constitutive::energy_density`] is the potential of its Kirchhoff stress, in
//! 2D and 3D: central differences of `psi` along random directions `G` against
//! `P : dF = tau : (dF F^-1)`, at states the model reaches from rest under random velocity
//! gradients (plastic ones after yielding, snow after compaction), plus `psi(rest) = 0` and
//! `psi >= 0` near rest.
//!
//! The check: `F+- = F +- h G` (entries of `G` in `[-1, 1]`, `h` = [`STEP`] or
//! [`FLUID_STEP`], rounded to `f32` like any state), `dF = F+ - F-` exactly in `f64`, and the
//! mismatch `|psi(F+) - psi(F-) - tau(F) : (dF F^-1)| / (|tau| |dF F^-1|)` must stay below
//! [`TOL`]. Measured: at most `1.9e-4` (the Tait fluid, whose `J` is rounded once more), `6e-5`
//! for every solid. What is left is the `O(h^2)` truncation, the `f32` stress's rounding
//! (`~1e-7` over the strain) and `psi`'s `f32` rounding. A wrong energy is off by a sizeable
//! fraction of the stress it gets wrong: [`the_check_rejects_a_wrong_energy`] measures `0.36`
//! for a missing factor 2 on `mu` and `0.11` for `lambda/2 (ln J)^2` in place of
//! `lambda/2 (J - 1)^2` (fixed-corotated at 5-20% strain), both 100 times [`TOL`] or more.

use crate::energy::{corotated, det64};
use crate::{
    Constitutive, CorrectedSand, CorrectedSandState, FixedCorotated, Fluid, Fracture,
    FractureState, NeoHookean, Sand, SandState, Snow, SnowState, VariedSnow, VariedSnowState,
    ViscousFluid, ViscousState, VonMises, VonMisesState,
};
use firn_math::{Matrix, Real, det, polar3_warm};

/// Largest accepted relative mismatch between the energy's difference and the stress's work.
const TOL: f64 = 1e-3;
/// Finite-difference step on `F` (entries of `G` in `[-1, 1]`) of the solids: small enough
/// that the `O(h^2)` truncation stays far below [`TOL`] also at the 0.5% strains of metal.
const STEP: Real = 2e-4;
/// The step of the fluids, whose state `J = det F` is rounded to `f32` once more: a larger
/// difference `J+ - J-` keeps that rounding (`6e-8`) small beside it.
const FLUID_STEP: Real = 1e-3;
/// Random directions per state.
const DIRECTIONS: usize = 6;
/// Random states per model and dimension.
const CASES: usize = 8;

/// SplitMix64: reproducible random numbers without a dependency.
struct Rng(u64);

impl Rng {
    /// Uniform in `[-1, 1)`.
    fn unit(&mut self) -> Real {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 40) as f64 / (1u64 << 23) as f64 - 1.0) as Real
    }

    fn matrix<const D: usize>(&mut self, scale: Real) -> Matrix<D> {
        Matrix::<D>::from_fn(|_, _| self.unit() * scale)
    }
}

/// Largest relative mismatch of the energy's central difference against the stress's work over
/// [`DIRECTIONS`] random `G` at the state `with_f(base, f)`; `psi` is the energy under test.
fn gradient_error<const D: usize, M: Constitutive<D>>(
    m: &M,
    base: &M::State,
    f: &Matrix<D>,
    with_f: &impl Fn(&M::State, &Matrix<D>) -> M::State,
    psi: &impl Fn(&M::State) -> f64,
    step: Real,
    rng: &mut Rng,
) -> f64 {
    let tau = m.kirchhoff(&with_f(base, f)).map(f64::from);
    let f_inv = f.map(f64::from).try_inverse().expect("J > 0");
    let mut worst = 0.0f64;
    for _ in 0..DIRECTIONS {
        let g = rng.matrix::<D>(1.0);
        let (up, down) = (f + g * step, f - g * step);
        let a = (up.map(f64::from) - down.map(f64::from)) * f_inv;
        let work = tau.component_mul(&a).sum();
        let difference = psi(&with_f(base, &up)) - psi(&with_f(base, &down));
        let scale = tau.norm() * a.norm();
        assert!(scale > 0.0, "{} {D}D: a stress-free test state", M::NAME);
        worst = worst.max((difference - work).abs() / scale);
    }
    worst
}

/// `psi(rest) = 0`, `psi >= 0` near rest, and the gradient check at every case `(state, F)`
/// (`F` the stress-producing deformation of `state`; `with_f(s, F')` is `s` with it replaced).
/// Returns the largest mismatch.
fn check<const D: usize, M: Constitutive<D>>(
    m: &M,
    cases: &[(M::State, Matrix<D>)],
    with_f: impl Fn(&M::State, &Matrix<D>) -> M::State,
    step: Real,
    rng: &mut Rng,
) -> f64 {
    let psi = |s: &M::State| f64::from(m.energy_density(s));
    let rest = m.rest_state();
    assert_eq!(m.energy_density(&rest), 0.0, "{} {D}D: psi(rest)", M::NAME);
    for _ in 0..20 {
        let near = Matrix::<D>::identity() + rng.matrix::<D>(1e-3);
        let e = psi(&with_f(&rest, &near));
        assert!(e >= 0.0, "{} {D}D: psi = {e:e} near rest", M::NAME);
    }
    let mut worst = 0.0f64;
    for (s, f) in cases {
        assert!(
            det(f) > 0.0 && m.check(s).is_ok(),
            "{} {D}D: {s:?}",
            M::NAME
        );
        worst = worst.max(gradient_error(m, s, f, &with_f, &psi, step, rng));
    }
    eprintln!("{} {D}D: largest relative mismatch {worst:.2e}", M::NAME);
    assert!(worst < TOL, "{} {D}D: relative mismatch {worst:e}", M::NAME);
    worst
}

/// How states are reached: velocity gradients of entries up to `rate` (1/s), `steps` steps of
/// `dt` (s), the gradients' trace removed if `isochoric`.
#[derive(Clone, Copy)]
struct Path {
    rate: Real,
    steps: usize,
    dt: Real,
    isochoric: bool,
}

/// Elastic strains of 5-20%, rotations of similar angles.
const ELASTIC: Path = Path {
    rate: 1.0,
    steps: 10,
    dt: 0.01,
    isochoric: false,
};

/// [`CASES`] states of `m` reached from `start` along random `path`s, each with its
/// stress-producing `F`.
fn reached<const D: usize, M: Constitutive<D>>(
    m: &M,
    start: &M::State,
    path: Path,
    f_of: impl Fn(&M::State) -> Matrix<D>,
    rng: &mut Rng,
) -> Vec<(M::State, Matrix<D>)> {
    let Path {
        rate,
        steps,
        dt,
        isochoric,
    } = path;
    (0..CASES)
        .map(|_| {
            let mut grad = rng.matrix::<D>(rate);
            if isochoric {
                grad -= Matrix::<D>::identity() * (grad.trace() / D as Real);
            }
            let mut s = *start;
            for _ in 0..steps {
                m.advance(&mut s, &grad, dt);
            }
            (s, f_of(&s))
        })
        .collect()
}

/// A path of `steps` steps of `dt` under gradients of entries up to `rate`, volume changing.
const fn path(rate: Real, steps: usize, dt: Real) -> Path {
    Path {
        rate,
        steps,
        dt,
        isochoric: false,
    }
}

fn neo_hookean<const D: usize>(rng: &mut Rng) -> f64 {
    let m = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
    let cases = reached::<D, _>(&m, &m.rest_state(), ELASTIC, |f| *f, rng);
    check(&m, &cases, |_, f| *f, STEP, rng)
}

#[test]
fn neo_hookean_energy_is_the_potential_of_its_stress() {
    let rng = &mut Rng(1);
    neo_hookean::<2>(rng);
    neo_hookean::<3>(rng);
}

#[test]
fn fixed_corotated_energy_is_the_potential_of_its_stress() {
    let rng = &mut Rng(2);
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let rest2 = <FixedCorotated as Constitutive<2>>::rest_state(&m);
    let cases = reached::<2, _>(&m, &rest2, ELASTIC, |f| *f, rng);
    check::<2, _>(&m, &cases, |_, f| *f, STEP, rng);
    // 3D keeps the polar rotation as a quaternion: a changed F takes its rotation along.
    let rest3 = <FixedCorotated as Constitutive<3>>::rest_state(&m);
    let cases = reached::<3, _>(&m, &rest3, ELASTIC, |s| s.f, rng);
    check::<3, _>(
        &m,
        &cases,
        |s, f| {
            let mut q = s.q;
            polar3_warm(f, &mut q);
            crate::Corotated3 { f: *f, q }
        },
        STEP,
        rng,
    );
}

/// Deformation gradients of the fluid tests, sheared and rotated, compressed or expanded by
/// 2-10% (the stress-free `J = 1` is kept away from: there the stress vanishes and the
/// relative check would measure only the truncation error).
fn fluid_deformations<const D: usize>(rng: &mut Rng) -> Vec<Matrix<D>> {
    (0..CASES)
        .map(|k| {
            let grad = rng.matrix::<D>(1.0);
            let f = (0..10).fold(Matrix::<D>::identity(), |f, _| f + grad * f * 0.01);
            let change = (0.02 + 0.01 * k as Real) * if k % 2 == 0 { -1.0 } else { 1.0 };
            f * ((1.0 + change) / det(&f)).powf(1.0 / D as Real)
        })
        .collect()
}

fn fluid<const D: usize>(m: &Fluid, rng: &mut Rng) -> f64 {
    // The fluid stores only J: its "F" is any matrix of that determinant.
    let cases: Vec<(Real, Matrix<D>)> = fluid_deformations::<D>(rng)
        .into_iter()
        .map(|f| (det64(&f) as Real, f))
        .collect();
    check(m, &cases, |_, f| det64(f) as Real, FLUID_STEP, rng)
}

#[test]
fn fluid_energy_is_the_potential_of_its_pressure() {
    let rng = &mut Rng(3);
    // Water's Tait law, the linear law (the closed form's other branch) and a mild exponent.
    for gamma in [7.0, 1.0, 2.5] {
        let m = Fluid::new(1e5, gamma, 1000.0).unwrap();
        fluid::<2>(&m, rng);
        fluid::<3>(&m, rng);
    }
}

fn viscous<const D: usize>(rng: &mut Rng) -> f64 {
    let m = ViscousFluid::new(Fluid::new(1e5, 7.0, 1420.0).unwrap(), 5.0, 0.01).unwrap();
    let with_f = |_: &ViscousState<D>, f: &Matrix<D>| ViscousState {
        j: det64(f) as Real,
        tau_v: Matrix::<D>::zeros(),
    };
    let rest = m.rest_state();
    let cases: Vec<(ViscousState<D>, Matrix<D>)> = fluid_deformations::<D>(rng)
        .into_iter()
        .map(|f| (with_f(&rest, &f), f))
        .collect();
    // The viscous stress stores nothing: psi is that of the pressure law alone...
    let mut sheared = m.rest_state();
    m.advance(&mut sheared, &rng.matrix::<D>(3.0), 1e-3);
    assert!(sheared.tau_v.norm() > 1.0);
    let plain = ViscousState {
        tau_v: Matrix::<D>::zeros(),
        ..sheared
    };
    assert_eq!(m.energy_density(&sheared), m.energy_density(&plain));
    assert_eq!(m.energy_density(&plain), m.fluid.energy(plain.j) as Real);
    // ... the potential of the stress without `tau_v`.
    check(&m, &cases, with_f, FLUID_STEP, rng)
}

#[test]
fn viscous_fluid_energy_is_the_potential_of_its_pressure_and_ignores_the_viscous_stress() {
    let rng = &mut Rng(4);
    viscous::<2>(rng);
    viscous::<3>(rng);
}

fn snow<const D: usize>(rng: &mut Rng) -> f64 {
    let m = Snow::stomakhin_2013();
    // Compacted first (J_P ~ 0.78 in 2D, 0.69 in 3D: moduli hardened 9- and 22-fold), then
    // sheared past the clamp.
    let mut packed = m.rest_state();
    for _ in 0..150 {
        m.advance(&mut packed, &(-Matrix::<D>::identity()), 1e-3);
    }
    assert!(packed.jp < 0.8, "{}", packed.jp);
    let mut cases = reached::<D, _>(&m, &packed, path(5.0, 10, 1e-3), |s| s.fe, rng);
    cases.extend(reached::<D, _>(
        &m,
        &m.rest_state(),
        path(5.0, 3, 1e-3),
        |s| s.fe,
        rng,
    ));
    check(
        &m,
        &cases,
        |s: &SnowState<D>, f| m.state(*f, s.jp),
        STEP,
        rng,
    )
}

fn varied_snow<const D: usize>(rng: &mut Rng) -> f64 {
    let m = VariedSnow::new(Snow::stomakhin_2013(), 2.0).unwrap();
    let hard = m.rest_state_with::<D>(1.7).unwrap();
    let cases = reached::<D, _>(&m, &hard, path(5.0, 10, 1e-3), |s| s.fe, rng);
    check(
        &m,
        &cases,
        |s: &VariedSnowState<D>, f| m.state(*f, s.jp, s.hardness).unwrap(),
        STEP,
        rng,
    )
}

#[test]
fn snow_energy_is_the_potential_of_its_hardened_stress() {
    let rng = &mut Rng(5);
    snow::<2>(rng);
    snow::<3>(rng);
    varied_snow::<2>(rng);
    varied_snow::<3>(rng);
}

fn sand<const D: usize>(m: &Sand, rng: &mut Rng) -> f64 {
    // Confined (2% compression), then sheared at constant volume until it flows; a cohesive
    // soil also from rest (tension up to the apex, which keeps the stress `c I`).
    let shear = Path {
        isochoric: true,
        ..path(3.0, 30, 1e-3)
    };
    let confined = m.state(Matrix::<D>::identity() * 0.98, 0.0);
    let mut cases = reached::<D, _>(m, &confined, shear, |s| s.fe, rng);
    if m.cohesion > 0.0 {
        cases.extend(reached::<D, _>(
            m,
            &m.rest_state(),
            path(3.0, 10, 1e-3),
            |s| s.fe,
            rng,
        ));
    }
    let with_f = |s: &SandState<D>, f: &Matrix<D>| m.state(*f, s.q);
    let worst = check(m, &cases, with_f, STEP, rng);
    let corrected = CorrectedSand(*m);
    let confined = corrected.state(confined.fe, 0.0, 0.01);
    let cases = reached::<D, _>(&corrected, &confined, shear, |s| s.fe, rng);
    let with_f = |s: &CorrectedSandState<D>, f: &Matrix<D>| corrected.state(*f, s.q, s.vc);
    worst.max(check(&corrected, &cases, with_f, STEP, rng))
}

#[test]
fn sand_energy_is_the_potential_of_its_hencky_stress() {
    let rng = &mut Rng(6);
    let soil = Sand::new(3.537e5, 0.3, 1800.0, [30.0, 0.0, 0.0, 0.0], 5e3).unwrap();
    for m in [Sand::klar_2016(), soil] {
        sand::<2>(&m, rng);
        sand::<3>(&m, rng);
    }
}

fn von_mises<const D: usize>(rng: &mut Rng) -> f64 {
    let m = VonMises::new(5e7, 0.3, 7800.0, 2e5, 2e6).unwrap();
    let cases = reached::<D, _>(&m, &m.rest_state(), path(1.0, 20, 1e-3), |s| s.fe, rng);
    assert!(cases.iter().any(|(s, _)| s.alpha > 0.0), "no state yielded");
    check(
        &m,
        &cases,
        |s: &VonMisesState<D>, f| m.state(*f, s.alpha),
        STEP,
        rng,
    )
}

#[test]
fn von_mises_energy_is_the_potential_of_its_hencky_stress() {
    let rng = &mut Rng(7);
    von_mises::<2>(rng);
    von_mises::<3>(rng);
}

fn fracture<const D: usize>(rng: &mut Rng) -> f64 {
    let m = Fracture::new(1e6, 0.2, 2500.0, 1e4, 20.0, 0.01).unwrap();
    let mut cases = reached::<D, _>(&m, &m.rest_state(), ELASTIC, |s| s.f, rng);
    assert!(cases.iter().any(|(s, _)| m.damage(s.kappa) > 0.0));
    // Partly and fully broken particles, stretched one way and squeezed another.
    for kappa in [0.2, 1.0] {
        cases.extend(
            reached::<D, _>(&m, &m.rest_state(), ELASTIC, |s| s.f, rng)
                .into_iter()
                .map(|(s, f)| (FractureState { kappa, ..s }, f)),
        );
    }
    // The split's energy is only once differentiable where a principal strain or the trace
    // changes sign (the stress is continuous, its derivative jumps by up to `2 mu + lambda`):
    // central differences across such a kink are only first order, so states within 1e-2
    // of one are left out. So is a broken particle under tension alone, which has neither
    // stress nor energy.
    let all = cases.len();
    cases.retain(|(s, f)| {
        let eps = firn_math::svd(f).sigma.map(|x| x.ln());
        let clear = eps.iter().chain([eps.sum()].iter()).all(|e| e.abs() > 1e-2);
        clear && m.kirchhoff(s).norm() > 0.0
    });
    eprintln!("fracture {D}D: {} of {all} states", cases.len());
    assert!(cases.len() > CASES, "{} states", cases.len());
    let damage: Vec<Real> = cases.iter().map(|(s, _)| m.damage(s.kappa)).collect();
    assert!(damage.iter().any(|&d| d > 0.0 && d < 1.0) && damage.contains(&1.0));
    check(&m, &cases, |s, f| FractureState { f: *f, ..*s }, STEP, rng)
}

#[test]
fn fracture_energy_is_the_potential_of_its_degraded_stress() {
    let rng = &mut Rng(8);
    fracture::<2>(rng);
    fracture::<3>(rng);
}

#[test]
fn the_check_rejects_a_wrong_energy() {
    let rng = &mut Rng(9);
    let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let rest = <FixedCorotated as Constitutive<2>>::rest_state(&m);
    let cases = reached::<2, _>(&m, &rest, ELASTIC, |f| *f, rng);
    let (mu, lambda) = (m.lame.mu, m.lame.lambda);
    let wrong: [&dyn Fn(&Matrix<2>) -> f64; 2] = [
        // Shear modulus without its factor 2 in the stress (mu/2 |F - R|^2).
        &|f| corotated(0.5 * mu, lambda, f),
        // The volumetric term of neo-Hookean instead of fixed-corotated's.
        &|f| corotated(mu, 0.0, f) + 0.5 * lambda as f64 * (det(f) as f64).ln().powi(2),
    ];
    for psi in wrong {
        let worst = cases
            .iter()
            .map(|(s, f)| gradient_error::<2, _>(&m, s, f, &|_, f| *f, &|s| psi(s), STEP, rng))
            .fold(0.0, f64::max);
        eprintln!("a wrong energy: largest relative mismatch {worst:.2e}");
        assert!(worst > 10.0 * TOL, "a wrong energy passed: {worst:e}");
    }
}
