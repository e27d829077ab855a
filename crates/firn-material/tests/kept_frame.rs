//! One decomposition per plastic step: the return mapping (or fracture's damage update) keeps
//! the principal frame of the deformation it stores, and the next stress evaluation uses it
//! instead of a second SVD; snow, sand and von Mises keep the stress itself, computed from the
//! return mapping's decomposition. Pinned here: after every `advance` the kept frame fits (so
//! the next warm start, and fracture's stress, take the cheap path), and the stress the state
//! gives equals the full-SVD stress of what it stores.

use firn_material::{
    Constitutive, CorrectedSand, CorrectedSandState, Fracture, FractureState, Sand, SandState,
    Snow, SnowState, VariedSnow, VariedSnowState, VonMises, VonMisesState,
};
use firn_math::{Matrix, Quat, Real, svd_in_frame};

/// A frame that never fits: the stress then takes the full SVD (the reference).
const NO_FRAME: Quat = [Real::NAN; 4];

/// Deterministic velocity gradients (1/s) of mixed stretch, shear and rotation.
fn gradients<const D: usize>(steps: usize, scale: Real) -> Vec<Matrix<D>> {
    let mut seed = 0x2545f491u32;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed as Real / u32::MAX as Real) * 2.0 - 1.0
    };
    (0..steps)
        .map(|_| Matrix::<D>::from_fn(|_, _| next() * scale))
        .collect()
}

/// Advance `m` from rest through the gradients; after each step the kept frame must fit the
/// stored deformation and the stress the state gives must match the full-SVD stress of what it
/// stores (`reference`) to `2e-6` of the state's P-wave modulus (`rho c^2`, hardening
/// included), a strain-equivalent error of 16 `f32` epsilons: both paths round the singular
/// values near 1 at that level (`sigma - 1` and `ln sigma` cancel there). Measured (build of
/// 2026-12-25, the plastic models keeping their stress from the return mapping): at most
/// 1.79e-6 (3D sand), 1.55e-6, 1.42e-6 and 1.23e-6 (3D corrected sand, von Mises and snow;
/// von Mises 1.38e-6 before its stress read the projection's log strains),
/// 0.3e-6 to 0.84e-6 in 2D and for fracture (which keeps its frame only).
/// Against an `f64` SVD of the stored `F_E` (400 steps in 3D), sand's kept stress is within
/// 1.6e-6 and von Mises' within 1.2e-6, an `f32` full SVD within 0.65e-6 and 0.68e-6: the kept
/// stress is exact for `U diag(sigma) V^T` with the return mapping's `V`, which the Jacobi
/// rotations leave orthogonal only to a few `f32` epsilons; the frame's stress was within
/// 1.1e-6 (2.7e-6 before the Gram-Schmidt step of `svd_in_frame`).
fn check<const D: usize, M: Constitutive<D>>(
    name: &str,
    m: &M,
    scale: Real,
    parts: impl Fn(&M::State) -> (Matrix<D>, Quat),
    reference: impl Fn(&M::State) -> Matrix<D>,
) {
    let mut s = m.rest_state();
    let dt = 1e-3;
    let mut worst: Real = 0.0;
    for (k, g) in gradients::<D>(400, scale).iter().enumerate() {
        m.advance(&mut s, g, dt);
        assert!(
            m.check(&s).is_ok(),
            "{name} D={D}: step {k} left the state inadmissible"
        );
        let (f, q) = parts(&s);
        assert!(
            svd_in_frame(&f, &q).is_some(),
            "{name} D={D}: step {k}: the kept frame does not fit the stored deformation"
        );
        let kept = m.kirchhoff(&s);
        let full = reference(&s);
        let modulus = m.density() * m.wave_speed_at(&s).powi(2);
        worst = worst.max((kept - full).norm() / modulus);
    }
    assert!(
        worst < 2e-6,
        "{name} D={D}: kept stress off by {worst:e} of the modulus"
    );
    eprintln!("{name} D={D}: largest difference {worst:.2e} of the modulus");
}

