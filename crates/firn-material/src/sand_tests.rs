use super::*;
use firn_math::{SimdReal, Vector3};
use proptest::prelude::*;

/// Drucker-Prager yield function in log-strain space, apex at `tr(eps) = tip_trace`: <= 0
/// inside or on the cone.
fn yield_value(m: &Sand, sigma: &Vector3, alpha: Real) -> Real {
    let eps = sigma.map(|s| s.ln());
    let tr = eps.sum();
    let hat = eps.add_scalar(-tr / 3.0).norm();
    let k = (3.0 * m.lame.lambda + 2.0 * m.lame.mu) / (2.0 * m.lame.mu);
    hat + k * (tr - m.tip_trace::<3>()) * alpha
}

/// [`Sand::project`] of a vector of stretches, rate-independent, after checking that the
/// log strains it returns are those of the projected stretches (to two rounding errors of
/// an exponential and a logarithm).
fn project(m: &Sand, sigma: &Vector3, alpha: Real) -> (Vector3, Real) {
    let (p, dq) = m.project(&(*sigma).into(), alpha, None, 1e-4);
    for (s, log) in p.sigma.iter().zip(&p.log) {
        let err = (s.ln() - log).abs();
        assert!(err <= 4.0 * Real::EPSILON * (1.0 + log.abs()), "{s} {log}");
    }
    (p.sigma.into(), dq)
}

/// Klar's sand, or a cohesive soil of cohesion `c` (Pa) and constant 30 degree friction.
fn material(c: Real) -> Sand {
    if c == 0.0 {
        Sand::klar_2016()
    } else {
        Sand::new(3.537e5, 0.3, 1800.0, [30.0, 0.0, 0.0, 0.0], c).unwrap()
    }
}

proptest! {
    #[test]
    fn projected_states_lie_on_or_inside_the_cone(
        s0 in 0.5f32..1.5, s1 in 0.5f32..1.5, s2 in 0.5f32..1.5, q in 0.0f32..5.0,
        c in prop_oneof![Just(0.0f32), 1.0f32..2e4],
    ) {
        let m = material(c);
        let alpha = m.alpha::<3>(q);
        let tip = m.tip_trace::<3>();
        let sigma = Vector3::new(s0, s1, s2);
        let (p, dq) = project(&m, &sigma, alpha);
        prop_assert!(dq >= 0.0);
        prop_assert!(yield_value(&m, &p, alpha) <= 1e-4, "{p}");
        let tr: Real = sigma.map(|s| s.ln()).sum();
        if tr >= tip {
            // Expansion past the apex maps to the apex: the isotropic stress `c`.
            let apex = Vector3::repeat((tip / 3.0).exp());
            prop_assert!((p - apex).norm() < 1e-6);
            let tau = m.kirchhoff_of(&Matrix::<3>::from_diagonal(&p));
            // Within 0.1% of c, or the stress of one f32 rounding of the stretches (the
            // apex stretch `exp(tip / 3)` is 1 + 1e-6 for c = 1 Pa, so ~10% of it rounds
            // away).
            let rounding = (3.0 * m.lame.lambda + 2.0 * m.lame.mu) * 4.0 * Real::EPSILON;
            prop_assert!((tau.trace() / 3.0 - c).abs() <= 1e-3 * c + rounding, "{tau}");
        } else if yield_value(&m, &sigma, alpha) <= 0.0 {
            // An elastic state is untouched.
            prop_assert_eq!(p, sigma);
            prop_assert_eq!(dq, 0.0);
        } else {
            // A projected state lies on the surface and keeps its volume (log-trace).
            prop_assert!(yield_value(&m, &p, alpha).abs() < 1e-4);
            let trp: Real = p.map(|s| s.ln()).sum();
            prop_assert!((trp - tr).abs() < 1e-4);
        }
    }
}

