//! The kept principal frame of [`crate::frame`] for a batch of 3x3 matrices, one per lane of a
//! [`SimdReal`]: the warm-started Jacobi SVD ([`svd_warm_lanes`]), the frame of a rotation
//! ([`frame_of_lanes`]) and the rebuild of an SVD ([`LaneSvd`]).
//!
//! Each lane gets the bits the scalar function gives its matrix: the same IEEE operations in
//! the same order (nalgebra sums a 3-vector's products left to right, and a matrix product
//! over the inner index in order). Where the scalar function branches per matrix, the lanes
//! take every branch and select per lane; where it gives up (`None`, or a fallback to the full
//! [`crate::svd()`]) the lane is returned in a bit mask (`1 << l`) for the caller to run the
//! scalar function on.

use crate::frame::{JACOBI_TOLERANCE, MAX_SWEEPS, SMALL_ANGLE};
use crate::simd::{LaneMatrix, SimdReal, array_fn};
use crate::{Real, Svd, Vector3, quat_rows};

/// Three lanes of a column (or row) of a batch of 3x3 matrices.
type Column = [SimdReal; 3];

/// An SVD `F = U diag(sigma) V^T` per lane, laid out as [`LaneMatrix`] (row-major).
#[derive(Clone, Copy, Debug)]
pub struct LaneSvd {
    /// Left singular vectors `U` of each lane.
    pub u: LaneMatrix<3>,
    /// Singular values of each lane, in its frame's column order.
    pub sigma: Column,
    /// Right singular vectors `V` of each lane.
    pub v: LaneMatrix<3>,
}

impl LaneSvd {
    /// [`Svd::rebuild`] per lane: `U diag(s) V^T`.
    #[inline(always)]
    pub fn rebuild(&self, s: &Column) -> LaneMatrix<3> {
        mul_transpose(&scale_columns(&self.u, s), &self.v)
    }

    /// Lane `l` as an [`Svd`].
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Svd<3> {
        Svd {
            u: crate::lane_matrix(&self.u, l),
            sigma: Vector3::from_fn(|i, _| self.sigma[i].as_array()[l]),
            v: crate::lane_matrix(&self.v, l),
        }
    }

    /// Replace lane `l` by `d` (the scalar answer for a lane the batch left to it).
    #[inline(always)]
    pub fn set_lane(&mut self, l: usize, d: &Svd<3>) {
        for a in 0..3 {
            for b in 0..3 {
                set(&mut self.u[a][b], l, d.u[(a, b)]);
                set(&mut self.v[a][b], l, d.v[(a, b)]);
            }
            set(&mut self.sigma[a], l, d.sigma[a]);
        }
    }
}

/// Lane `l` of `x` set to `value`.
#[inline(always)]
fn set(x: &mut SimdReal, l: usize, value: Real) {
    let mut a = x.to_array();
    a[l] = value;
    *x = SimdReal::new(a);
}

/// The bit mask (`1 << l`) of the lanes where `mask` is set.
#[inline(always)]
fn bits(mask: SimdReal) -> u32 {
    mask.to_bitmask()
}

/// A mask set on every lane.
#[inline(always)]
fn all_lanes() -> SimdReal {
    SimdReal::ZERO.simd_eq(SimdReal::ZERO)
}

/// `x . y`, summed as nalgebra sums a 3-vector's products: `(x0 y0 + x1 y1) + x2 y2`.
#[inline(always)]
fn dot(x: &Column, y: &Column) -> SimdReal {
    x[0] * y[0] + x[1] * y[1] + x[2] * y[2]
}

/// Column `i` of `m`.
#[inline(always)]
fn column(m: &LaneMatrix<3>, i: usize) -> Column {
    [m[0][i], m[1][i], m[2][i]]
}

/// `a b`.
#[inline(always)]
fn mul(a: &LaneMatrix<3>, b: &LaneMatrix<3>) -> LaneMatrix<3> {
    array_fn(|r| array_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c]))
}

/// `a b^T`.
#[inline(always)]
fn mul_transpose(a: &LaneMatrix<3>, b: &LaneMatrix<3>) -> LaneMatrix<3> {
    array_fn(|r| array_fn(|c| dot(&a[r], &b[c])))
}

/// `m diag(s)`.
#[inline(always)]
fn scale_columns(m: &LaneMatrix<3>, s: &Column) -> LaneMatrix<3> {
    array_fn(|r| array_fn(|c| m[r][c] * s[c]))
}

