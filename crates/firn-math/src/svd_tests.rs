use super::*;
use proptest::prelude::*;

/// Tolerance for orthonormality, determinants and relative reconstruction.
const TOL: f64 = 1e-5;

fn to64<const D: usize>(m: &Matrix<D>) -> nalgebra::SMatrix<f64, D, D> {
    m.map(f64::from)
}

/// Frobenius norm of `U diag(sigma) V^T - F`, evaluated in f64, relative to `|F|`.
fn rel_reconstruction<const D: usize>(f: &Matrix<D>, d: &Svd<D>) -> f64 {
    let u = to64(&d.u);
    let v = to64(&d.v);
    let s = nalgebra::SMatrix::<f64, D, D>::from_diagonal(&d.sigma.map(f64::from));
    let f64m = to64(f);
    let err = (u * s * v.transpose() - f64m).norm();
    let scale = f64m.norm();
    if scale == 0.0 { err } else { err / scale }
}

fn dyn64<const D: usize>(m: &Matrix<D>) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_fn(D, D, |i, j| f64::from(m[(i, j)]))
}

fn orthonormality_error<const D: usize>(m: &Matrix<D>) -> f64 {
    let m = to64(m);
    (m.transpose() * m - nalgebra::SMatrix::<f64, D, D>::identity()).amax()
}

/// Checks every documented property of a decomposition; returns a description on failure.
fn check_svd<const D: usize>(f: &Matrix<D>, d: &Svd<D>) -> Result<(), String> {
    let all_finite =
        d.u.iter()
            .chain(d.v.iter())
            .chain(d.sigma.iter())
            .all(|x| x.is_finite());
    if !all_finite {
        return Err(format!("non-finite output {d:?}"));
    }
    let rec = rel_reconstruction(f, d);
    if rec > TOL {
        return Err(format!("reconstruction error {rec:e}"));
    }
    for (name, m) in [("U", &d.u), ("V", &d.v)] {
        let o = orthonormality_error(m);
        if o > TOL {
            return Err(format!("{name} not orthonormal: {o:e}"));
        }
        let det = dyn64(m).determinant();
        if (det - 1.0).abs() > TOL {
            return Err(format!("det {name} = {det}"));
        }
    }
    let s = d.sigma;
    for i in 0..D - 1 {
        if s[i] < 0.0 {
            return Err(format!("sigma[{i}] negative: {s:?}"));
        }
        let next = if i + 1 == D - 1 {
            s[i + 1].abs()
        } else {
            s[i + 1]
        };
        if s[i] < next {
            return Err(format!("sigma not sorted: {s:?}"));
        }
    }
    // Sign of the last singular value against det F, where it is meaningful.
    let det = dyn64(f).determinant();
    let smax = f64::from(s[0]);
    let last = f64::from(s[D - 1]);
    if last.abs() > 1e-4 * smax && (last < 0.0) != (det < 0.0) {
        return Err(format!(
            "sign of last sigma {s:?} disagrees with det F = {det:e}"
        ));
    }
    Ok(())
}

/// Checks that `r` is a rotation with `r^T f` symmetric, and PSD for `det f > 0`.
fn check_polar3(f: &Matrix3, r: &Matrix3) -> Result<(), String> {
    let o = orthonormality_error(r);
    let det = to64(r).determinant();
    if o > TOL || (det - 1.0).abs() > TOL {
        return Err(format!("R not a rotation: orth {o:e}, det {det}"));
    }
    let s = to64(r).transpose() * to64(f);
    let scale = to64(f).norm().max(f64::MIN_POSITIVE);
    let asym = (s - s.transpose()).amax() / scale;
    if asym > TOL {
        return Err(format!("R^T F not symmetric: {asym:e}"));
    }
    if to64(f).determinant() > 0.0 {
        let min_eig = (0.5 * (s + s.transpose())).symmetric_eigenvalues().min();
        if min_eig < -TOL * scale {
            return Err(format!("R^T F not PSD: min eigenvalue {min_eig:e}"));
        }
    }
    Ok(())
}