fn all_models<const D: usize>() {
    let snow = Snow::stomakhin_2013();
    check::<D, _>(
        "snow",
        &snow,
        40.0,
        |s: &SnowState<D>| (s.fe, s.frame),
        |s| snow.kirchhoff(&snow.state(s.fe, s.jp)),
    );
    let varied = VariedSnow::new(snow, 2.0).unwrap();
    check::<D, _>(
        "varied snow",
        &varied,
        40.0,
        |s: &VariedSnowState<D>| (s.fe, s.frame),
        |s| varied.kirchhoff(&varied.state(s.fe, s.jp, s.hardness).unwrap()),
    );
    let sand = Sand::klar_2016();
    check::<D, _>(
        "sand",
        &sand,
        60.0,
        |s: &SandState<D>| (s.fe, s.frame),
        |s| sand.kirchhoff_of(&s.fe),
    );
    check::<D, _>(
        "corrected sand",
        &CorrectedSand(sand),
        60.0,
        |s: &CorrectedSandState<D>| (s.fe, s.frame),
        |s| sand.kirchhoff_of(&s.fe),
    );
    let steel = VonMises::new(2e11, 0.3, 7800.0, 2.5e8, 1e9).unwrap();
    check::<D, _>(
        "von Mises",
        &steel,
        20.0,
        |s: &VonMisesState<D>| (s.fe, s.frame),
        |s| steel.kirchhoff_of(&s.fe),
    );
    let glass = Fracture::new(1e6, 0.2, 2000.0, 1e4, 10.0, 0.01).unwrap();
    check::<D, _>(
        "fracture",
        &glass,
        5.0,
        |s: &FractureState<D>| (s.f, s.frame),
        |s| {
            glass.kirchhoff(&FractureState {
                frame: NO_FRAME,
                ..*s
            })
        },
    );
}

#[test]
fn plastic_models_reuse_the_frame_of_their_return_mapping_in_2d() {
    all_models::<2>();
}

#[test]
fn plastic_models_reuse_the_frame_of_their_return_mapping_in_3d() {
    all_models::<3>();
}

/// The Hencky stress `U (2 mu ln S + lambda tr(ln S) I) U^T` of `fe` in `f64` (nalgebra's
/// SVD), stretches floored at 0.05 as `hencky.rs` continues them.
fn hencky_f64(mu: f64, lambda: f64, fe: &Matrix<3>) -> nalgebra::Matrix3<f64> {
    let d = fe.map(f64::from).svd(true, true);
    let u = d.u.expect("U asked for");
    let e = d.singular_values.map(|s| s.max(0.05).ln());
    let tr = e.sum();
    let t = e.map(|e| 2.0 * mu * e + lambda * tr);
    u * nalgebra::Matrix3::from_diagonal(&t) * u.transpose()
}

/// The stress sand and von Mises keep against an `f64` Hencky stress of the `F_E` they store,
/// over the 400 steps of [`check`] in 3D, relative to the P-wave modulus: within `2e-6`, the
/// bound of [`check`]. Measured (2026-12-25): sand 1.6e-6, von Mises 1.2e-6; an `f32` full
/// SVD of the same `F_E` is within 0.65e-6 and 0.68e-6 (the kept stress is exact for
/// `U diag(sigma) V^T` with the return mapping's `V`, orthogonal to a few epsilons).
#[test]
fn the_kept_hencky_stress_is_within_2e_6_of_an_f64_one() {
    fn worst<M: Constitutive<3>>(
        m: &M,
        scale: Real,
        fe: impl Fn(&M::State) -> Matrix<3>,
        lame: (f64, f64),
        full: impl Fn(&Matrix<3>) -> Matrix<3>,
    ) -> (f64, f64) {
        let mut s = m.rest_state();
        let (mut kept, mut f32_svd) = (0.0f64, 0.0f64);
        for g in gradients::<3>(400, scale) {
            m.advance(&mut s, &g, 1e-3);
            let want = hencky_f64(lame.0, lame.1, &fe(&s));
            let modulus = f64::from(m.density() * m.wave_speed_at(&s).powi(2));
            let off = |t: Matrix<3>| (t.map(f64::from) - want).norm() / modulus;
            kept = kept.max(off(m.kirchhoff(&s)));
            f32_svd = f32_svd.max(off(full(&fe(&s))));
        }
        (kept, f32_svd)
    }
    let sand = Sand::klar_2016();
    let steel = VonMises::new(2e11, 0.3, 7800.0, 2.5e8, 1e9).unwrap();
    let of = |l: firn_material::Lame| (f64::from(l.mu), f64::from(l.lambda));
    for (name, (kept, f32_svd)) in [
        (
            "sand",
            worst(
                &sand,
                60.0,
                |s: &SandState<3>| s.fe,
                of(sand.lame),
                |f| sand.kirchhoff_of(f),
            ),
        ),
        (
            "von Mises",
            worst(
                &steel,
                20.0,
                |s: &VonMisesState<3>| s.fe,
                of(steel.lame),
                |f| steel.kirchhoff_of(f),
            ),
        ),
    ] {
        eprintln!("{name}: kept stress {kept:.2e}, f32 full SVD {f32_svd:.2e} of the modulus");
        assert!(
            kept < 2e-6,
            "{name}: kept stress off by {kept:e} of the modulus"
        );
        assert!(f32_svd < 2e-6, "{name}: f32 SVD off by {f32_svd:e}");
    }
}
