//! Rotation-variant singular value decomposition and polar decomposition of 2x2 and 3x3 matrices.
//!
//! Inversion-safe constitutive models (Irving, Teran, Fedkiw 2004; Stomakhin et al. 2012, 2013)
//! want `F = U diag(sigma) V^T` with `U` and `V` *proper* rotations (`det = +1`). A reflection in
//! `F` (`det F < 0`, an inverted element) then shows up as a sign on one singular value instead of
//! a reflection in `U` or `V`. The convention used throughout firn:
//!
//! * `sigma[0] >= sigma[1] >= ... >= |sigma[D - 1]|`, all entries but the last are `>= 0`;
//! * the last entry is negative exactly when `det F < 0` (up to rounding for nearly singular `F`).
//!
//! [`svd3`] follows McAdams, Selle, Tamstorf, Teran, Sifakis 2011, "Computing the Singular Value
//! Decomposition of 3x3 matrices with minimal branching and elementary floating point operations"
//! (UW-Madison TR1690), written in plain scalar `f32`:
//!
//! 1. symmetric eigenanalysis of `S = F^T F` by cyclic Jacobi sweeps with *approximate* Givens
//!    rotations, accumulated as a quaternion (paper sec. 2);
//! 2. `B = F V`, columns sorted by decreasing norm with sign flips that keep `V` a rotation
//!    (sec. 3);
//! 3. QR factorisation of `B` by Givens rotations, which yields `U` and `sigma` (sec. 4).
//!
//! The pure method with its fixed four sweeps reconstructs `F` only to about `1e-3 |F|` in `f32`
//! on hard inputs (clustered singular values need more sweeps), and squaring `F` in step 1 costs
//! half the significant digits of the small singular values, which limits the reconstruction to
//! about `sqrt(eps) |F|` when `sigma_1 / sigma_0` is around `sqrt(eps)`. The extensions here:
//!
//! * `S` is normalised by an exact power of two; three sweeps always run, then more until the
//!   off-diagonal is negligible (none or one more for 95% of inputs); entries below `1e-8` of
//!   the trace are dropped, which keeps converged entries out of the very slow subnormal range;
//! * after sorting, one exact one-sided Jacobi (Hestenes) rotation orthogonalises the two
//!   smallest columns of `B` directly, where their Gram entries are accurate;
//! * matrices whose largest entry lies outside `[2^-20, 2^20]` are scaled by an exact power of
//!   two first, so nothing under- or overflows.
//!
//! The result reconstructs `F` to a few `f32` epsilons times `|F|` (worst case seen in a survey
//! of millions of random, near-identity, strongly anisotropic and clustered matrices: below
//! `1e-6 |F|`), with `U`, `V` orthonormal to the same order.
//!
//! The code is plain scalar `f32` written for a short serial dependency chain (the Jacobi
//! rotations are inherently sequential): rotation updates are expanded into polynomials that
//! overlap with the one division per rotation, and data-dependent choices are made with bit
//! masks rather than branches where that helps.
//!
//! [`svd2`] and [`polar2`] are closed forms.

use crate::{Matrix, Matrix2, Matrix3, Real, Vector, Vector2, Vector3};

/// Result of a rotation-variant SVD: F = U * diag(sigma) * V^T with det U = det V = +1.
#[derive(Clone, Copy, Debug)]
pub struct Svd<const D: usize> {
    /// Left rotation `U` (orthonormal, `det U = +1`).
    pub u: Matrix<D>,
    /// Singular values, descending; only the last may be negative (exactly when `det F < 0`).
    pub sigma: Vector<D>,
    /// Right rotation `V` (orthonormal, `det V = +1`).
    pub v: Matrix<D>,
}

impl<const D: usize> Svd<D> {
    /// `U diag(s) V^T`: the matrix with these singular vectors and the singular values `s`
    /// (a return mapping's projected `F_E`).
    #[inline(always)]
    pub fn rebuild(&self, s: &Vector<D>) -> Matrix<D> {
        scale_columns(&self.u, s) * self.v.transpose()
    }

    /// `U diag(t) U^T`: the symmetric tensor with principal values `t` along the left singular
    /// vectors (an isotropic model's Kirchhoff stress or Hencky strain).
    #[inline(always)]
    pub fn left_tensor(&self, t: &Vector<D>) -> Matrix<D> {
        scale_columns(&self.u, t) * self.u.transpose()
    }
}

