//! One source for scalar and SIMD arithmetic (after rapier's `SimdReal`): [`SimdReal`] holds
//! [`SIMD_WIDTH`] reals, one per particle of a batch, and [`Lane`] is what a formula written
//! once for both needs. A formula generic over `Lane` gives, on each lane of a `SimdReal`, the
//! bits it gives on a `Real`: both run the same IEEE operations in the same order (Rust never
//! contracts `a * b + c` into a fused multiply-add behind the code's back).

use crate::Real;
use std::ops::{Add, Div, Mul, Neg, Sub};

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
    /// `f32::exp`'s, the platform's libm). Measured within 1.03 ulp on `[-40, 20]`, and
    /// [`Lane::ln`] within 1.18 ulp on `[1e-6, 1e3]` (`lane_exp_and_ln_are_within_5_4_ulp`),
    /// where libm's are within about 0.5.
    fn exp(self) -> Self;
    /// `ln self` (per lane), `wide`'s, as [`Lane::exp`].
    fn ln(self) -> Self;
}

impl Lane for Real {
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
}

impl Lane for SimdReal {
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

    /// The lane `exp` and `ln` against `f64`'s, within 5/4 ulp, over the ranges the models use them on
    /// (snow's hardening exponent up to 20, log stretches), and the same bits on a real and
    /// on each lane.
    #[test]
    fn lane_exp_and_ln_are_within_5_4_ulp() {
        let (mut worst_exp, mut worst_ln) = (0.0f64, 0.0f64);
        for k in 0..50_001 {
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
        // Measured 1.03 (exp) and 1.18 (ln).
        assert!(
            worst_exp <= 1.25 && worst_ln <= 1.25,
            "exp {worst_exp} ulp, ln {worst_ln} ulp"
        );
        assert_eq!(Lane::exp(Real::NEG_INFINITY), 0.0);
        assert!(Lane::ln(0.0) == Real::NEG_INFINITY && Lane::ln(-1.0).is_nan());
        assert!(Lane::exp(Real::NAN).is_nan() && Lane::ln(Real::NAN).is_nan());
    }
}