fn check_polar2(f: &Matrix2, r: &Matrix2) -> Result<(), String> {
    let o = orthonormality_error(r);
    let det = to64(r).determinant();
    if o > TOL || (det - 1.0).abs() > TOL {
        return Err(format!("R not a rotation: orth {o:e}, det {det}"));
    }
    let s = to64(r).transpose() * to64(f);
    let scale = to64(f).norm().max(f64::MIN_POSITIVE);
    let asym = (s - s.transpose()).amax() / scale;
    if asym > TOL {
        return Err(format!("R^T F not symmetric: {asym:e}"));
    }
    if to64(f).determinant() > 0.0 {
        let min_eig = (0.5 * (s + s.transpose())).symmetric_eigenvalues().min();
        if min_eig < -TOL * scale {
            return Err(format!("R^T F not PSD: min eigenvalue {min_eig:e}"));
        }
    }
    Ok(())
}

/// Singular values agree with nalgebra's (f64) SVD up to the sign convention.
fn check_against_nalgebra<const D: usize>(f: &Matrix<D>, d: &Svd<D>) -> Result<(), String> {
    let reference = dyn64(f).singular_values();
    let mut r: Vec<f64> = reference.iter().copied().collect();
    r.sort_by(|a, b| b.total_cmp(a));
    let scale = r[0].max(f64::MIN_POSITIVE);
    for i in 0..D {
        let diff = (f64::from(d.sigma[i]).abs() - r[i]).abs();
        if diff > TOL * scale {
            return Err(format!("sigma {:?} vs nalgebra {r:?}", d.sigma));
        }
    }
    Ok(())
}

fn rotation3(axis: [f32; 3], angle: f32) -> Matrix3 {
    let a = nalgebra::Vector3::new(axis[0], axis[1], axis[2]);
    let a = if a.norm() < 1e-3 {
        nalgebra::Vector3::z()
    } else {
        a
    };
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), angle).into_inner()
}

fn rotation2(angle: f32) -> Matrix2 {
    nalgebra::Rotation2::new(angle).into_inner()
}

fn arb_matrix3() -> impl Strategy<Value = Matrix3> {
    proptest::array::uniform9(-2.0f32..2.0).prop_map(|a| Matrix3::from_row_slice(&a))
}

fn arb_matrix2() -> impl Strategy<Value = Matrix2> {
    proptest::array::uniform4(-2.0f32..2.0).prop_map(|a| Matrix2::from_row_slice(&a))
}

/// Log-uniform magnitude in 1e-3 .. 1e3 with a random sign.
fn arb_scale() -> impl Strategy<Value = f32> {
    (-3.0f32..3.0, any::<bool>()).prop_map(|(e, neg)| {
        let m = 10f32.powf(e);
        if neg { -m } else { m }
    })
}

fn arb_axis() -> impl Strategy<Value = [f32; 3]> {
    proptest::array::uniform3(-1.0f32..1.0)
}

/// rotation * diag(scales) * rotation, scales in +-(1e-3 .. 1e3).
fn arb_stretched3() -> impl Strategy<Value = Matrix3> {
    (
        arb_axis(),
        -4.0f32..4.0,
        proptest::array::uniform3(arb_scale()),
        arb_axis(),
        -4.0f32..4.0,
    )
        .prop_map(|(a1, t1, s, a2, t2)| {
            rotation3(a1, t1)
                * Matrix3::from_diagonal(&Vector3::new(s[0], s[1], s[2]))
                * rotation3(a2, t2)
        })
}

fn arb_stretched2() -> impl Strategy<Value = Matrix2> {
    (
        -4.0f32..4.0,
        proptest::array::uniform2(arb_scale()),
        -4.0f32..4.0,
    )
        .prop_map(|(t1, s, t2)| {
            rotation2(t1) * Matrix2::from_diagonal(&Vector2::new(s[0], s[1])) * rotation2(t2)
        })
}

/// rotation * diag(nearly repeated / degenerate values) * rotation.
fn arb_clustered3() -> impl Strategy<Value = Matrix3> {
    let value = prop_oneof![Just(0.0f32), Just(1.0f32), Just(-1.0f32), 0.999f32..1.001];
    (
        arb_axis(),
        -4.0f32..4.0,
        proptest::array::uniform3(value),
        arb_axis(),
        -4.0f32..4.0,
    )
        .prop_map(|(a1, t1, s, a2, t2)| {
            rotation3(a1, t1)
                * Matrix3::from_diagonal(&Vector3::new(s[0], s[1], s[2]))
                * rotation3(a2, t2)
        })
}

