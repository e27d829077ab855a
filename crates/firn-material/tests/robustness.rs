//! Where explicit MPM fails: every model at 10x stretch and 0.1x compression (uniaxial and
//! volumetric) gives finite stress with the right sign; fixed-corotated's stress stays finite
//! through inversion, and every model's check reports an inverted state.

use firn_material::{
    Constitutive, Corotated3, CorrectedSand, Failure, FixedCorotated, Fluid, Fracture, NeoHookean,
    Sand, Snow, VariedSnow, ViscousFluid, VonMises,
};
use firn_math::{Matrix3, QUAT_IDENTITY, Real, Vector3, polar3_warm};

fn diag(a: Real, b: Real, c: Real) -> Matrix3 {
    Matrix3::from_diagonal(&Vector3::new(a, b, c))
}

fn cases() -> Vec<(&'static str, Matrix3, Real)> {
    // (name, F, expected sign of tau_xx: +1 tension, -1 compression)
    vec![
        ("uniaxial 10x", diag(10.0, 1.0, 1.0), 1.0),
        ("uniaxial 0.1x", diag(0.1, 1.0, 1.0), -1.0),
        ("volumetric 10x", diag(10.0, 10.0, 10.0), 1.0),
        ("volumetric 0.1x", diag(0.1, 0.1, 0.1), -1.0),
    ]
}

fn corotated_state(f: Matrix3) -> Corotated3 {
    let mut q = QUAT_IDENTITY;
    polar3_warm(&f, &mut q);
    Corotated3 { f, q }
}

#[test]
fn elastic_models_give_finite_stress_of_the_right_sign_at_extreme_strain() {
    let nh = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
    let fc = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    for (name, f, sign) in cases() {
        let t1 = <NeoHookean as Constitutive<3>>::kirchhoff(&nh, &f);
        let t2 = <FixedCorotated as Constitutive<3>>::kirchhoff(&fc, &corotated_state(f));
        for (model, t) in [("neo-hookean", t1), ("fixed-corotated", t2)] {
            assert!(t.iter().all(|x| x.is_finite()), "{model} {name}: {t}");
            assert!(
                t[(0, 0)] * sign > 0.0,
                "{model} {name}: tau_xx = {}",
                t[(0, 0)]
            );
        }
    }
}

#[test]
fn plastic_models_and_fluid_stay_finite_at_extreme_strain() {
    let snow = Snow::stomakhin_2013();
    let sand = Sand::klar_2016();
    let water = Fluid::new(1e5, 7.0, 1000.0).unwrap();
    for (name, f, sign) in cases() {
        let ts = <Snow as Constitutive<3>>::kirchhoff(&snow, &snow.state(f, 1.0));
        let td = <Sand as Constitutive<3>>::kirchhoff(&sand, &sand.state(f, 0.0));
        let j = f.determinant();
        let tw = <Fluid as Constitutive<3>>::kirchhoff(&water, &j);
        for (model, t) in [("snow", ts), ("sand", td), ("fluid", tw)] {
            assert!(t.iter().all(|x| x.is_finite()), "{model} {name}: {t}");
        }
        assert!(ts[(0, 0)] * sign > 0.0, "snow {name}");
        assert!(td[(0, 0)] * sign > 0.0, "sand {name}");
        // The return mappings bring any trial state back to an admissible one.
        let mut s = <Snow as Constitutive<3>>::rest_state(&snow);
        <Snow as Constitutive<3>>::advance(
            &snow,
            &mut s,
            &((f - Matrix3::identity()) / 1e-3),
            1e-3,
        );
        assert!(
            s.fe.iter().all(|x| x.is_finite()) && s.jp > 0.0,
            "snow {name}"
        );
        let mut d = <Sand as Constitutive<3>>::rest_state(&sand);
        <Sand as Constitutive<3>>::advance(
            &sand,
            &mut d,
            &((f - Matrix3::identity()) / 1e-3),
            1e-3,
        );
        assert!(d.fe.iter().all(|x| x.is_finite()), "sand {name}");
    }
}

#[test]
fn inversion_policy_per_model() {
    let inverted = diag(-0.3, 1.0, 1.0);
    let fc = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let s = corotated_state(inverted);
    let t = <FixedCorotated as Constitutive<3>>::kirchhoff(&fc, &s);
    assert!(t.iter().all(|x| x.is_finite()));
    assert!(matches!(
        <FixedCorotated as Constitutive<3>>::check(&fc, &s),
        Err(Failure::Inverted { .. })
    ));
    let nh = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
    assert!(matches!(
        <NeoHookean as Constitutive<3>>::check(&nh, &inverted),
        Err(Failure::Inverted { .. })
    ));
    // Snow's clamp un-inverts: the stored F_E has positive singular values.
    let snow = Snow::stomakhin_2013();
    let mut st = <Snow as Constitutive<3>>::rest_state(&snow);
    <Snow as Constitutive<3>>::advance(
        &snow,
        &mut st,
        &((inverted - Matrix3::identity()) / 1e-3),
        1e-3,
    );
    assert!(st.fe.determinant() > 0.0);
}

/// The state after one step that maps `F = I` to `diag(-0.3, 1, 1)` (turned inside out along x).
fn after_an_inverting_step<M: Constitutive<3>>(m: &M) -> Result<(), Failure> {
    let mut s = m.rest_state();
    let dt = 1e-3;
    m.advance(
        &mut s,
        &((diag(-0.3, 1.0, 1.0) - Matrix3::identity()) / dt),
        dt,
    );
    m.check(&s)
}

#[test]
fn every_model_reports_an_inverting_step_as_inverted() {
    let water = Fluid::new(1e5, 7.0, 1000.0).unwrap();
    let sand = Sand::klar_2016();
    let snow = Snow::stomakhin_2013();
    let results = [
        (
            "neo-hookean",
            after_an_inverting_step(&NeoHookean::new(1e4, 0.3, 1000.0).unwrap()),
        ),
        (
            "fixed-corotated",
            after_an_inverting_step(&FixedCorotated::new(1e4, 0.3, 1000.0).unwrap()),
        ),
        ("fluid", after_an_inverting_step(&water)),
        (
            "viscous fluid",
            after_an_inverting_step(&ViscousFluid::new(water, 5.0, 0.01).unwrap()),
        ),
        ("snow", after_an_inverting_step(&snow)),
        (
            "varied snow",
            after_an_inverting_step(&VariedSnow::new(snow, 2.0).unwrap()),
        ),
        ("sand", after_an_inverting_step(&sand)),
        (
            "corrected sand",
            after_an_inverting_step(&CorrectedSand(sand)),
        ),
        (
            "von-mises",
            after_an_inverting_step(&VonMises::new(5e7, 0.33, 2700.0, 2e5, 2e6).unwrap()),
        ),
        (
            "fracture",
            after_an_inverting_step(&Fracture::new(3e7, 0.2, 2400.0, 3e4, 100.0, 0.01).unwrap()),
        ),
    ];
    for (model, r) in results {
        assert!(matches!(r, Err(Failure::Inverted { .. })), "{model}: {r:?}");
    }
    // 2D fixed-corotated has its own state (F alone).
    let fc = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
    let f = firn_math::Matrix2::new(-0.3, 0.0, 0.0, 1.0);
    assert_eq!(
        <FixedCorotated as Constitutive<2>>::check(&fc, &f),
        Err(Failure::Inverted { j: -0.3 })
    );
}