/// [`crate::svd_warm`] of 3D matrices on lanes, warm-started from each lane's kept frame `q`:
/// the Jacobi sweeps run on every lane until each lane has had a sweep without a rotation (a
/// lane that skips a pair keeps its columns, selected, so an infinite entry stays as it is),
/// then `U` and `sigma` as [`crate::svd_in_frame`] builds them. Returns the SVD and the lanes
/// left to [`crate::svd_warm`] (those whose warm start gives up: after [`MAX_SWEEPS`], or for
/// a non-finite, degenerate or inverted matrix); those lanes of the SVD hold no answer.
#[inline]
pub fn svd_warm_lanes(f: &LaneMatrix<3>, q: &[SimdReal; 4]) -> (LaneSvd, u32) {
    let mut v = quat_rows(q);
    let mut a = mul(f, &v);
    let mut scale = SimdReal::ZERO;
    for i in 0..3 {
        let c = column(&a, i);
        scale += dot(&c, &c);
    }
    let tol = SimdReal::splat(JACOBI_TOLERANCE) * scale;
    let (one, half, two) = (
        SimdReal::splat(1.0),
        SimdReal::splat(0.5),
        SimdReal::splat(2.0),
    );
    // Lanes still sweeping.
    let mut open = all_lanes();
    for _ in 0..MAX_SWEEPS {
        let mut rotated = SimdReal::ZERO;
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let (ai, aj) = (column(&a, i), column(&a, j));
            let alpha = dot(&ai, &ai);
            let beta = dot(&aj, &aj);
            let gamma = dot(&ai, &aj);
            let skip = gamma.abs().simd_le(tol) | gamma.is_nan();
            let turn = open & !skip;
            if turn.none() {
                continue;
            }
            rotated |= turn;
            // Both of `frame::jacobi3`'s rotations, the first-order one selected where it is
            // exact to `t^3`.
            let small = gamma / (beta - alpha);
            let first_order = small.abs().simd_lt(SimdReal::splat(SMALL_ANGLE));
            let (c_small, s_small) = (one - half * small * small, small);
            // Near the kept frame every turning lane is first order: the full rotation's three
            // divisions and two square roots are skipped, with the bits of its selects.
            let (c, s) = if (first_order | !turn).all() {
                (c_small, s_small)
            } else {
                let zeta = (beta - alpha) / (two * gamma);
                let signum = zeta.is_sign_negative().select(-one, one);
                let t = signum / (zeta.abs() + (one + zeta * zeta).sqrt());
                let c_full = one / (one + t * t).sqrt();
                (
                    first_order.select(c_small, c_full),
                    first_order.select(s_small, c_full * t),
                )
            };
            for m in [&mut a, &mut v] {
                for row in m.iter_mut() {
                    let (x, y) = (row[i], row[j]);
                    row[i] = turn.select(c * x - s * y, x);
                    row[j] = turn.select(s * x + c * y, y);
                }
            }
        }
        open &= rotated;
        if open.none() {
            break;
        }
    }
    let (d, bad) = from_columns(&a, v);
    (d, bits(open) | bad)
}

/// `frame::from_columns` in 3D on lanes: `U` and `sigma` of `A = F V` with orthogonal columns
/// (the longest normalised, the next orthogonalised against it, the shortest their cross
/// product), the columns sorted per lane by the same sorting network. Returns the lanes where
/// some `sigma_i` is not positive and finite.
#[inline(always)]
fn from_columns(a: &LaneMatrix<3>, v: LaneMatrix<3>) -> (LaneSvd, u32) {
    let columns: [Column; 3] = array_fn(|i| column(a, i));
    // Slots (i, j, k) of the sorting network: each lane's column, its squared length, and its
    // index in `a` (0, 1 or 2).
    let mut slot: [(Column, SimdReal, SimdReal); 3] = array_fn(|i| {
        (
            columns[i],
            dot(&columns[i], &columns[i]),
            SimdReal::splat(i as Real),
        )
    });
    for (x, y) in [(0, 1), (1, 2), (0, 1)] {
        let swap = slot[y].1.simd_gt(slot[x].1);
        let (sx, sy) = (slot[x], slot[y]);
        slot[x] = (
            sx.0.map_with(&sy.0, |p, q| swap.select(q, p)),
            swap.select(sy.1, sx.1),
            swap.select(sy.2, sx.2),
        );
        slot[y] = (
            sy.0.map_with(&sx.0, |p, q| swap.select(q, p)),
            swap.select(sx.1, sy.1),
            swap.select(sx.2, sy.2),
        );
    }
    let [(ci, li, i), (cj, _, j), _] = slot;
    let n = li.sqrt();
    let ui: Column = array_fn(|r| ci[r] / n);
    let d = dot(&ui, &cj);
    let aj: Column = array_fn(|r| cj[r] - ui[r] * d);
    let norm = dot(&aj, &aj).sqrt();
    let uj: Column = array_fn(|r| aj[r] / norm);
    // u_k = u_i x u_j where (i, j, k) is an even permutation of (0, 1, 2), minus that otherwise.
    let step = j - i;
    let even = step.simd_eq(SimdReal::splat(1.0)) | step.simd_eq(SimdReal::splat(-2.0));
    let sign = even.select(SimdReal::splat(1.0), SimdReal::splat(-1.0));
    let cross = [
        ui[1] * uj[2] - ui[2] * uj[1],
        ui[2] * uj[0] - ui[0] * uj[2],
        ui[0] * uj[1] - ui[1] * uj[0],
    ];
    let uk: Column = array_fn(|r| sign * cross[r]);
    let mut u = [[SimdReal::ZERO; 3]; 3];
    for p in 0..3 {
        let at = SimdReal::splat(p as Real);
        let (is_i, is_j) = (i.simd_eq(at), j.simd_eq(at));
        for r in 0..3 {
            u[r][p] = is_i.select(ui[r], is_j.select(uj[r], uk[r]));
        }
    }
    let sigma: Column = array_fn(|p| dot(&column(&u, p), &columns[p]));
    let mut ok = all_lanes();
    for s in sigma {
        ok &= s.simd_gt(SimdReal::ZERO) & s.is_finite();
    }
    (LaneSvd { u, sigma, v }, bits(!ok))
}

