//! A principal frame kept between steps: the right singular vectors `V` of a matrix
//! `F = U diag(sigma) V^T`, stored as a unit quaternion, from which `U` and `sigma` follow
//! without a new SVD.
//!
//! A plastic model's return mapping decomposes its trial `F_E` and rebuilds
//! `F_E = U diag(sigma) V^T` from the projected singular values. Keeping `V` warm-starts the
//! next step's decomposition ([`svd_warm`]). It also makes a stress evaluation from `F_E`
//! cheap: `F_E V = U diag(sigma)`, so `U` and `sigma` follow from the columns of `F_E V` by one
//! Gram-Schmidt step and a cross product (45 ns against 141 ns for the full polar
//! decomposition, `docs/algorithms.md` sec. 9), which fracture's stress uses (the plastic
//! models keep their stress itself). In 2D the frame is the quaternion of a rotation about
//! `z`, so both dimensions store the same four words.
//!
//! The kept frame is an optimisation, never a source of truth: [`svd_in_frame`] checks that
//! the columns of `F V` are orthogonal (off-diagonal of `(F V)^T (F V)` within
//! [`FIT_TOLERANCE`] of `|F|^2`) and that every `sigma_i > 0` (so `det F > 0`), and
//! [`svd_kept`] falls back to [`crate::svd()`] when they are not (a state built by hand, a
//! frame that went stale).

use crate::rotation::matrix_to_quat;
use crate::{Matrix, Matrix3, QUAT_IDENTITY, Quat, Real, Svd, Vector, quat_to_matrix, svd};

/// Largest accepted `|a_i . a_j| / |F|^2` (Frobenius) of two columns of `F V`: about what
/// [`svd_in_frame`]'s `U diag(sigma) V^T` then misses of `F`, relative to `|F|`. The frame a
/// return mapping stores fits to the rounding of its quaternion (about `1e-7`); `1e-6` keeps
/// the reconstruction within a few `f32` epsilons, as the full SVD's.
pub const FIT_TOLERANCE: Real = 1e-6;

/// Where [`svd_warm`]'s Jacobi rotations stop: the same measure as [`FIT_TOLERANCE`], at four
/// `f32` epsilons (a rotation leaves a residual of about one).
pub(crate) const JACOBI_TOLERANCE: Real = 4.0 * Real::EPSILON;

/// The frame of the identity (an undeformed state).
pub const FRAME_IDENTITY: Quat = QUAT_IDENTITY;

/// The quaternion of a rotation `v` (a 2x2 rotation is embedded as a rotation about `z`).
#[inline(always)]
pub fn frame_of<const D: usize>(v: &Matrix<D>) -> Quat {
    let m = Matrix3::from_fn(|i, j| {
        if i < D && j < D {
            v[(i, j)]
        } else if i == j {
            1.0
        } else {
            0.0
        }
    });
    matrix_to_quat(&m)
}

/// The `D x D` rotation of a frame.
#[inline(always)]
pub fn frame_matrix<const D: usize>(q: &Quat) -> Matrix<D> {
    let m = quat_to_matrix(q);
    Matrix::<D>::from_fn(|i, j| m[(i, j)])
}

/// `F = U diag(sigma) V^T` with `V` the kept frame `q`, if the frame fits `f` (see the module
/// docs); singular values in the frame's column order (descending for a frame taken from
/// [`svd()`]).
#[inline(always)]
pub fn svd_in_frame<const D: usize>(f: &Matrix<D>, q: &Quat) -> Option<Svd<D>> {
    let v = frame_matrix::<D>(q);
    let a = f * v;
    let len = column_lengths(&a);
    let scale = len.sum();
    for i in 0..D {
        for j in i + 1..D {
            let dot = a.column(i).dot(&a.column(j));
            let orthogonal = dot.abs() <= FIT_TOLERANCE * scale;
            if !orthogonal {
                return None;
            }
        }
    }
    from_columns(&a, &len, v)
}

/// Squared lengths of the columns of `a`.
#[inline(always)]
fn column_lengths<const D: usize>(a: &Matrix<D>) -> Vector<D> {
    Vector::<D>::from_fn(|i, _| a.column(i).norm_squared())
}