fn any_matrix3() -> impl Strategy<Value = Matrix3> {
    prop_oneof![arb_matrix3(), arb_stretched3(), arb_clustered3()]
}

fn any_matrix2() -> impl Strategy<Value = Matrix2> {
    prop_oneof![arb_matrix2(), arb_stretched2()]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn svd3_properties(f in any_matrix3()) {
        let d = svd3(&f);
        prop_assert!(check_svd(&f, &d).is_ok(), "{:?} for F = {f:?}", check_svd(&f, &d));
    }

    #[test]
    fn svd3_matches_nalgebra(f in prop_oneof![arb_matrix3(), arb_stretched3()]) {
        let d = svd3(&f);
        let r = check_against_nalgebra(&f, &d);
        prop_assert!(r.is_ok(), "{r:?} for F = {f:?}");
    }

    #[test]
    fn polar3_properties(f in any_matrix3()) {
        let r = check_polar3(&f, &polar3(&f));
        prop_assert!(r.is_ok(), "{r:?} for F = {f:?}");
    }

    #[test]
    fn svd2_properties(f in any_matrix2()) {
        let d = svd2(&f);
        prop_assert!(check_svd(&f, &d).is_ok(), "{:?} for F = {f:?}", check_svd(&f, &d));
        let r = check_against_nalgebra(&f, &d);
        prop_assert!(r.is_ok(), "{r:?} for F = {f:?}");
    }

    #[test]
    fn polar2_properties(f in any_matrix2()) {
        let r = polar2(&f);
        let c = check_polar2(&f, &r);
        prop_assert!(c.is_ok(), "{c:?} for F = {f:?}");
        // polar2 is the rotation of svd2.
        let d = svd2(&f);
        prop_assert!((to64(&(d.u * d.v.transpose())) - to64(&r)).amax() < TOL);
    }

    #[test]
    fn generic_dispatch_matches(f3 in arb_matrix3(), f2 in arb_matrix2()) {
        let a = svd::<3>(&f3);
        let b = svd3(&f3);
        prop_assert_eq!(a.u, b.u);
        prop_assert_eq!(a.sigma, b.sigma);
        prop_assert_eq!(a.v, b.v);
        prop_assert_eq!(polar::<3>(&f3), polar3(&f3));
        let a = svd::<2>(&f2);
        let b = svd2(&f2);
        prop_assert_eq!(a.u, b.u);
        prop_assert_eq!(a.sigma, b.sigma);
        prop_assert_eq!(a.v, b.v);
        prop_assert_eq!(polar::<2>(&f2), polar2(&f2));
    }
}

fn assert_svd3(f: Matrix3) -> Svd<3> {
    let d = svd3(&f);
    if let Err(e) = check_svd(&f, &d) {
        panic!("{e} for F = {f:?}");
    }
    if let Err(e) = check_polar3(&f, &polar3(&f)) {
        panic!("{e} for F = {f:?}");
    }
    d
}

fn assert_svd2(f: Matrix2) -> Svd<2> {
    let d = svd2(&f);
    if let Err(e) = check_svd(&f, &d) {
        panic!("{e} for F = {f:?}");
    }
    if let Err(e) = check_polar2(&f, &polar2(&f)) {
        panic!("{e} for F = {f:?}");
    }
    d
}

#[test]
fn zero_matrix() {
    let d = assert_svd3(Matrix3::zeros());
    assert_eq!(d.sigma, Vector3::zeros());
    let d = assert_svd2(Matrix2::zeros());
    assert_eq!(d.sigma, Vector2::zeros());
    assert_eq!(polar2(&Matrix2::zeros()), Matrix2::identity());
}

#[test]
fn identity_is_exact() {
    let d = assert_svd3(Matrix3::identity());
    assert_eq!(d.sigma, Vector3::new(1.0, 1.0, 1.0));
    assert_eq!(polar3(&Matrix3::identity()), Matrix3::identity());
    let d = assert_svd2(Matrix2::identity());
    assert_eq!(d.sigma, Vector2::new(1.0, 1.0));
    assert_eq!(polar2(&Matrix2::identity()), Matrix2::identity());
}