/// Element-wise combination of two columns.
trait MapWith {
    fn map_with(&self, other: &Self, f: impl Fn(SimdReal, SimdReal) -> SimdReal) -> Self;
}

impl MapWith for Column {
    #[inline(always)]
    fn map_with(&self, other: &Self, f: impl Fn(SimdReal, SimdReal) -> SimdReal) -> Self {
        array_fn(|r| f(self[r], other[r]))
    }
}

/// [`crate::frame_of`] of 3D rotations on lanes: Shepperd's quaternion of each lane's `v`,
/// its four branches computed (only the first where every lane takes it) and the lane's own
/// selected.
#[inline]
pub fn frame_of_lanes(v: &LaneMatrix<3>) -> [SimdReal; 4] {
    let r = |i: usize, j: usize| v[i][j];
    let (one, two, quarter) = (
        SimdReal::splat(1.0),
        SimdReal::splat(2.0),
        SimdReal::splat(0.25),
    );
    let t = r(0, 0) + r(1, 1) + r(2, 2);
    let s = (t + one).sqrt() * two;
    let by_w = [
        quarter * s,
        (r(2, 1) - r(1, 2)) / s,
        (r(0, 2) - r(2, 0)) / s,
        (r(1, 0) - r(0, 1)) / s,
    ];
    let w_first = t.simd_gt(SimdReal::ZERO);
    let normalised = |q: [SimdReal; 4]| {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        array_fn(|c| q[c] / n)
    };
    // A rotation by less than 120 degrees takes the first branch on every lane: the other
    // three (three square roots, nine divisions) are skipped, with the bits of the selects.
    if w_first.all() {
        return normalised(by_w);
    }
    let s = (one + r(0, 0) - r(1, 1) - r(2, 2)).sqrt() * two;
    let by_x = [
        (r(2, 1) - r(1, 2)) / s,
        quarter * s,
        (r(0, 1) + r(1, 0)) / s,
        (r(0, 2) + r(2, 0)) / s,
    ];
    let s = (one + r(1, 1) - r(0, 0) - r(2, 2)).sqrt() * two;
    let by_y = [
        (r(0, 2) - r(2, 0)) / s,
        (r(0, 1) + r(1, 0)) / s,
        quarter * s,
        (r(1, 2) + r(2, 1)) / s,
    ];
    let s = (one + r(2, 2) - r(0, 0) - r(1, 1)).sqrt() * two;
    let by_z = [
        (r(1, 0) - r(0, 1)) / s,
        (r(0, 2) + r(2, 0)) / s,
        (r(1, 2) + r(2, 1)) / s,
        quarter * s,
    ];
    let x_first = r(0, 0).simd_gt(r(1, 1)) & r(0, 0).simd_gt(r(2, 2));
    let y_first = r(1, 1).simd_gt(r(2, 2));
    let q: [SimdReal; 4] = array_fn(|c| {
        w_first.select(
            by_w[c],
            x_first.select(by_x[c], y_first.select(by_y[c], by_z[c])),
        )
    });
    normalised(q)
}

#[cfg(test)]
#[path = "frame_lanes_tests.rs"]
mod tests;