/// `U` and `sigma` of `A = F V = U diag(sigma)` whose columns are orthogonal, built as in the
/// QR step of an SVD: the longest column normalised, the next longest orthogonalised against
/// it, the shortest their cross product (in 2D the perpendicular of the first), so `U` is a
/// rotation to rounding and the small singular values, whose columns are the worst
/// determined, do not tilt it; `sigma_i = u_i . a_i`. `len` are the squared column lengths.
/// `None` unless every `sigma_i > 0` (a degenerate, inverted or non-finite `F`).
#[inline(always)]
fn from_columns<const D: usize>(a: &Matrix<D>, len: &Vector<D>, v: Matrix<D>) -> Option<Svd<D>> {
    let mut u = Matrix::<D>::zeros();
    if D == 2 {
        let (i, j) = if len[0] >= len[1] { (0, 1) } else { (1, 0) };
        let ui = a.column(i) / len[i].sqrt();
        u.set_column(i, &ui);
        // u_j is u_i turned by +90 degrees when j follows i, by -90 degrees otherwise.
        let turn = if j == 1 { 1.0 } else { -1.0 };
        u[(0, j)] = -turn * ui[1];
        u[(1, j)] = turn * ui[0];
    } else {
        // Columns by decreasing length (a three-element sorting network).
        let (mut i, mut j, mut k) = (0, 1, 2);
        if len[j] > len[i] {
            std::mem::swap(&mut i, &mut j);
        }
        if len[k] > len[j] {
            std::mem::swap(&mut j, &mut k);
        }
        if len[j] > len[i] {
            std::mem::swap(&mut i, &mut j);
        }
        let ui = a.column(i) / len[i].sqrt();
        let aj = a.column(j) - ui * ui.dot(&a.column(j));
        let uj = aj / aj.norm();
        // u_k = u_i x u_j for an even permutation (i, j, k) of (0, 1, 2), minus that otherwise.
        let even = (i + 1) % 3 == j;
        let sign = if even { 1.0 } else { -1.0 };
        let cross = [
            ui[1] * uj[2] - ui[2] * uj[1],
            ui[2] * uj[0] - ui[0] * uj[2],
            ui[0] * uj[1] - ui[1] * uj[0],
        ];
        u.set_column(i, &ui);
        u.set_column(j, &uj);
        for r in 0..3 {
            u[(r, k)] = sign * cross[r];
        }
    }
    let mut sigma = Vector::<D>::zeros();
    for i in 0..D {
        sigma[i] = u.column(i).dot(&a.column(i));
        if !(sigma[i] > 0.0 && sigma[i].is_finite()) {
            return None;
        }
    }
    Some(Svd { u, sigma, v })
}

/// The SVD of `f` from its kept frame `q` where it fits, otherwise a full [`svd()`].
#[inline(always)]
pub fn svd_kept<const D: usize>(f: &Matrix<D>, q: &Quat) -> Svd<D> {
    svd_in_frame(f, q).unwrap_or_else(|| svd(f))
}

/// Largest `tan theta` of a Jacobi rotation that [`svd_warm`] takes to first order.
pub(crate) const SMALL_ANGLE: Real = 1e-3;

/// Largest number of Jacobi sweeps [`svd_warm`] takes before it gives up on the warm start.
pub const MAX_SWEEPS: usize = 4;

/// SVD of `f` warm-started from the kept frame `q` of a nearby matrix (the previous step's
/// `F_E`, so `f = (I + dt grad v) F_E`): one-sided Jacobi (Hestenes) rotations of the columns
/// of `F V` until they are orthogonal to four `f32` epsilons, then `U` and `sigma` as in
/// [`svd_in_frame`]. Near the kept frame `F V` is already nearly orthogonal, so one or two
/// sweeps of three rotations do it, several times cheaper than a full SVD. Singular values in
/// the frame's column order (not sorted); falls back to [`svd()`] for a non-finite, degenerate
/// or inverted `f`, or after [`MAX_SWEEPS`]. In 2D the closed-form [`svd()`] is cheaper and is
/// used directly.
#[inline(always)]
pub fn svd_warm<const D: usize>(f: &Matrix<D>, q: &Quat) -> Svd<D> {
    if D == 3 {
        let f3 = Matrix3::from_fn(|i, j| f[(i, j)]);
        if let Some(d) = jacobi3(&f3, q) {
            return d.as_dim();
        }
    }
    svd(f)
}