impl<const A: usize> Svd<A> {
    /// The same SVD typed for dimension `B` (`B == A`, for generic code that has matched `D`).
    #[inline(always)]
    pub(crate) fn as_dim<const B: usize>(&self) -> Svd<B> {
        debug_assert_eq!(A, B);
        Svd {
            u: Matrix::<B>::from_fn(|i, j| self.u[(i, j)]),
            sigma: Vector::<B>::from_fn(|i, _| self.sigma[i]),
            v: Matrix::<B>::from_fn(|i, j| self.v[(i, j)]),
        }
    }
}

/// `m diag(s)`, column `j` of `m` times `s_j`.
#[inline(always)]
fn scale_columns<const D: usize>(m: &Matrix<D>, s: &Vector<D>) -> Matrix<D> {
    Matrix::<D>::from_fn(|i, j| m[(i, j)] * s[j])
}

/// `(3 + 2 sqrt 2) = cot^2(pi / 8)`: approximate Givens half angles are trusted only while below
/// `pi / 8` (McAdams et al. 2011, sec. 2).
const GAMMA: Real = 3.0 + 2.0 * std::f32::consts::SQRT_2;
/// Jacobi sweeps that always run (the paper fixes four; three plus a convergence test is both
/// faster on average and more accurate).
const JACOBI_SWEEPS: usize = 3;
/// Upper bound on sweeps including the extra ones run until convergence.
const JACOBI_MAX_SWEEPS: usize = 10;
/// Off-diagonal entries of the normalised `S` (trace in `[1, 2)`) below this are set to zero.
const JACOBI_FLUSH: Real = 1e-8;
/// Jacobi stops once `sum offdiag^2 <= JACOBI_TOL2 * sum diag^2` of `V^T F^T F V`.
const JACOBI_TOL2: Real = 1e-13;
/// The one-sided refinement is skipped when the two smaller columns `b1`, `b2` of `B` already
/// satisfy `(b1 . b2)^2 <= REFINE_TOL2 * |b0|^2 |b1|^2`, i.e. the QR coefficient it would remove
/// is below `sqrt(REFINE_TOL2) |F|`.
const REFINE_TOL2: Real = 1e-13;
/// Largest entries in `[SCALE_MIN, SCALE_MAX]` are decomposed without rescaling.
const SCALE_MIN: Real = 1.0 / 1_048_576.0;
/// See [`SCALE_MIN`].
const SCALE_MAX: Real = 1_048_576.0;

type Col3 = [Real; 3];

#[inline(always)]
fn dot3(a: &Col3, b: &Col3) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn neg3(a: &Col3) -> Col3 {
    [-a[0], -a[1], -a[2]]
}

/// `(c a - s b, s a + c b)`: rotate the column pair `(a, b)` by angle `theta` (`c`, `s` its cosine
/// and sine), i.e. right-multiply `[a b]` by `[[c, s], [-s, c]]`.
#[inline(always)]
fn rotate_cols(a: &mut Col3, b: &mut Col3, c: Real, s: Real) {
    for i in 0..3 {
        let (x, y) = (a[i], b[i]);
        a[i] = c * x - s * y;
        b[i] = s * x + c * y;
    }
}

/// Largest absolute entry of a matrix (NaN entries are ignored, as `f32::max` does).
#[inline(always)]
fn max_abs<const D: usize>(f: &Matrix<D>) -> Real {
    f.iter().fold(0.0, |m: Real, x| m.max(x.abs()))
}

/// Runs `core` on `f` scaled by an exact power of two when its largest entry `m` is outside the
/// range where squares of squares stay normal `f32`, and scales the singular values back.
/// `F = 0` returns `U = V = I`, `sigma = 0`. Non-finite input goes to `core` unchanged.
#[inline(always)]
fn with_scaling<const D: usize>(f: &Matrix<D>, core: impl Fn(&Matrix<D>) -> Svd<D>) -> Svd<D> {
    let m = max_abs(f);
    if (SCALE_MIN..=SCALE_MAX).contains(&m) {
        return core(f);
    }
    if m == 0.0 {
        return Svd {
            u: Matrix::<D>::identity(),
            sigma: Vector::<D>::zeros(),
            v: Matrix::<D>::identity(),
        };
    }
    if !m.is_finite() {
        return core(f);
    }
    // m = 2^e * (1 + frac); f64 represents every f32 (subnormals included) as a normal number.
    let e = ((f64::from(m).to_bits() >> 52) & 0x7ff) as i32 - 1023;
    let down = 2f64.powi(-e);
    let up = 2f64.powi(e);
    let scaled = f.map(|x| (f64::from(x) * down) as Real);
    let mut out = core(&scaled);
    out.sigma = out.sigma.map(|x| (f64::from(x) * up) as Real);
    out
}