/// `Sand::project` (and `CorrectedSand`'s) on lanes takes all three cases and selects:
/// each lane must get the bits the real gives it, on batches that mix the cases (elastic,
/// apex, cone surface, with and without mu(I) friction at positive and zero pressure),
/// NaN and zero stretches.
#[test]
fn the_projection_on_lanes_gives_each_lane_the_bits_of_a_real() {
    let soil = material(5e3).with_inertial(Inertial::jop_2006(1e-3).unwrap());
    let plane = Sand {
        cone: Cone::PlaneStrain,
        ..Sand::klar_2016().with_inertial(Inertial::jop_2006(2e-4).unwrap())
    };
    let mut rng = 7u32;
    let mut next = || {
        rng = rng.wrapping_mul(1664525).wrapping_add(1013904223);
        (rng >> 8) as Real / (1 << 24) as Real
    };
    let mut cases = [0usize; 3];
    for m in [Sand::klar_2016(), material(5e3), soil, plane] {
        for round in 0..200 {
            let sigma: [[Real; SIMD_WIDTH]; 3] = std::array::from_fn(|_| {
                std::array::from_fn(|_| 1.0 + 0.2 * (next() - 0.5) * (round % 4) as Real)
            });
            let mut sigma = sigma;
            if round == 7 {
                sigma[1][3] = Real::NAN;
                sigma[0][5] = 0.0;
            }
            let q: [Real; SIMD_WIDTH] = std::array::from_fn(|_| 2.0 * next());
            let vc: [Real; SIMD_WIDTH] = std::array::from_fn(|l| 0.01 * next() * (l % 2) as Real);
            let lanes = sigma.map(SimdReal::new);
            let (q8, vc8) = (SimdReal::new(q), SimdReal::new(vc));
            let alpha = m.alpha_lanes::<_, 3>(q8);
            let (p, dq) = m.project(&lanes, alpha, Some(vc8), 1e-4);
            let (p0, dq0) = m.project(&lanes, alpha, None, 1e-4);
            let (pz, dqz) = m.project(&lanes, alpha, Some(SimdReal::ZERO), 1e-4);
            let words = |p: &Projected<SimdReal, 3>, dq| {
                let mut w: Vec<SimdReal> = p.sigma.iter().chain(&p.log).copied().collect();
                w.push(dq);
                w
            };
            for (a, b) in words(&p0, dq0).iter().zip(&words(&pz, dqz)) {
                let bits = |x: &SimdReal| x.to_array().map(Real::to_bits);
                assert_eq!(bits(a), bits(b), "no correction against a zero one");
            }
            let (cp, (cdq, cvc)) = CorrectedSand(m).project(&lanes, q8, vc8, 1e-4);
            for l in 0..SIMD_WIDTH {
                let one: [Real; 3] = std::array::from_fn(|i| sigma[i][l]);
                let a = m.alpha::<3>(q[l]);
                assert_eq!(alpha.to_array()[l].to_bits(), a.to_bits());
                let (want, want_dq) = m.project(&one, a, Some(vc[l]), 1e-4);
                let same = |got: &Projected<SimdReal, 3>, want: &Projected<Real, 3>| {
                    for (g, w) in [(&got.sigma, &want.sigma), (&got.log, &want.log)] {
                        let g: [Real; 3] = std::array::from_fn(|i| g[i].to_array()[l]);
                        assert_eq!(g.map(Real::to_bits), w.map(Real::to_bits), "lane {l}");
                    }
                };
                same(&p, &want);
                // With a volume correction too, the log strains are those of the stretches.
                for (s, log) in want.sigma.iter().zip(&want.log) {
                    if s.is_finite() && *s >= 1e-6 {
                        let err = (s.ln() - log).abs();
                        assert!(err <= 4.0 * Real::EPSILON * (1.0 + log.abs()), "{s} {log}");
                    }
                }
                assert_eq!(dq.to_array()[l].to_bits(), want_dq.to_bits());
                let (want, (want_dq, want_vc)) = CorrectedSand(m).project(&one, q[l], vc[l], 1e-4);
                same(&cp, &want);
                assert_eq!(cdq.to_array()[l].to_bits(), want_dq.to_bits());
                assert_eq!(cvc.to_array()[l].to_bits(), want_vc.to_bits());
                let tr: Real = one.iter().map(|s| s.ln() + vc[l] / 3.0).sum();
                if tr >= m.tip_trace::<3>() {
                    cases[1] += 1;
                } else if want_dq == 0.0 {
                    cases[0] += 1;
                } else {
                    cases[2] += 1;
                }
            }
        }
    }
    // Each case was taken by many lanes.
    assert!(cases.iter().all(|c| *c > 100), "{cases:?}");
}

proptest! {
    #[test]
    fn inertial_friction_solves_its_rate_equation_and_only_brakes(
        dgamma0 in 1e-7f32..1e-2, c in 1e-4f32..1e-2, p in 1.0f32..1e5,
        dt in 1e-6f32..1e-3, d in 1e-4f32..1e-2,
    ) {
        let r = Inertial::jop_2006(d).unwrap();
        let x = r.plastic_shear::<Real, 3>(dgamma0, c, p, 2200.0, dt);
        // 0 < x <= dgamma0: rate dependence only adds friction.
        prop_assert!(x > 0.0 && x <= dgamma0, "{x} vs {dgamma0}");
        // x is the root of x = dgamma0 - c delta_alpha I / (i0 + I), I = k x.
        let k = (2.0f32).sqrt() * d / (dt * (p / 2200.0).sqrt());
        let i = k * x;
        let rhs = dgamma0 - c * (2.0f32).sqrt() * r.delta_mu / 3.0 * i / (r.i0 + i);
        prop_assert!((x - rhs).abs() <= 1e-4 * dgamma0, "{x} vs {rhs}");
    }
}