#[test]
fn diagonal_with_repeated_values() {
    for diag in [
        [2.0, 2.0, 1.0],
        [1.0, 2.0, 2.0],
        [3.0, 3.0, 3.0],
        [0.5, 4.0, 0.5],
        [2.0, 0.0, 2.0],
    ] {
        let d = assert_svd3(Matrix3::from_diagonal(&Vector3::from(diag)));
        let mut expect = diag;
        expect.sort_by(|a, b| b.total_cmp(a));
        for i in 0..3 {
            assert!(
                (d.sigma[i] - expect[i]).abs() < 1e-6,
                "{:?} vs {expect:?}",
                d.sigma
            );
        }
    }
    let d = assert_svd2(Matrix2::from_diagonal(&Vector2::new(1.5, 1.5)));
    assert!((d.sigma - Vector2::new(1.5, 1.5)).amax() < 1e-6);
}

#[test]
fn rank_deficient() {
    // Rank 1: outer product.
    let a = Vector3::new(1.0, -2.0, 0.5);
    let b = Vector3::new(0.3, 0.7, -1.1);
    let d = assert_svd3(a * b.transpose());
    let expect = a.norm() * b.norm();
    assert!((d.sigma[0] - expect).abs() < 1e-5 * expect);
    assert!(d.sigma[1].abs() < 1e-5 * expect && d.sigma[2].abs() < 1e-5 * expect);
    // Rank 2 and an exact single nonzero entry.
    assert_svd3(Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0));
    assert_svd3(Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0));
    let d = assert_svd2(Matrix2::new(1.0, 2.0, 2.0, 4.0));
    assert!(d.sigma[1].abs() < 1e-5);
    assert_svd2(Matrix2::new(0.0, 0.0, -2.0, 0.0));
}

#[test]
fn reflection_has_negative_last_sigma() {
    let f = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    let d = assert_svd3(f);
    assert!(
        (d.sigma - Vector3::new(1.0, 1.0, -1.0)).amax() < 1e-6,
        "{:?}",
        d.sigma
    );
    let f =
        rotation3([0.2, 0.5, -0.3], 1.1) * Matrix3::from_diagonal(&Vector3::new(-3.0, 2.0, 0.5));
    let d = assert_svd3(f);
    assert!(
        (d.sigma - Vector3::new(3.0, 2.0, -0.5)).amax() < 1e-5,
        "{:?}",
        d.sigma
    );
    // A fully inverted element: -I.
    let d = assert_svd3(-Matrix3::identity());
    assert!(
        (d.sigma - Vector3::new(1.0, 1.0, -1.0)).amax() < 1e-6,
        "{:?}",
        d.sigma
    );
    // 2D reflections, including the trace-free case where polar2 falls back to identity.
    let d = assert_svd2(Matrix2::new(1.0, 0.0, 0.0, -1.0));
    assert!((d.sigma - Vector2::new(1.0, -1.0)).amax() < 1e-6);
    let d = assert_svd2(Matrix2::new(0.0, 1.0, 1.0, 0.0));
    assert!((d.sigma - Vector2::new(1.0, -1.0)).amax() < 1e-6);
    let d = assert_svd2(Matrix2::new(-2.0, 0.1, 0.3, 0.5));
    assert!(d.sigma[1] < 0.0);
}

#[test]
fn nearly_inverted_and_extreme_scales() {
    // Nearly flat element, either side of inversion.
    for eps in [1e-4f32, -1e-4, 1e-7, -1e-7, 0.0] {
        let f = rotation3([1.0, 2.0, 3.0], 0.7)
            * Matrix3::from_diagonal(&Vector3::new(1.2, 0.9, eps))
            * rotation3([-1.0, 0.5, 0.2], 2.1);
        assert_svd3(f);
        let f2 = rotation2(0.4) * Matrix2::from_diagonal(&Vector2::new(1.1, eps)) * rotation2(-1.3);
        assert_svd2(f2);
    }
    // sigma_1 / sigma_0 ~ sqrt(eps): the hardest case for the F^T F based method.
    for mid in [1e-4f32, 3e-4, 1e-3, 3e-3] {
        let f = rotation3([0.3, -0.2, 0.9], 1.3)
            * Matrix3::from_diagonal(&Vector3::new(1.0, mid, mid * 0.3))
            * rotation3([0.7, 0.1, -0.4], -0.6);
        assert_svd3(f);
    }
    // Tiny and huge matrices go through the exact power-of-two rescaling.
    let base = Matrix3::new(1.0, 2.0, -1.0, 0.5, -0.3, 2.0, 1.5, 0.2, 0.1);
    for scale in [1e-30f32, 1e-12, 1e-7, 1e7, 1e15, 1e30] {
        assert_svd3(base * scale);
        assert_svd2(Matrix2::new(1.0, 2.0, -0.5, 0.3) * scale);
    }
    // Subnormal entries.
    assert_svd3(Matrix3::identity() * 1e-40);
    assert_svd2(Matrix2::identity() * 1e-40);
}

