//! One source for scalar and SIMD arithmetic (after rapier's `SimdReal`): [`SimdReal`] holds
//! [`SIMD_WIDTH`] reals, one per particle of a batch, and [`Lane`] is what a formula written
//! once for both needs. A formula generic over `Lane` gives, on each lane of a `SimdReal`, the
//! bits it gives on a `Real`: both run the same IEEE operations in the same order (Rust never
//! contracts `a * b + c` into a fused multiply-add behind the code's back).

use crate::Real;
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Sub};

/// Particles per SIMD batch: eight `f32` lanes of an AVX2 register (firn targets x86-64-v3,
/// see `.cargo/config.toml`; `wide` falls back to two 4-lane halves or scalars elsewhere).
pub const SIMD_WIDTH: usize = 8;

/// [`SIMD_WIDTH`] reals, one per particle of a batch.
pub type SimdReal = wide::f32x8;

/// A real or a batch of reals: the operations the kernel formulas use.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Which lanes a comparison holds on: a `bool` for a real, a lane mask for a batch.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask>;
    /// The value `x` (on every lane).
    fn splat(x: Real) -> Self;
    /// Largest integer `<= self` (per lane).
    fn floor(self) -> Self;
    /// Square root (per lane).
    fn sqrt(self) -> Self;
    /// Magnitude (per lane).
    fn abs(self) -> Self;
    /// The larger of the two (per lane; a NaN gives way to the other, as `f32::max`).
    fn max(self, other: Self) -> Self;
    /// The smaller of the two (per lane; a NaN gives way to the other, as `f32::min`).
    fn min(self, other: Self) -> Self;
    /// `self` clamped to `[lo, hi]` (per lane; a NaN stays NaN, as `f32::clamp`).
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// `e^self` (per lane): `wide`'s range reduction and polynomial, which a [`Real`] runs on
    /// lane 0 of a splat, so a formula gives the same bits on a real as on each lane (not
    /// `f32::exp`'s, the platform's libm). Measured within 1.00 ulp on `[-40, 20]`, and
    /// [`Lane::ln`] within 1.07 ulp on `[1e-6, 1e3]`
    /// (`lane_exp_and_ln_are_within_5_4_ulp_and_sin_within_3_2`),
    /// where libm's are within about 0.5.
    fn exp(self) -> Self;
    /// `ln self` (per lane), `wide`'s, as [`Lane::exp`].
    fn ln(self) -> Self;
    /// `sin self` (radians, per lane), `wide`'s, as [`Lane::exp`]; measured within 1.38 ulp on
    /// `[0, pi/2]`.
    fn sin(self) -> Self;
    /// Where `self >= other` (false where either is NaN, as `>=`).
    fn cmp_ge(self, other: Self) -> Self::Mask;
    /// Where `self > other` (false where either is NaN).
    fn cmp_gt(self, other: Self) -> Self::Mask;
    /// Where `self <= other` (false where either is NaN).
    fn cmp_le(self, other: Self) -> Self::Mask;
    /// Where `self == other` (false where either is NaN).
    fn cmp_eq(self, other: Self) -> Self::Mask;
    /// `if_true` where `mask` holds, `if_false` elsewhere (per lane): a formula that branches
    /// on a real evaluates both sides on a batch and selects, with the same bits on each lane.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;
    /// Whether `mask` holds on every lane: a formula may skip the side of a [`Lane::select`]
    /// that no lane takes, with the same bits on each lane.
    fn all(mask: Self::Mask) -> bool;
}

/// `[f(0), f(1), ..., f(N - 1)]`, built in place and always inlined. `std::array::from_fn` and
/// `<[T; N]>::map` build through `try_from_fn_erased`, which the compiler leaves out of line
/// for arrays of [`SimdReal`] in places: a call and copies of every vector, in the hot loops
/// of the batched P2G, G2P and material updates (2.2% of a fixed-corotated step's samples in a
/// `perf` profile). The lanes code builds its arrays of vectors with this instead.
#[inline(always)]
pub fn array_fn<T: Copy, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    const { assert!(N > 0, "array_fn builds a non-empty array") };
    let mut out = [f(0); N];
    for (i, o) in out.iter_mut().enumerate().skip(1) {
        *o = f(i);
    }
    out
}

/// The sum `0 + v_0 + v_1 + ...` of a particle's or a batch's entries.
#[inline(always)]
pub fn lane_sum<T: Lane, const D: usize>(v: &[T; D]) -> T {
    let mut sum = T::splat(0.0);
    for x in v {
        sum = sum + *x;
    }
    sum
}

/// The Euclidean norm `sqrt(0 + v_0^2 + v_1^2 + ...)` of a particle's or a batch's entries.
#[inline(always)]
pub fn lane_norm<T: Lane, const D: usize>(v: &[T; D]) -> T {
    let mut sum = T::splat(0.0);
    for x in v {
        sum = sum + *x * *x;
    }
    sum.sqrt()
}

impl Lane for Real {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: Real) -> Self {
        x
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Real::floor(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Real::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Real::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        Real::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        Real::min(self, other)
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        Real::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        SimdReal::splat(self).exp().as_array()[0]
    }
    #[inline(always)]
    fn ln(self) -> Self {
        SimdReal::splat(self).ln().as_array()[0]
    }
    #[inline(always)]
    fn sin(self) -> Self {
        SimdReal::splat(self).sin().as_array()[0]
    }
    #[inline(always)]
    fn cmp_ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn cmp_gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn cmp_le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn cmp_eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn select(mask: bool, if_true: Self, if_false: Self) -> Self {
        if mask { if_true } else { if_false }
    }
    #[inline(always)]
    fn all(mask: bool) -> bool {
        mask
    }
}