/// Symmetric 3x3 matrix `F^T F` being diagonalised (upper triangle).
struct Sym3 {
    s00: Real,
    s11: Real,
    s22: Real,
    s01: Real,
    s02: Real,
    s12: Real,
}

/// One Jacobi conjugation `S <- Q^T S Q` with the approximate Givens rotation `Q` of the pivot
/// `(p, q)` (McAdams et al. 2011, sec. 2): `Q` maps `e_p -> c e_p + s e_q`, i.e. it is a
/// right-handed rotation about the third axis `k` when `(p, q, k)` is cyclic.
///
/// `ch = 2 (s_pp - s_qq)` is passed in, and `next - 2 (s_pp' - s_pp)` is returned along with a
/// multiple of the quaternion half-angle pair `(cos theta/2, sin theta/2)` of `Q` (see
/// [`jacobi_sweep`]).
///
/// The approximate half angle is the direction of `(ch, sh) = (2 (s_pp - s_qq), s_pq)`, exact to
/// first order, so `s_pq` shrinks cubically. When that angle would exceed `pi / 8`
/// (`gamma sh^2 > ch^2`), the fixed rotation `theta = pi / 4` is used instead, which still
/// shrinks `|s_pq|` by a factor `<= 0.61`. A pair with `|s_pq| < JACOBI_FLUSH` is already
/// diagonal to working accuracy: its `s_pq` is set to zero and nothing else changes.
///
/// The paper rotates with `(cos, sin) = (ch^2 - sh^2, 2 ch sh) / (ch^2 + sh^2)`; here the updated
/// entries are expanded into polynomials over powers of `n2 = ch^2 + sh^2`, so that the single
/// division overlaps with the numerators and the serial dependency chain from one pivot to the
/// next is short. Requires `S` normalised to entries of order one.
#[inline(always)]
fn jacobi_conjugate(
    ch: Real,
    next: Real,
    spp: &mut Real,
    sqq: &mut Real,
    spq: &mut Real,
    spk: &mut Real,
    sqk: &mut Real,
) -> (Real, Real, Real) {
    let y = *spq;
    if y.abs() < JACOBI_FLUSH {
        // Also keeps converged entries from sliding into the (very slow) subnormal range.
        *spq = 0.0;
        return (1.0, 0.0, next);
    }
    let (pk, qk) = (*spk, *sqk);
    let ch2 = ch * ch;
    let y2 = y * y;
    // All ones for the fixed rotation (gamma sh^2 > ch^2), zero for the approximate one.
    let fixed = sign_mask(ch2 - GAMMA * y2);

    // Approximate rotation: cos = 1 - 2 y^2 / n2, sin = 2 ch y / n2, n2 = ch^2 + y^2 >= y^2 > 0.
    let inv = 1.0 / fma(ch, ch, y2);
    let s_num = 2.0 * ch * y;
    let y2x2 = y2 + y2;
    // 2 (s_pp' - s_pp) = -2 (s_qq' - s_qq) = 2 (2 cs y - s^2 x) = 4 ch y^2 (ch^2 - 2 y^2) / n2^2.
    let (d_a, d_b) = (4.0 * ch * y2 * inv, (ch2 - y2x2) * inv);
    let delta2_a = d_a * d_b;
    // s_pq' = (c^2 - s^2) y - cs x = y^3 (y^2 - 5 ch^2) / n2^2.
    let pq_a = (y * inv) * (y2 * (y2 - 5.0 * ch2) * inv);
    let pk_a = fma(s_num * qk - y2x2 * pk, inv, pk);
    let qk_a = fma(-(y2x2 * qk + s_num * pk), inv, qk);

    // Fixed rotation by pi / 4: cos = sin = 1 / sqrt 2.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let pq_f = -0.25 * ch;
    let delta2_f = 2.0 * y - 0.5 * ch;

    let delta2 = select_mask(fixed, delta2_f, delta2_a);
    // The serial chain continues through `next - delta2`, fused for the approximate rotation.
    let ch_next = select_mask(fixed, next - delta2_f, fma(-d_a, d_b, next));
    *spp += 0.5 * delta2;
    *sqq -= 0.5 * delta2;
    // Not on the critical path (this entry is next needed two pivots later).
    *spq = flush(select_mask(fixed, pq_f, pq_a));
    *spk = select_mask(fixed, h * (pk + qk), pk_a);
    *sqk = select_mask(fixed, h * (qk - pk), qk_a);
    // Quaternion of the rotation: (cos theta/2, sin theta/2) is parallel to (1 + cos, sin), whose
    // length is in [1.8, 2] for |theta| <= pi / 4; the product is normalised once at the end.
    (
        select_mask(fixed, 1.0 + h, 2.0 - y2x2 * inv),
        select_mask(fixed, h, s_num * inv),
        ch_next,
    )
}