#[test]
#[should_panic(expected = "supports only D = 2 or D = 3")]
fn svd_panics_for_unsupported_dimension() {
    let _ = svd::<4>(&Matrix::<4>::identity());
}

#[test]
#[should_panic(expected = "supports only D = 2 or D = 3")]
fn polar_panics_for_unsupported_dimension() {
    let _ = polar::<1>(&Matrix::<1>::identity());
}

#[test]
fn non_finite_input_does_not_panic() {
    for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY] {
        let mut f = Matrix3::identity();
        f[(1, 2)] = bad;
        let d = svd3(&f);
        assert!(
            d.sigma.iter().chain(d.u.iter()).any(|x| !x.is_finite()),
            "{d:?}"
        );
        let _ = polar3(&f);
        let mut g = Matrix2::identity();
        g[(0, 1)] = bad;
        let d = svd2(&g);
        assert!(
            d.sigma.iter().chain(d.u.iter()).any(|x| !x.is_finite()),
            "{d:?}"
        );
        let _ = polar2(&g);
    }
}

#[test]
fn sorted_diagonal_and_rotations_are_exact_or_nearly() {
    let f = Matrix3::from_diagonal(&Vector3::new(3.0, 2.0, 0.5));
    let d = svd3(&f);
    assert_eq!(d.sigma, Vector3::new(3.0, 2.0, 0.5));
    assert_eq!(d.u, Matrix3::identity());
    assert_eq!(d.v, Matrix3::identity());
    // The polar rotation of a rotation (times a stretch along its own axes) is itself.
    let r = rotation3([0.3, -0.8, 0.5], 2.5);
    let stretch = Matrix3::from_diagonal(&Vector3::new(1.3, 0.7, 1.1));
    assert!((to64(&polar3(&(r * stretch))) - to64(&r)).amax() < 1e-6);
    let r2 = rotation2(-2.2);
    assert!((to64(&polar2(&(r2 * Matrix2::new(1.2, 0.1, 0.1, 0.8)))) - to64(&r2)).amax() < 1e-6);
}

/// Small deterministic generator for the surveys below.
struct XorShift(u64);

