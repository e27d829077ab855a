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
    let [w, x, y, z] = *q;
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let (xy, xz, yz) = (x * y, x * z, y * z);
    let (wx, wy, wz) = (w * x, w * y, w * z);
    Matrix3::new(
        1.0 - 2.0 * (yy + zz),
        2.0 * (xy - wz),
        2.0 * (xz + wy),
        2.0 * (xy + wz),
        1.0 - 2.0 * (xx + zz),
        2.0 * (yz - wx),
        2.0 * (xz - wy),
        2.0 * (yz + wx),
        1.0 - 2.0 * (xx + yy),
    )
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

/// Polar rotation of `f`, warm-started from and written back to `q` (Müller et al. 2016).
#[inline]
pub fn polar3_warm(f: &Matrix3, q: &mut Quat) -> Matrix3 {
    let scale = f.abs().max();
    if !(scale.is_finite() && scale > 0.0) {
        return Matrix3::identity();
    }
    for iteration in 0..MAX_ITERATIONS {
        let r = quat_to_matrix(q);
        let mut num = [0.0 as Real; 3];
        let mut diag = [0.0 as Real; 3];
        for i in 0..3 {
            let (rx, ry, rz) = (r[(0, i)], r[(1, i)], r[(2, i)]);
            let (fx, fy, fz) = (f[(0, i)], f[(1, i)], f[(2, i)]);
            num[0] += ry * fz - rz * fy;
            num[1] += rz * fx - rx * fz;
            num[2] += rx * fy - ry * fx;
            diag[i] = rx * fx + ry * fy + rz * fz;
        }
        let den = diag[0] + diag[1] + diag[2];
        let inv = 1.0 / (den.abs() + 1e-9 * scale);
        let omega = [num[0] * inv, num[1] * inv, num[2] * inv];
        let angle2 = omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2];
        if angle2 < TOLERANCE * TOLERANCE {
            // At the maximum every pair of diagonal entries of S = R^T F sums to >= 0 (free: the
            // column dots above). A start that needed several iterations may have reached a
            // saddle instead (two axes flipped), so it gets the full test; a warm start that
            // converged at once is in the maximum's basin.
            let tol = -1e-5 * scale;
            let pairs_ok =
                diag[0] + diag[1] >= tol && diag[0] + diag[2] >= tol && diag[1] + diag[2] >= tol;
            if pairs_ok && (iteration <= 1 || is_maximum(&r, f, scale)) {
                return r;
            }
            // A saddle of tr(R^T F): let the SVD decide.
            break;
        }
        // q <- normalise((1, omega / 2)) * q
        let d = [1.0, 0.5 * omega[0], 0.5 * omega[1], 0.5 * omega[2]];
        let [w, x, y, z] = *q;
        let p = [
            d[0] * w - d[1] * x - d[2] * y - d[3] * z,
            d[0] * x + d[1] * w + d[2] * z - d[3] * y,
            d[0] * y - d[1] * z + d[2] * w + d[3] * x,
            d[0] * z + d[1] * y - d[2] * x + d[3] * w,
        ];
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]).sqrt();
        *q = [p[0] / n, p[1] / n, p[2] / n, p[3] / n];
    }
    let r = polar3(f);
    *q = matrix_to_quat(&r);
    r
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
}