/// `a * b + c`, fused where the target has FMA (firn builds for x86-64-v3); a plain multiply and
/// add otherwise (a software `fmaf` would be far slower).
#[inline(always)]
fn fma(a: Real, b: Real, c: Real) -> Real {
    if cfg!(target_feature = "fma") {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// All ones if the sign bit of `t` is set, else zero.
#[inline(always)]
fn sign_mask(t: Real) -> u32 {
    ((t.to_bits() as i32) >> 31) as u32
}

/// `if mask is all ones { a } else { b }` written with bit masks (the compiler may still choose
/// a branch).
#[inline(always)]
fn select_mask(mask: u32, a: Real, b: Real) -> Real {
    Real::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// Zero for `|v| < JACOBI_FLUSH`, else `v`.
#[inline(always)]
fn flush(v: Real) -> Real {
    Real::from_bits(v.to_bits() & !sign_mask(v.abs() - JACOBI_FLUSH))
}

/// `q <- q * (ch + sh e_k)` for the Hamilton product, `q = [w, x, y, z]`, so that the rotation
/// matrix of `q` is right-multiplied by the rotation about axis `K`.
#[inline(always)]
fn quat_mul_axis<const K: usize>(q: &mut [Real; 4], ch: Real, sh: Real) {
    let [w, x, y, z] = *q;
    *q = match K {
        0 => [
            ch * w - sh * x,
            ch * x + sh * w,
            ch * y + sh * z,
            ch * z - sh * y,
        ],
        1 => [
            ch * w - sh * y,
            ch * x - sh * z,
            ch * y + sh * w,
            ch * z + sh * x,
        ],
        _ => [
            ch * w - sh * z,
            ch * x + sh * y,
            ch * y - sh * x,
            ch * z + sh * w,
        ],
    };
}

/// One cyclic sweep over the pivots (0,1), (1,2), (2,0).
///
/// Each pivot needs `ch = 2 (s_pp - s_qq)`, where `s_pp` was just changed by the previous pivot;
/// computing it as `2 (s_pp - s_qq before that change) - 2 delta` keeps the serial dependency
/// chain from pivot to pivot short. `ch` of pivot (0,1) comes in, and that of the next sweep's
/// pivot (0,1) goes out.
#[inline(always)]
fn jacobi_sweep(s: &mut Sym3, q: &mut [Real; 4], ch: Real) -> Real {
    let next = 2.0 * (s.s11 - s.s22);
    let (qc, qs, ch) = jacobi_conjugate(
        ch, next, &mut s.s00, &mut s.s11, &mut s.s01, &mut s.s02, &mut s.s12,
    );
    quat_mul_axis::<2>(q, qc, qs);
    let next = 2.0 * (s.s22 - s.s00);
    let (qc, qs, ch) = jacobi_conjugate(
        ch, next, &mut s.s11, &mut s.s22, &mut s.s12, &mut s.s01, &mut s.s02,
    );
    quat_mul_axis::<0>(q, qc, qs);
    let next = 2.0 * (s.s00 - s.s11);
    let (qc, qs, ch) = jacobi_conjugate(
        ch, next, &mut s.s22, &mut s.s00, &mut s.s02, &mut s.s12, &mut s.s01,
    );
    quat_mul_axis::<1>(q, qc, qs);
    ch
}

/// Columns of the rotation matrix of the (not necessarily unit) quaternion `q`.
#[inline(always)]
fn quat_to_columns(q: &[Real; 4]) -> [Col3; 3] {
    let [w, x, y, z] = *q;
    let k = 2.0 / (w * w + x * x + y * y + z * z);
    let (xx, yy, zz) = (k * x * x, k * y * y, k * z * z);
    let (xy, xz, yz) = (k * x * y, k * x * z, k * y * z);
    let (wx, wy, wz) = (k * w * x, k * w * y, k * w * z);
    [
        [1.0 - yy - zz, xy + wz, xz - wy],
        [xy - wz, 1.0 - xx - zz, yz + wx],
        [xz + wy, yz - wx, 1.0 - xx - yy],
    ]
}

/// Givens rotation `(c, s, r)` with `c a + s b = r >= 0` and `c b - s a = 0`
/// (McAdams et al. 2011, sec. 4). For a negligible pair it returns the rotation by `pi`
/// or `0` that makes `r = |a| >= 0`.
#[inline(always)]
fn qr_givens(a: Real, b: Real) -> (Real, Real, Real) {
    let n2 = a * a + b * b;
    if n2 >= Real::MIN_POSITIVE {
        let inv = 1.0 / n2.sqrt();
        (a * inv, b * inv, n2 * inv)
    } else if a < 0.0 {
        (-1.0, 0.0, -a)
    } else {
        (1.0, 0.0, a)
    }
}

/// Swaps entries `i < j` of `sigma` together with the columns of `U` and `V`, negating the new
/// column `j` of both so that they stay rotations and `U diag(sigma) V^T` is unchanged.
#[inline(always)]
fn swap_singular(u: &mut [Col3; 3], v: &mut [Col3; 3], sigma: &mut Col3, i: usize, j: usize) {
    u.swap(i, j);
    v.swap(i, j);
    sigma.swap(i, j);
    u[j] = neg3(&u[j]);
    v[j] = neg3(&v[j]);
}

/// The 3x3 algorithm for a matrix whose largest entry is in `[SCALE_MIN, SCALE_MAX]`.
fn svd3_core(f: &Matrix3) -> Svd<3> {
    let fc: [Col3; 3] = [
        [f[(0, 0)], f[(1, 0)], f[(2, 0)]],
        [f[(0, 1)], f[(1, 1)], f[(2, 1)]],
        [f[(0, 2)], f[(1, 2)], f[(2, 2)]],
    ];

    // Step 1 (paper sec. 2): S = F^T F, diagonalised by Jacobi sweeps; V accumulated as q.
    let mut s = Sym3 {
        s00: dot3(&fc[0], &fc[0]),
        s11: dot3(&fc[1], &fc[1]),
        s22: dot3(&fc[2], &fc[2]),
        s01: dot3(&fc[0], &fc[1]),
        s02: dot3(&fc[0], &fc[2]),
        s12: dot3(&fc[1], &fc[2]),
    };
    // Normalise S by the power of two 2^-E with trace S = 2^E (1 + frac), exactly: the Jacobi
    // updates below assume entries of order one. trace S = |F|^2 is in [2^-40, 2^42] here (the
    // clamp only matters for non-finite input).
    let trace_exp = (((s.s00 + s.s11 + s.s22).to_bits() >> 23) & 0xff) as i32;
    let k = Real::from_bits(((254 - trace_exp).clamp(1, 254) as u32) << 23);
    s = Sym3 {
        s00: s.s00 * k,
        s11: s.s11 * k,
        s22: s.s22 * k,
        s01: s.s01 * k,
        s02: s.s02 * k,
        s12: s.s12 * k,
    };
    let mut q: [Real; 4] = [1.0, 0.0, 0.0, 0.0];
    let mut ch = 2.0 * (s.s00 - s.s11);
    for _ in 0..JACOBI_SWEEPS {
        ch = jacobi_sweep(&mut s, &mut q, ch);
    }
    // Extension: keep sweeping while the off-diagonal is not negligible (nearly repeated
    // eigenvalues coupled by a large off-diagonal can need one or two more sweeps).
    let mut sweeps = JACOBI_SWEEPS;
    while sweeps < JACOBI_MAX_SWEEPS
        && s.s01 * s.s01 + s.s02 * s.s02 + s.s12 * s.s12
            > JACOBI_TOL2 * (s.s00 * s.s00 + s.s11 * s.s11 + s.s22 * s.s22)
    {
        ch = jacobi_sweep(&mut s, &mut q, ch);
        sweeps += 1;
    }
    let v = quat_to_columns(&q);

    // Step 2 (paper sec. 3): B = F V, columns sorted by decreasing norm, keeping V a rotation.
    // The paper sorts by |b_i|^2; the diagonal of V^T S V holds the same numbers up to rounding
    // and is known earlier, so the permutation is worked out while V is still being formed. Any
    // misordering of nearly equal values by rounding is repaired after step 3.
    // Without branches (the order is data dependent): column i goes to position rank[i], ties
    // broken by index; an odd permutation negates the last column.
    let rank = [
        usize::from(s.s11 > s.s00) + usize::from(s.s22 > s.s00),
        usize::from(s.s00 >= s.s11) + usize::from(s.s22 > s.s11),
        usize::from(s.s00 >= s.s22) + usize::from(s.s11 >= s.s22),
    ];
    let odd = (usize::from(rank[0] > rank[1])
        + usize::from(rank[0] > rank[2])
        + usize::from(rank[1] > rank[2]))
        & 1;
    let mut vs = [[0.0; 3]; 3];
    for i in 0..3 {
        // rank[i] <= 2 always (also for NaN input, where it may not be a permutation).
        vs[rank[i].min(2)] = v[i];
    }
    let mut v = vs;
    let sign = 1.0 - 2.0 * odd as Real;
    v[2] = [sign * v[2][0], sign * v[2][1], sign * v[2][2]];
    let fv = |x: &Col3| -> Col3 {
        [
            fc[0][0] * x[0] + fc[1][0] * x[1] + fc[2][0] * x[2],
            fc[0][1] * x[0] + fc[1][1] * x[1] + fc[2][1] * x[2],
            fc[0][2] * x[0] + fc[1][2] * x[1] + fc[2][2] * x[2],
        ]
    };
    let mut b = [fv(&v[0]), fv(&v[1]), fv(&v[2])];

    // Extension: one one-sided Jacobi (Hestenes) rotation of the two smallest columns. Their
    // coupling in F^T F is swamped by rounding of the largest eigenvalue, but b1 . b2 is accurate.
    // With d = |b1|^2 - |b2|^2 and h = sqrt(d^2 + 4 gamma^2), (cos, sin) is along
    // (d + h, -2 gamma), or equivalently (up to the sign of both columns) along
    // (-2 gamma, h - d), whichever avoids cancellation; the length is sqrt(2 h (h + |d|)).
    // This makes b1 the larger column.
    let rs = [dot3(&b[0], &b[0]), dot3(&b[1], &b[1]), dot3(&b[2], &b[2])];
    let gamma = dot3(&b[1], &b[2]);
    // Skipping it leaves R_12 ~ gamma / |b1| in step 3, which is dropped.
    if gamma * gamma > REFINE_TOL2 * rs[0] * rs[1] {
        let d = rs[1] - rs[2];
        let h = (d * d + 4.0 * gamma * gamma).sqrt();
        let inv = 1.0 / (2.0 * h * (h + d.abs())).sqrt();
        let (c, sn) = if d >= 0.0 {
            ((d + h) * inv, -2.0 * gamma * inv)
        } else {
            (-2.0 * gamma * inv, (h - d) * inv)
        };
        let [_, b1, b2] = &mut b;
        rotate_cols(b1, b2, c, sn);
        let [_, v1, v2] = &mut v;
        rotate_cols(v1, v2, c, sn);
    }

    // Step 3 (paper sec. 4): QR of B by Givens rotations on rows (0,1), (0,2), (1,2);
    // U = G1^T G2^T G3^T and sigma = diag(R). The first two diagonal entries come out >= 0, the
    // last carries the sign of det B = det F. The first two rotations both come from column 0,
    // so their square roots and divisions run side by side.
    let [b0, mut b1, mut b2] = b;
    let n1 = b0[0] * b0[0] + b0[1] * b0[1];
    let n0 = n1 + b0[2] * b0[2];
    let (c1, s1, r1) = qr_givens(b0[0], b0[1]);
    let (c2, s2, r0) = if n0 >= Real::MIN_POSITIVE {
        let inv = 1.0 / n0.sqrt();
        (r1 * inv, b0[2] * inv, n0 * inv)
    } else {
        (1.0, 0.0, r1)
    };
    for col in [&mut b1, &mut b2] {
        // G1 on rows (0, 1), then G2 on rows (0, 2).
        let (x0, x1, x2) = (col[0], col[1], col[2]);
        let y0 = c1 * x0 + s1 * x1;
        col[1] = c1 * x1 - s1 * x0;
        col[0] = c2 * y0 + s2 * x2;
        col[2] = c2 * x2 - s2 * y0;
    }
    let (c3, s3, r11) = qr_givens(b1[1], b1[2]);
    let r22 = c3 * b2[2] - s3 * b2[1];
    // U = G1^T G2^T G3^T, column by column.
    let u0 = [c2 * c1, c2 * s1, s2];
    let u1a = [-s1, c1, 0.0];
    let u2a = [-s2 * c1, -s2 * s1, c2];
    let mut u = [
        u0,
        [
            c3 * u1a[0] + s3 * u2a[0],
            c3 * u1a[1] + s3 * u2a[1],
            c3 * u1a[2] + s3 * u2a[2],
        ],
        [
            c3 * u2a[0] - s3 * u1a[0],
            c3 * u2a[1] - s3 * u1a[1],
            c3 * u2a[2] - s3 * u1a[2],
        ],
    ];
    let mut sigma: Col3 = [r0, r11, r22];

    // Rounding can leave nearly equal singular values out of order; fix it exactly.
    if sigma[0] < sigma[1] {
        swap_singular(&mut u, &mut v, &mut sigma, 0, 1);
    }
    if sigma[1] < sigma[2].abs() {
        swap_singular(&mut u, &mut v, &mut sigma, 1, 2);
        if sigma[1] < 0.0 {
            // Move the sign back to the last entry: negate sigma 1, 2 and columns 1, 2 of U.
            sigma[1] = -sigma[1];
            sigma[2] = -sigma[2];
            u[1] = neg3(&u[1]);
            u[2] = neg3(&u[2]);
        }
        if sigma[0] < sigma[1] {
            swap_singular(&mut u, &mut v, &mut sigma, 0, 1);
        }
    }

    Svd {
        u: Matrix3::from_fn(|i, j| u[j][i]),
        sigma: Vector3::new(sigma[0], sigma[1], sigma[2]),
        v: Matrix3::from_fn(|i, j| v[j][i]),
    }
}

/// Rotation-variant SVD of a 3x3 matrix (McAdams et al. 2011 with accuracy extensions).
///
/// `U`, `V` are rotations, `sigma[0] >= sigma[1] >= |sigma[2]|`, and `sigma[2] < 0` exactly when
/// `det F < 0`. Reconstruction error is a few `f32` epsilons times `|F|`, also for singular,
/// inverted and strongly anisotropic `F`. Non-finite input gives non-finite output.
pub fn svd3(f: &Matrix3) -> Svd<3> {
    with_scaling(f, svd3_core)
}

/// `(cos, sin)` of the rotation `R` of `F = R S` for a 2x2 matrix, from `(f00 + f11, f10 - f01)`.
#[inline(always)]
fn polar2_cs(f: &Matrix2) -> (Real, Real) {
    let x = f[(0, 0)] + f[(1, 1)];
    let y = f[(1, 0)] - f[(0, 1)];
    let n2 = x * x + y * y;
    if n2.is_normal() {
        let inv = 1.0 / n2.sqrt();
        (x * inv, y * inv)
    } else if x == 0.0 && y == 0.0 {
        (1.0, 0.0)
    } else {
        // Tiny or huge (x, y): normalise by the larger magnitude first.
        let m = x.abs().max(y.abs());
        let (x, y) = (x / m, y / m);
        let inv = 1.0 / (x * x + y * y).sqrt();
        (x * inv, y * inv)
    }
}

/// The 2x2 algorithm for a matrix whose largest entry is in `[SCALE_MIN, SCALE_MAX]`:
/// `F = R S` (closed-form polar), `S = W diag(sigma) W^T` (closed-form symmetric eigen),
/// so `U = R W`, `V = W`.
fn svd2_core(f: &Matrix2) -> Svd<2> {
    let (c, s) = polar2_cs(f);
    // S = R^T F, symmetric up to rounding; trace S = |(f00 + f11, f10 - f01)| >= 0.
    let s00 = c * f[(0, 0)] + s * f[(1, 0)];
    let s11 = c * f[(1, 1)] - s * f[(0, 1)];
    let s01 = 0.5 * ((c * f[(0, 1)] + s * f[(1, 1)]) + (c * f[(1, 0)] - s * f[(0, 0)]));
    let mean = (0.5 * (s00 + s11)).max(0.0);
    let half = 0.5 * (s00 - s11);
    let h = (half * half + s01 * s01).sqrt();
    // mean >= 0 makes sigma0 >= |sigma1| hold exactly in floating point.
    let sigma = Vector2::new(mean + h, mean - h);
    // Eigenvector of the larger eigenvalue, by the stable half-angle formula.
    let (x, y) = if half >= 0.0 {
        (half + h, s01)
    } else {
        (s01, h - half)
    };
    let n2 = x * x + y * y;
    let (cw, sw) = if n2 >= Real::MIN_POSITIVE {
        let inv = 1.0 / n2.sqrt();
        (x * inv, y * inv)
    } else {
        (1.0, 0.0)
    };
    let w = Matrix2::new(cw, -sw, sw, cw);
    let r = Matrix2::new(c, -s, s, c);
    Svd {
        u: r * w,
        sigma,
        v: w,
    }
}

/// Rotation-variant SVD of a 2x2 matrix in closed form (polar decomposition, then the symmetric
/// 2x2 eigenproblem). Same conventions as [`svd3`]: `sigma[0] >= |sigma[1]|`, `sigma[1] < 0`
/// exactly when `det F < 0`.
pub fn svd2(f: &Matrix2) -> Svd<2> {
    with_scaling(f, svd2_core)
}

/// Rotation-variant SVD for `D = 2` or `D = 3` (dispatches to [`svd2`] / [`svd3`]).
///
/// # Panics
///
/// Panics for any other dimension `D`.
pub fn svd<const D: usize>(f: &Matrix<D>) -> Svd<D> {
    match D {
        2 => svd2(&Matrix2::from_fn(|i, j| f[(i, j)])).as_dim(),
        3 => svd3(&Matrix3::from_fn(|i, j| f[(i, j)])).as_dim(),
        _ => panic!("firn_math::svd supports only D = 2 or D = 3, got D = {D}"),
    }
}

/// Rotation `R` of the polar decomposition `F = R S` of a 3x3 matrix, `R = U V^T` from [`svd3`].
///
/// `R` is a proper rotation even for inverted `F` (then `S` has one negative eigenvalue);
/// `S = R^T F` is symmetric, and positive semi-definite when `det F >= 0`.
pub fn polar3(f: &Matrix3) -> Matrix3 {
    let d = svd3(f);
    d.u * d.v.transpose()
}

/// Rotation `R` of the polar decomposition `F = R S` of a 2x2 matrix, in closed form.
///
/// `R` is the rotation with `(cos, sin)` along `(f00 + f11, f10 - f01)`, which makes `R^T F`
/// symmetric (positive semi-definite when `det F >= 0`); the identity if both are zero.
pub fn polar2(f: &Matrix2) -> Matrix2 {
    let (c, s) = polar2_cs(f);
    Matrix2::new(c, -s, s, c)
}

/// Polar rotation for `D = 2` or `D = 3` (dispatches to [`polar2`] / [`polar3`]).
///
/// # Panics
///
/// Panics for any other dimension `D`.
pub fn polar<const D: usize>(f: &Matrix<D>) -> Matrix<D> {
    match D {
        2 => {
            let r = polar2(&Matrix2::from_fn(|i, j| f[(i, j)]));
            Matrix::<D>::from_fn(|i, j| r[(i, j)])
        }
        3 => {
            let r = polar3(&Matrix3::from_fn(|i, j| f[(i, j)]));
            Matrix::<D>::from_fn(|i, j| r[(i, j)])
        }
        _ => panic!("firn_math::polar supports only D = 2 or D = 3, got D = {D}"),
    }
}

#[cfg(test)]
#[path = "svd_tests.rs"]
mod tests;