#[test]
fn inertial_friction_vanishes_for_slow_flow_and_saturates_for_fast() {
    let r = Inertial::jop_2006(5e-4).unwrap();
    let (dgamma0, c, p) = (1e-3, 1e-3, 100.0);
    // A very long step means a slow shear rate: Klar's increment.
    let slow = r.plastic_shear::<Real, 2>(dgamma0, c, p, 2200.0, 1e6);
    assert!((slow - dgamma0).abs() < 1e-6 * dgamma0);
    // A very short step: the friction rises by the whole delta_mu.
    let fast = r.plastic_shear::<Real, 2>(dgamma0, c, p, 2200.0, 1e-12);
    let full = dgamma0 - c * (2.0f32).sqrt() * r.delta_mu / 2.0;
    assert!((fast - full).abs() < 1e-3 * dgamma0, "{fast} vs {full}");
    assert!(Inertial::new(-1e-3, 0.26, 0.279).is_err());
    assert!(Inertial::new(1e-3, f32::NAN, 0.279).is_err());
    assert!(Inertial::new(1e-3, 0.26, 0.0).is_err());
}

/// Shear stress over mean pressure, `|tau_xy| / p`, and over the normal stress on the shear
/// plane, `|tau_xy| / -tau_yy`, after shearing a pre-compressed point of `m` by
/// `u_x = gamma y` up to `gamma = 2`.
fn steady_shear_ratio<const D: usize>(m: &Sand) -> (Real, Real) {
    let mut s = m.state::<D>(Matrix::<D>::identity() * 0.99, 0.0);
    let mut grad_v = Matrix::<D>::zeros();
    grad_v[(0, 1)] = 1.0;
    for _ in 0..2000 {
        m.advance(&mut s, &grad_v, 1e-3);
    }
    let tau = m.kirchhoff(&s);
    let p = -tau.trace() / D as Real;
    (tau[(0, 1)].abs() / p, tau[(0, 1)].abs() / -tau[(1, 1)])
}

#[test]
fn steady_simple_shear_mobilises_the_flow_friction() {
    // Davis 1968: non-dilatant flow along dev tau makes the deviator pure shear, so the
    // shear plane carries s / p = D alpha / sqrt(2), not the Mohr-Coulomb tan(phi).
    let m = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        ..Sand::klar_2016()
    };
    for (d, (over_p, over_n), f) in [
        (2, steady_shear_ratio::<2>(&m), m.flow_friction::<2>(0.0)),
        (3, steady_shear_ratio::<3>(&m), m.flow_friction::<3>(0.0)),
    ] {
        assert!((over_p - f).abs() < 0.005 * f, "{d}D: {over_p} vs {f}");
        // The finite elastic shear strain (about p / mu) tilts the principal axes a little
        // and raises tau_yy above p: the shear plane sees up to 5% less (3D: 0.783).
        assert!(
            over_n <= over_p && over_n > 0.95 * f,
            "{d}D: {over_n} vs {f}"
        );
    }
}

#[test]
fn cohesive_soil_carries_tension_that_sand_does_not() {
    let soil = material(5e3);
    let sand = material(0.0);
    // A small isotropic stretch below the apex is elastic for soil: tensile stress.
    let stretch = Vector3::repeat(1.0 + 0.5 * soil.tip_trace::<3>() / 3.0);
    let (p, dq) = project(&soil, &stretch, soil.alpha::<3>(0.0));
    assert_eq!((p, dq), (stretch, 0.0));
    assert!(soil.kirchhoff_of(&Matrix::<3>::from_diagonal(&p))[(0, 0)] > 0.0);
    let (p, _) = project(&sand, &stretch, sand.alpha::<3>(0.0));
    assert_eq!(p, Vector3::repeat(1.0));
    // A purely volumetric compression is elastic (case I), not sent to the apex.
    let squeeze = Vector3::repeat(0.99);
    assert_eq!(
        project(&sand, &squeeze, sand.alpha::<3>(0.0)),
        (squeeze, 0.0)
    );
}

/// Expand isotropically by `ln(1 + r dt)` per step for `n` steps, then compress back exactly:
/// the total deformation returns to `I` after each cycle. Returns `ln det F_E` at the end.
fn cycle<M: Constitutive<2>>(m: &M, s: &mut M::State, cycles: usize) -> Real {
    let (dt, r, n) = (1e-3, 10.0, 20);
    let expand = Matrix::<2>::identity() * r;
    // (1 - r' dt) = 1 / (1 + r dt): the exact inverse step.
    let compress = Matrix::<2>::identity() * (-r / (1.0 + r * dt));
    for _ in 0..cycles {
        for _ in 0..n {
            m.advance(s, &expand, dt);
        }
        for _ in 0..n {
            m.advance(s, &compress, dt);
        }
    }
    m.volume_ratio(s).ln()
}