/// The 3D warm-started one-sided Jacobi SVD of [`svd_warm`], `None` where it falls back.
#[inline(always)]
pub(crate) fn jacobi3(f: &Matrix3, q: &Quat) -> Option<Svd<3>> {
    let mut v = quat_to_matrix(q);
    let mut a = f * v;
    let scale = a.norm_squared();
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let alpha = a.column(i).norm_squared();
            let beta = a.column(j).norm_squared();
            let gamma = a.column(i).dot(&a.column(j));
            if gamma.abs() <= JACOBI_TOLERANCE * scale || gamma.is_nan() {
                continue;
            }
            rotated = true;
            // The rotation of columns i, j that zeroes their dot product (Golub & Van Loan,
            // sec. 8.6.3, the smaller of the two angles): `t = tan theta` from
            // `tan 2 theta = 2 gamma / (beta - alpha)`. Near the kept frame the angle is tiny,
            // and `t = gamma / (beta - alpha)`, `c = 1 - t^2 / 2`, `s = t` are exact to
            // `t^3` (below `1e-9` here, and `c^2 + s^2 - 1 = t^4 / 4`), without the square
            // roots.
            let small = gamma / (beta - alpha);
            let (c, s) = if small.abs() < SMALL_ANGLE {
                (1.0 - 0.5 * small * small, small)
            } else {
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let c = 1.0 / (1.0 + t * t).sqrt();
                (c, c * t)
            };
            for m in [&mut a, &mut v] {
                for r in 0..3 {
                    let (x, y) = (m[(r, i)], m[(r, j)]);
                    m[(r, i)] = c * x - s * y;
                    m[(r, j)] = s * x + c * y;
                }
            }
        }
        if !rotated {
            return from_columns(&a, &column_lengths(&a), v);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Matrix2, Vector3};

    fn rotation(angle: Real) -> Matrix3 {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize() * (0.5 * angle).sin();
        quat_to_matrix(&[(0.5 * angle).cos(), axis[0], axis[1], axis[2]])
    }

    fn reconstruct<const D: usize>(d: &Svd<D>) -> Matrix<D> {
        d.u * Matrix::<D>::from_diagonal(&d.sigma) * d.v.transpose()
    }

    #[test]
    fn a_kept_frame_gives_the_svd_of_the_matrix_it_was_taken_from() {
        for (k, stretch) in [[1.2, 0.9, 1.05], [1.0, 1.0, 1.0], [3.0, 0.2, 0.7]]
            .iter()
            .enumerate()
        {
            let f = rotation(0.3 + k as Real)
                * Matrix3::from_diagonal(&Vector3::from(*stretch))
                * rotation(-1.1 * k as Real).transpose();
            let full = svd(&f);
            let q = frame_of(&full.v);
            let kept = svd_in_frame(&f, &q).expect("the frame of f fits f");
            assert!(
                (reconstruct(&kept) - f).norm() < 1e-5 * f.norm(),
                "case {k}"
            );
            assert!((kept.u.transpose() * kept.u - Matrix3::identity()).norm() < 2e-5);
            let mut a: Vec<Real> = kept.sigma.iter().copied().collect();
            let mut b: Vec<Real> = full.sigma.iter().copied().collect();
            a.sort_by(|x, y| x.total_cmp(y));
            b.sort_by(|x, y| x.total_cmp(y));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-5 * y, "case {k}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn a_2d_frame_is_a_rotation_about_z() {
        let (c, s) = (0.6f32, 0.8f32);
        let v = Matrix2::new(c, -s, s, c);
        let q = frame_of(&v);
        assert!((frame_matrix::<2>(&q) - v).norm() < 1e-6);
        let f = Matrix2::new(1.3, 0.2, -0.1, 0.8);
        let full = svd(&f);
        let kept = svd_in_frame(&f, &frame_of(&full.v)).expect("fits");
        assert!((reconstruct(&kept) - f).norm() < 1e-5);
    }

    #[test]
    fn a_frame_that_does_not_fit_falls_back_to_the_full_svd() {
        let f = rotation(0.4)
            * Matrix3::from_diagonal(&Vector3::new(1.5, 1.0, 0.6))
            * rotation(-0.9).transpose();
        // The identity frame of a rest state does not fit F = U S V^T with V != I.
        assert!(svd_in_frame(&f, &FRAME_IDENTITY).is_none());
        let d = svd_kept(&f, &FRAME_IDENTITY);
        assert!((reconstruct(&d) - f).norm() < 1e-5 * f.norm());
        // Nor does any frame fit an inverted F (the rotation-variant SVD handles its sign).
        let inverted = f * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let q = frame_of(&svd(&inverted).v);
        assert!(svd_in_frame(&inverted, &q).is_none());
        assert!(svd_kept(&inverted, &q).sigma[2] < 0.0);
        // Nor a degenerate or non-finite one.
        assert!(svd_in_frame(&Matrix3::zeros(), &FRAME_IDENTITY).is_none());
        assert!(svd_in_frame(&(f * Real::NAN), &FRAME_IDENTITY).is_none());
    }

    #[test]
    fn the_warm_svd_of_a_nearby_matrix_is_an_svd() {
        let mut f = rotation(0.7)
            * Matrix3::from_diagonal(&Vector3::new(1.3, 0.8, 0.45))
            * rotation(2.0).transpose();
        let mut q = frame_of(&svd(&f).v);
        let mut seed = 7u32;
        let mut next = || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as Real / (1 << 24) as Real - 0.5
        };
        for step in 0..300 {
            let l = Matrix3::identity() + Matrix3::from_fn(|_, _| next() * 0.05);
            f = l * f;
            let d = svd_warm(&f, &q);
            assert!(
                (reconstruct(&d) - f).norm() < 2e-6 * f.norm(),
                "step {step}"
            );
            for m in [d.u, d.v] {
                assert!(
                    (m.transpose() * m - Matrix3::identity()).norm() < 2e-6,
                    "step {step}"
                );
                assert!(m.determinant() > 0.0, "step {step}");
            }
            let mut a: Vec<Real> = d.sigma.iter().copied().collect();
            let mut b: Vec<Real> = svd(&f).sigma.iter().copied().collect();
            a.sort_by(|x, y| y.total_cmp(x));
            b.sort_by(|x, y| y.total_cmp(x));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 2e-5 * b[0], "step {step}: {a:?} vs {b:?}");
            }
            q = frame_of(&d.v);
        }
    }

    #[test]
    fn the_warm_svd_falls_back_where_a_warm_start_cannot_work() {
        let f = rotation(0.4)
            * Matrix3::from_diagonal(&Vector3::new(1.5, 1.0, -0.6))
            * rotation(-0.9).transpose();
        // Inverted: the rotation-variant SVD's negative last singular value.
        let d = svd_warm(&f, &frame_of(&svd(&f).v));
        assert!(d.sigma[2] < 0.0);
        assert!((reconstruct(&d) - f).norm() < 2e-5 * f.norm());
        // Degenerate and non-finite input give what the full SVD gives.
        let z = svd_warm(&Matrix3::zeros(), &FRAME_IDENTITY);
        assert!(z.sigma.iter().all(|s| *s == 0.0));
        let mut g = f;
        g[(1, 2)] = Real::NAN;
        let nan = svd_warm(&g, &FRAME_IDENTITY);
        assert!(!reconstruct(&nan).iter().all(|x| x.is_finite()));
        // 2D takes the closed form.
        let f2 = Matrix2::new(1.3, 0.2, -0.1, 0.8);
        let d2 = svd_warm(&f2, &FRAME_IDENTITY);
        assert!((reconstruct(&d2) - f2).norm() < 1e-5);
    }
}