impl Lane for SimdReal {
    type Mask = SimdReal;
    #[inline(always)]
    fn splat(x: Real) -> Self {
        SimdReal::splat(x)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        SimdReal::floor(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        SimdReal::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        SimdReal::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        SimdReal::max(self, other)
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        SimdReal::min(self, other)
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        SimdReal::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn exp(self) -> Self {
        SimdReal::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        SimdReal::ln(self)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        SimdReal::sin(self)
    }
    #[inline(always)]
    fn cmp_ge(self, other: Self) -> Self {
        self.simd_ge(other)
    }
    #[inline(always)]
    fn cmp_gt(self, other: Self) -> Self {
        self.simd_gt(other)
    }
    #[inline(always)]
    fn cmp_le(self, other: Self) -> Self {
        self.simd_le(other)
    }
    #[inline(always)]
    fn cmp_eq(self, other: Self) -> Self {
        self.simd_eq(other)
    }
    #[inline(always)]
    fn select(mask: Self, if_true: Self, if_false: Self) -> Self {
        mask.select(if_true, if_false)
    }
    #[inline(always)]
    fn all(mask: Self) -> bool {
        mask.all()
    }
}

/// A `D x D` matrix of batches, row-major: `m[a][b]` holds entry `(a, b)` of every lane.
pub type LaneMatrix<const D: usize> = [[SimdReal; D]; D];

/// Lane `l` of a batch of matrices.
#[inline(always)]
pub fn lane_matrix<const D: usize>(m: &LaneMatrix<D>, l: usize) -> crate::Matrix<D> {
    crate::Matrix::<D>::from_fn(|a, b| m[a][b].as_array()[l])
}

/// [`crate::det`] of each lane of a batch of matrices, in the same operations.
///
/// # Panics
/// For `D` other than 2 and 3.
#[inline(always)]
pub fn lane_det<const D: usize>(m: &LaneMatrix<D>) -> SimdReal {
    match D {
        2 => m[0][0] * m[1][1] - m[0][1] * m[1][0],
        3 => {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        }
        _ => panic!("firn supports only D = 2 and D = 3, got D = {D}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between `x` and the exact `want`.
    fn ulps(x: Real, want: f64) -> f64 {
        let w = want as Real;
        let ulp = (w.next_up() - w) as f64;
        (x as f64 - want).abs() / ulp
    }

    /// The lane `exp` and `ln` against `f64`'s within 5/4 ulp, and `sin` within 3/2, over the ranges the
    /// models use them on (snow's hardening exponent up to 20, log stretches, friction angles),
    /// and the same bits on a real and on each lane.
    #[test]
    fn array_fn_calls_its_function_once_per_index_in_order() {
        let mut calls = Vec::new();
        let squares: [usize; 4] = array_fn(|i| {
            calls.push(i);
            i * i
        });
        assert_eq!(squares, [0, 1, 4, 9]);
        assert_eq!(calls, [0, 1, 2, 3]);
        let one: [SimdReal; 1] = array_fn(|_| SimdReal::splat(2.0));
        assert_eq!(one[0].to_array(), [2.0; SIMD_WIDTH]);
    }

    /// Sand's return mapping leaves out the factor `e^0` of a zero volume correction.
    #[test]
    fn exp_of_zero_is_one() {
        assert_eq!(<Real as Lane>::exp(0.0).to_bits(), (1.0 as Real).to_bits());
        let lanes = SimdReal::ZERO.exp().to_array();
        assert!(lanes.iter().all(|x| x.to_bits() == (1.0 as Real).to_bits()));
    }

    #[test]
    fn lane_exp_and_ln_are_within_5_4_ulp_and_sin_within_3_2() {
        let (mut worst_exp, mut worst_ln, mut worst_sin) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..50_001 {
            let a = std::f32::consts::FRAC_PI_2 * k as Real / 50_000.0;
            worst_sin = worst_sin.max(ulps(Lane::sin(a), (a as f64).sin()));
            let x = -40.0 + 60.0 * k as Real / 50_000.0;
            let e = Lane::exp(x);
            worst_exp = worst_exp.max(ulps(e, (x as f64).exp()));
            let y = 1e-6 * (1e9 as Real).powf(k as Real / 50_000.0);
            worst_ln = worst_ln.max(ulps(Lane::ln(y), (y as f64).ln()));
            let lanes = SimdReal::new(std::array::from_fn(|l| x + l as Real * 1e-3));
            for (l, v) in Lane::exp(lanes).to_array().iter().enumerate() {
                assert_eq!(v.to_bits(), Lane::exp(x + l as Real * 1e-3).to_bits());
            }
        }
        // Measured 1.00 (exp), 1.07 (ln) and 1.38 (sin).
        assert!(
            worst_exp <= 1.25 && worst_ln <= 1.25 && worst_sin <= 1.5,
            "exp {worst_exp} ulp, ln {worst_ln} ulp, sin {worst_sin} ulp"
        );
        assert_eq!(Lane::exp(Real::NEG_INFINITY), 0.0);
        assert!(Lane::ln(0.0) == Real::NEG_INFINITY && Lane::ln(-1.0).is_nan());
        assert!(Lane::exp(Real::NAN).is_nan() && Lane::ln(Real::NAN).is_nan());
    }
}