#[test]
fn volume_correction_undoes_the_volume_gain_of_expansion_to_the_tip() {
    let sand = Sand::klar_2016();
    // Each cycle stretches by 2 * 20 ln(1.01) = 0.40 in log volume.
    let pulled: Real = 2.0 * 20.0 * (1.01 as Real).ln();
    let mut plain = <Sand as Constitutive<2>>::rest_state(&sand);
    let mut corrected = <CorrectedSand as Constitutive<2>>::rest_state(&CorrectedSand(sand));
    for cycles in 1..=3 {
        let lp = cycle(&sand, &mut plain, 1);
        let lc = cycle(&CorrectedSand(sand), &mut corrected, 1);
        // Plain sand forgets the expansion: back at its initial volume it is compressed by
        // all of it (ln det F_E = -0.40), i.e. its stress-free volume grew by e^0.40.
        assert!(
            (lp + pulled).abs() < 1e-3,
            "cycle {cycles}: plain ln J_E = {lp}"
        );
        // Corrected sand is back at rest, stress free, with nothing left to recover.
        assert!(lc.abs() < 1e-4, "cycle {cycles}: corrected ln J_E = {lc}");
        assert!(corrected.vc.abs() < 1e-4, "vc = {}", corrected.vc);
        let tau = <CorrectedSand as Constitutive<2>>::kirchhoff(&CorrectedSand(sand), &corrected);
        assert!(tau.norm() < 1e-3 * sand.lame.mu, "{tau}");
    }
}

#[test]
fn negative_cohesion_is_refused() {
    let e = Sand::new(3.537e5, 0.3, 1800.0, [30.0, 0.0, 0.0, 0.0], -1.0).unwrap_err();
    assert!(matches!(
        e,
        MaterialError::OutOfRange {
            name: "cohesion",
            ..
        }
    ));
}

#[test]
fn friction_coefficient_and_hardening_follow_the_paper() {
    let m = Sand::klar_2016();
    // q = 0: phi = h0 - h3 = 25 degrees.
    assert!((m.friction_angle(0.0).to_degrees() - 25.0).abs() < 1e-4);
    // q -> infinity: phi -> h0 = 35 degrees.
    assert!((m.friction_angle(100.0).to_degrees() - 35.0).abs() < 1e-3);
    let s = 25f32.to_radians().sin();
    let expect = (2.0f32 / 3.0).sqrt() * 2.0 * s / (3.0 - s);
    assert!((m.alpha::<2>(0.0) - expect).abs() < 1e-6);
    assert_eq!(m.alpha::<2>(0.0), m.alpha::<3>(0.0));
}

#[test]
fn the_plane_strain_cone_flows_alike_in_2d_and_3d() {
    let m = Sand {
        hardening: [35.0, 0.0, 0.0, 0.0],
        cone: Cone::PlaneStrain,
        ..Sand::klar_2016()
    };
    let s = 35f32.to_radians().sin();
    // In 2D the cone is Mohr-Coulomb of angle phi: sin(phi_2D) = sqrt(2) alpha.
    assert!(((2.0f32).sqrt() * m.alpha::<2>(0.0) - s).abs() < 1e-6);
    // Flow friction sin(phi) in both dimensions, from the formula and from shearing a point.
    for (d, f, (over_p, _)) in [
        (2, m.flow_friction::<2>(0.0), steady_shear_ratio::<2>(&m)),
        (3, m.flow_friction::<3>(0.0), steady_shear_ratio::<3>(&m)),
    ] {
        assert!((f - s).abs() < 1e-6, "{d}D: {f} vs {s}");
        assert!((over_p - s).abs() < 0.005 * s, "{d}D: {over_p} vs {s}");
    }
}

#[test]
fn sand_resists_compression_but_not_tension() {
    let m = Sand::klar_2016();
    let compressed = Matrix::<3>::from_diagonal(&Vector3::new(0.99, 0.99, 0.99));
    let tau = m.kirchhoff_of(&compressed);
    assert!(tau[(0, 0)] < 0.0);
    let mut s = <Sand as Constitutive<3>>::rest_state(&m);
    let stretch = Matrix::<3>::from_diagonal(&Vector3::new(10.0, 0.0, 0.0));
    <Sand as Constitutive<3>>::advance(&m, &mut s, &stretch, 1e-3);
    assert!(
        (s.fe - Matrix::<3>::identity()).norm() < 1e-5,
        "pulled sand falls apart"
    );
    assert!(s.q > 0.0);
}
