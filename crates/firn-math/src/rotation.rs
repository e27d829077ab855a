//! Warm-started extraction of the rotation of a 3x3 matrix (Müller, Bender, Chentanez, Macklin
//! 2016, "A Robust Method to Extract the Rotational Part of Deformations", eq. 7).
//!
//! The rotation `R` maximising `tr(R^T F)` over proper rotations is the polar rotation of the
//! rotation-variant SVD, `R = U V^T` (also for inverted `F`). Müller's fixed-point iteration
//! rotates a unit quaternion `q` by `omega = sum_i r_i x f_i / |sum_i r_i . f_i|` until `omega`
//! vanishes. Started from the previous step's rotation (a particle's `F` changes little per
//! step), it converges in one or two iterations, several times cheaper than a full SVD. The
//! quaternion update uses the normalised `(1, omega / 2)`, exact in the limit the iteration
//! converges to, so no trigonometry is needed. If it has not converged after
//! [`MAX_ITERATIONS`], the SVD gives the answer (and a fresh warm start).

use crate::simd::{Lane, LaneMatrix, SIMD_WIDTH, SimdReal, array_fn};
use crate::{Matrix3, Real, polar3};

/// Iterations before falling back to the SVD.
pub const MAX_ITERATIONS: usize = 12;
/// Convergence threshold on the rotation update angle (radians).
const TOLERANCE: Real = 1e-6;

/// A unit quaternion `(w, x, y, z)` stored per particle as the warm start.
pub type Quat = [Real; 4];

/// The identity rotation as a quaternion.
pub const QUAT_IDENTITY: Quat = [1.0, 0.0, 0.0, 0.0];

/// Rotation matrix of a unit quaternion.
#[inline(always)]
pub fn quat_to_matrix(q: &Quat) -> Matrix3 {
    let r = quat_rows(q);
    Matrix3::from_fn(|i, j| r[i][j])
}

/// Rows of the rotation matrix of a unit quaternion (or a batch of them).
#[inline(always)]
pub fn quat_rows<T: Lane>(q: &[T; 4]) -> [[T; 3]; 3] {
    let [w, x, y, z] = *q;
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    let (one, two) = (T::splat(1.0), T::splat(2.0));
    [
        [one - two * (yy + zz), two * (xy - wz), two * (xz + wy)],
        [two * (xy + wz), one - two * (xx + zz), two * (yz - wx)],
        [two * (xz - wy), two * (yz + wx), one - two * (xx + yy)],
    ]
}