impl XorShift {
    fn next_f32(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    fn rotation(&mut self) -> Matrix3 {
        let axis = [
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
        ];
        rotation3(axis, self.range(-4.0, 4.0))
    }

    /// Matrix of kind `k % 4`: uniform entries, near identity, rotation * diag(+-1e-3 ..
    /// 1e3) * rotation, rotation * diag(clustered / degenerate) * rotation.
    fn matrix(&mut self, k: usize) -> Matrix3 {
        match k % 4 {
            0 => Matrix3::from_fn(|_, _| self.range(-2.0, 2.0)),
            1 => Matrix3::identity() + Matrix3::from_fn(|_, _| self.range(-0.3, 0.3)),
            2 => {
                let (r1, r2) = (self.rotation(), self.rotation());
                let mut s = || {
                    let m = 10f32.powf(self.range(-3.0, 3.0));
                    if self.next_f32() < 0.5 { -m } else { m }
                };
                r1 * Matrix3::from_diagonal(&Vector3::new(s(), s(), s())) * r2
            }
            _ => {
                let (r1, r2) = (self.rotation(), self.rotation());
                let mut s = || match self.next_f32() {
                    u if u < 0.2 => 0.0,
                    u if u < 0.5 => 1.0,
                    u if u < 0.6 => -1.0,
                    _ => self.range(0.999, 1.001),
                };
                r1 * Matrix3::from_diagonal(&Vector3::new(s(), s(), s())) * r2
            }
        }
    }
}

/// Worst relative reconstruction and orthonormality errors of svd3 over `n` matrices of each
/// kind, and of svd2 over `n` uniform matrices; every result is also fully checked.
fn survey(n: usize) -> ([f64; 4], f64, f64) {
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let mut worst = [0.0f64; 4];
    let mut orth = 0.0f64;
    for k in 0..4 * n {
        let f = rng.matrix(k);
        let d = svd3(&f);
        if let Err(e) = check_svd(&f, &d) {
            panic!("{e} for {f:?}");
        }
        worst[k % 4] = worst[k % 4].max(rel_reconstruction(&f, &d));
        orth = orth.max(orthonormality_error(&d.u).max(orthonormality_error(&d.v)));
    }
    let mut worst2 = 0.0f64;
    for _ in 0..n {
        let g = Matrix2::from_fn(|_, _| rng.range(-2.0, 2.0));
        let d = svd2(&g);
        if let Err(e) = check_svd(&g, &d) {
            panic!("{e} for {g:?}");
        }
        worst2 = worst2.max(rel_reconstruction(&g, &d));
    }
    (worst, orth, worst2)
}

/// Guards the accuracy actually achieved (well inside the documented 1e-5).
#[test]
fn survey_accuracy_small() {
    let (worst, orth, worst2) = survey(5_000);
    assert!(worst.iter().all(|&w| w < 2e-6), "{worst:?}");
    assert!(orth < 2e-6 && worst2 < 2e-6, "{orth} {worst2}");
}

/// Worst-case accuracy over millions of random matrices (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn survey_accuracy() {
    let (worst, orth, worst2) = survey(1_000_000);
    println!(
        "svd3 worst relative reconstruction: uniform {:.2e}, near identity {:.2e}, \
         stretched {:.2e}, clustered {:.2e}; orthonormality {orth:.2e}",
        worst[0], worst[1], worst[2], worst[3]
    );
    println!("svd2 worst relative reconstruction: {worst2:.2e}");
}

/// Rough throughput numbers (run in release with `--ignored --nocapture`); no assertions.
#[test]
#[ignore]
fn timing() {
    use std::hint::black_box;
    use std::time::Instant;
    let mut rng = XorShift(12345);
    let n = 4096;
    let near3: Vec<Matrix3> = (0..n).map(|_| rng.matrix(1)).collect();
    let uniform3: Vec<Matrix3> = (0..n).map(|_| rng.matrix(0)).collect();
    let near2: Vec<Matrix2> = (0..n)
        .map(|_| Matrix2::identity() + Matrix2::from_fn(|_, _| rng.range(-0.3, 0.3)))
        .collect();
    // Best of many short runs, to see past other load on the machine.
    let time = |name: &str, work: &dyn Fn() -> f32| {
        let mut best = f64::INFINITY;
        let mut acc = 0.0;
        for _ in 0..40 {
            let t = Instant::now();
            for _ in 0..5 {
                acc += work();
            }
            best = best.min(t.elapsed().as_secs_f64() * 1e9 / (5 * n) as f64);
        }
        println!("{name}: {best:.1} ns/call ({acc})");
    };
    let sum3 = |v: &[Matrix3], f: fn(&Matrix3) -> f32| v.iter().map(|m| f(black_box(m))).sum();
    let sum2 = |v: &[Matrix2], f: fn(&Matrix2) -> f32| v.iter().map(|m| f(black_box(m))).sum();
    time("svd3 (near identity)", &|| {
        sum3(&near3, |m| black_box(svd3(m)).sigma[2])
    });
    time("svd3 (uniform [-2,2])", &|| {
        sum3(&uniform3, |m| black_box(svd3(m)).sigma[2])
    });
    time("polar3 (near identity)", &|| {
        sum3(&near3, |m| black_box(polar3(m))[(0, 1)])
    });
    time("svd2 (near identity)", &|| {
        sum2(&near2, |m| black_box(svd2(m)).sigma[1])
    });
    time("polar2 (near identity)", &|| {
        sum2(&near2, |m| black_box(polar2(m))[(0, 1)])
    });
    time("nalgebra f32 SVD (near identity)", &|| {
        sum3(&near3, |m| black_box(m.svd(true, true)).singular_values[2])
    });
}
