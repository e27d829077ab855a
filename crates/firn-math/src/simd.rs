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