/// Unit quaternion of a rotation matrix.
#[inline(always)]
pub(crate) fn matrix_to_quat(r: &Matrix3) -> Quat {
    // Shepperd's method: pick the largest of w, x, y, z to divide by.
    let t = r[(0, 0)] + r[(1, 1)] + r[(2, 2)];
    let q = if t > 0.0 {
        let s = (t + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (r[(2, 1)] - r[(1, 2)]) / s,
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(1, 0)] - r[(0, 1)]) / s,
        ]
    } else if r[(0, 0)] > r[(1, 1)] && r[(0, 0)] > r[(2, 2)] {
        let s = (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).sqrt() * 2.0;
        [
            (r[(2, 1)] - r[(1, 2)]) / s,
            0.25 * s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
        ]
    } else if r[(1, 1)] > r[(2, 2)] {
        let s = (1.0 + r[(1, 1)] - r[(0, 0)] - r[(2, 2)]).sqrt() * 2.0;
        [
            (r[(0, 2)] - r[(2, 0)]) / s,
            (r[(0, 1)] + r[(1, 0)]) / s,
            0.25 * s,
            (r[(1, 2)] + r[(2, 1)]) / s,
        ]
    } else {
        let s = (1.0 + r[(2, 2)] - r[(0, 0)] - r[(1, 1)]).sqrt() * 2.0;
        [
            (r[(1, 0)] - r[(0, 1)]) / s,
            (r[(0, 2)] + r[(2, 0)]) / s,
            (r[(1, 2)] + r[(2, 1)]) / s,
            0.25 * s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// Whether a stationary rotation `r` is the maximum of `tr(R^T F)`: there `S = R^T F` is
/// symmetric with eigenvalues whose pairwise sums are all >= 0 (at most one, the smallest in
/// magnitude, is negative), i.e. `tr(S) I - S` is positive semi-definite. At the other
/// stationary points two eigenvalues are flipped and some pair sum is negative.
#[inline(always)]
fn is_maximum(r: &Matrix3, f: &Matrix3, scale: Real) -> bool {
    let s = r.transpose() * f;
    let sym = (s + s.transpose()) * 0.5;
    let m = Matrix3::identity() * sym.trace() - sym;
    let tol = -1e-5 * scale;
    let minor = |i: usize, j: usize| m[(i, i)] * m[(j, j)] - m[(i, j)] * m[(j, i)];
    m[(0, 0)] >= tol
        && m[(1, 1)] >= tol
        && m[(2, 2)] >= tol
        && minor(0, 1) >= tol * scale
        && minor(0, 2) >= tol * scale
        && minor(1, 2) >= tol * scale
        && m.determinant() >= tol * scale * scale
}

/// What one iteration learns at rotation `r` (rows) of `f` (rows): the diagonal of
/// `S = R^T F` (the column dots `r_i . f_i`), and the update `omega` with its squared angle.
#[inline(always)]
fn iterate<T: Lane>(r: &[[T; 3]; 3], f: &[[T; 3]; 3], scale: T) -> ([T; 3], [T; 3], T) {
    let zero = T::splat(0.0);
    let mut num = [zero; 3];
    let mut diag = [zero; 3];
    for i in 0..3 {
        let (rx, ry, rz) = (r[0][i], r[1][i], r[2][i]);
        let (fx, fy, fz) = (f[0][i], f[1][i], f[2][i]);
        num[0] = num[0] + (ry * fz - rz * fy);
        num[1] = num[1] + (rz * fx - rx * fz);
        num[2] = num[2] + (rx * fy - ry * fx);
        diag[i] = rx * fx + ry * fy + rz * fz;
    }
    let den = diag[0] + diag[1] + diag[2];
    let inv = T::splat(1.0) / (den.abs() + T::splat(1e-9) * scale);
    let omega = [num[0] * inv, num[1] * inv, num[2] * inv];
    let angle2 = omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2];
    (diag, omega, angle2)
}

/// `q <- normalise((1, omega / 2)) * q`.
#[inline(always)]
fn rotate<T: Lane>(q: &[T; 4], omega: &[T; 3]) -> [T; 4] {
    let half = T::splat(0.5);
    let d = [
        T::splat(1.0),
        half * omega[0],
        half * omega[1],
        half * omega[2],
    ];
    let [w, x, y, z] = *q;
    let p = [
        d[0] * w - d[1] * x - d[2] * y - d[3] * z,
        d[0] * x + d[1] * w + d[2] * z - d[3] * y,
        d[0] * y - d[1] * z + d[2] * w + d[3] * x,
        d[0] * z + d[1] * y - d[2] * x + d[3] * w,
    ];
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n, p[3] / n]
}

/// Whether every pair of diagonal entries of `S = R^T F` sums to `>= 0` (to `-1e-5 scale`),
/// as it does at the maximum of `tr(R^T F)`.
#[inline(always)]
fn pairs_ok(diag: &[Real; 3], scale: Real) -> bool {
    let tol = -1e-5 * scale;
    diag[0] + diag[1] >= tol && diag[0] + diag[2] >= tol && diag[1] + diag[2] >= tol
}

/// Polar rotation of `f`, warm-started from and written back to `q` (Müller et al. 2016).
#[inline]
pub fn polar3_warm(f: &Matrix3, q: &mut Quat) -> Matrix3 {
    let scale = f.abs().max();
    if !(scale.is_finite() && scale > 0.0) {
        return Matrix3::identity();
    }
    let rows = [f.row(0), f.row(1), f.row(2)].map(|r| [r[0], r[1], r[2]]);
    for iteration in 0..MAX_ITERATIONS {
        let (diag, omega, angle2) = iterate(&quat_rows(q), &rows, scale);
        if angle2 < TOLERANCE * TOLERANCE {
            // At the maximum every pair of diagonal entries of S = R^T F sums to >= 0 (free: the
            // column dots above). A start that needed several iterations may have reached a
            // saddle instead (two axes flipped), so it gets the full test; a warm start that
            // converged at once is in the maximum's basin.
            let r = quat_to_matrix(q);
            if pairs_ok(&diag, scale) && (iteration <= 1 || is_maximum(&r, f, scale)) {
                return r;
            }
            // A saddle of tr(R^T F): let the SVD decide.
            break;
        }
        *q = rotate(q, &omega);
    }
    let r = polar3(f);
    *q = matrix_to_quat(&r);
    r
}

/// [`polar3_warm`] for a batch of matrices, one per lane: the iterations run on all lanes at
/// once until every lane has converged (the saddle test of a lane that converges after more
/// than two runs on that lane alone), and each lane that converges gets its quaternion, bit
/// for bit the one [`polar3_warm`] gives it. Returns a bit per lane (`1 << l`) that this left
/// to [`polar3_warm`]: a lane that needs the SVD, or whose matrix is zero or not finite. Those lanes of `q` may have moved on; the caller
/// runs [`polar3_warm`] on them from their start.
#[inline]
pub fn polar3_warm_lanes(f: &LaneMatrix<3>, q: &mut [SimdReal; 4]) -> u32 {
    let mut scale = SimdReal::ZERO;
    for row in f {
        for e in row {
            scale = scale.max(e.abs());
        }
    }
    let scales = scale.to_array();
    // Lanes still iterating, and lanes left to the scalar path.
    let mut open = 0u32;
    for (l, s) in scales.iter().enumerate() {
        if s.is_finite() && *s > 0.0 {
            open |= 1 << l;
        }
    }
    let mut scalar = !open & ((1 << SIMD_WIDTH) - 1);
    for iteration in 0..MAX_ITERATIONS {
        let (diag, omega, angle2) = iterate(&quat_rows(q), f, scale);
        let next = rotate(q, &omega);
        let (angle2, diag) = (angle2.to_array(), array_fn::<_, 3>(|i| diag[i].to_array()));
        let mut lanes = array_fn::<_, 4>(|c| q[c].to_array());
        let next = array_fn::<_, 4>(|c| next[c].to_array());
        for l in 0..SIMD_WIDTH {
            if open & (1 << l) == 0 {
                continue;
            }
            if angle2[l] < TOLERANCE * TOLERANCE {
                open &= !(1 << l);
                let maximum = iteration <= 1 || {
                    let ql: Quat = std::array::from_fn(|c| lanes[c][l]);
                    let fl = crate::lane_matrix(f, l);
                    is_maximum(&quat_to_matrix(&ql), &fl, scales[l])
                };
                if !(pairs_ok(&[diag[0][l], diag[1][l], diag[2][l]], scales[l]) && maximum) {
                    scalar |= 1 << l;
                }
            } else {
                for (c, n) in lanes.iter_mut().zip(&next) {
                    c[l] = n[l];
                }
            }
        }
        *q = array_fn(|c| SimdReal::new(lanes[c]));
        if open == 0 {
            break;
        }
    }
    scalar | open
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rot(ax: Real, ay: Real, az: Real) -> Matrix3 {
        let rx = Matrix3::new(
            1.0,
            0.0,
            0.0,
            0.0,
            ax.cos(),
            -ax.sin(),
            0.0,
            ax.sin(),
            ax.cos(),
        );
        let ry = Matrix3::new(
            ay.cos(),
            0.0,
            ay.sin(),
            0.0,
            1.0,
            0.0,
            -ay.sin(),
            0.0,
            ay.cos(),
        );
        let rz = Matrix3::new(
            az.cos(),
            -az.sin(),
            0.0,
            az.sin(),
            az.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        rz * ry * rx
    }

    proptest! {
        #[test]
        fn matches_the_svd_polar_from_cold_and_warm_starts(
            a in -3.0f32..3.0, b in -3.0f32..3.0, c in -3.0f32..3.0,
            s0 in 0.3f32..3.0, s1 in 0.3f32..3.0, s2 in -2.0f32..3.0,
            d in -3.0f32..3.0, e in -3.0f32..3.0, g in -3.0f32..3.0,
        ) {
            prop_assume!(s2.abs() > 0.05);
            let f = rot(a, b, c) * Matrix3::from_diagonal(&crate::Vector3::new(s0, s1, s2)) * rot(d, e, g);
            let reference = polar3(&f);
            let mut q = QUAT_IDENTITY;
            let cold = polar3_warm(&f, &mut q);
            prop_assert!((cold - reference).norm() < 2e-4, "cold {cold} vs {reference}");
            // Warm start after a small change of F.
            let f2 = f * rot(0.01, -0.02, 0.015);
            let warm = polar3_warm(&f2, &mut q);
            prop_assert!((warm - polar3(&f2)).norm() < 2e-4);
            prop_assert!((warm.determinant() - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn quaternion_round_trip() {
        let r = rot(0.3, -1.2, 2.5);
        let q = matrix_to_quat(&r);
        assert!((quat_to_matrix(&q) - r).norm() < 1e-5);
    }

    #[test]
    fn saddle_points_of_the_iteration_fall_back_to_the_svd() {
        // Starting from the identity these are stationary but not the polar rotation.
        for f in [
            Matrix3::from_diagonal(&crate::Vector3::new(-0.1, -0.1, 1.0)),
            Matrix3::from_diagonal(&crate::Vector3::new(-1.0, -1.0, 1.0)),
        ] {
            let mut q = QUAT_IDENTITY;
            let r = polar3_warm(&f, &mut q);
            assert!((r - polar3(&f)).norm() < 1e-4, "{r}");
            assert!((r.transpose() * f).trace() > 1.0);
        }
    }

    #[test]
    fn degenerate_input_is_finite() {
        let mut q = QUAT_IDENTITY;
        assert_eq!(polar3_warm(&Matrix3::zeros(), &mut q), Matrix3::identity());
        let r = polar3_warm(&Matrix3::from_element(f32::NAN), &mut q);
        assert!(r.iter().all(|x| x.is_finite()));
    }

    /// The batch against the scalar warm start, lane by lane: rotations stretched a little
    /// (converged at once), large steps from a stale warm start (several iterations), an
    /// inverted matrix, a zero and a NaN matrix.
    #[test]
    fn the_batch_polar_gives_each_lane_the_bits_of_the_scalar_one() {
        let (mut on_lanes, mut left) = (0, 0);
        for k in 0..64 {
            let t = k as Real;
            let mut fs = [Matrix3::zeros(); SIMD_WIDTH];
            let mut qs = [QUAT_IDENTITY; SIMD_WIDTH];
            for (l, (f, q)) in fs.iter_mut().zip(qs.iter_mut()).enumerate() {
                let a = 0.37 * t + 0.11 * l as Real;
                let r = rot(a, 0.5 * a, -0.3 * a);
                let stretch = Matrix3::new(1.1, 0.02, 0.0, 0.0, 0.95, 0.01, 0.03, 0.0, 1.02);
                *f = r * stretch;
                // The warm start a step earlier: the polar rotation of this matrix `step`
                // radians back about x (a step of a simulation turns F by far less than 0.05).
                let step = [0.0, 1e-4, 1e-3, 0.05, 1.0][(k + l) % 5];
                *q = QUAT_IDENTITY;
                polar3_warm(&(rot(-step, 0.0, 0.0) * *f), q);
            }
            fs[3] *= Matrix3::from_diagonal(&crate::Vector3::new(1.0, 1.0, -1.0));
            if k % 8 == 0 {
                fs[5] = Matrix3::zeros();
                fs[6][(1, 2)] = Real::NAN;
            }
            let mut lanes: LaneMatrix<3> = [[SimdReal::ZERO; 3]; 3];
            for (a, row) in lanes.iter_mut().enumerate() {
                for (b, e) in row.iter_mut().enumerate() {
                    *e = SimdReal::new(std::array::from_fn(|l| fs[l][(a, b)]));
                }
            }
            let mut q = [0, 1, 2, 3].map(|c| SimdReal::new(std::array::from_fn(|l| qs[l][c])));
            let scalar = polar3_warm_lanes(&lanes, &mut q);
            left += scalar.count_ones();
            on_lanes += SIMD_WIDTH as u32 - scalar.count_ones();
            for l in 0..SIMD_WIDTH {
                if scalar & (1 << l) != 0 {
                    continue;
                }
                let mut want = qs[l];
                polar3_warm(&fs[l], &mut want);
                let got: Quat = std::array::from_fn(|c| q[c].to_array()[l]);
                assert_eq!(
                    got.map(Real::to_bits),
                    want.map(Real::to_bits),
                    "lane {l}, k {k}"
                );
            }
            assert!(
                scalar & (1 << 5) != 0 || k % 8 != 0,
                "a zero matrix is left to the scalar"
            );
        }
        // Most lanes converge on lanes; the far starts, the inverted and the broken ones do not.
        assert!(
            on_lanes > 2 * left && left > 0,
            "{on_lanes} on lanes, {left} left"
        );
    }
}
