//! Numbers for firn: the scalar type, small fixed-size vectors and matrices, the B-spline
//! interpolation kernels that couple particles to the grid, and fast SVD / polar decomposition
//! for the constitutive models.
//!
//! Everything is generic over the spatial dimension `D` (2 or 3) so one code path serves plane
//! strain validation runs and production 3D scenes.

pub mod frame;
pub mod frame_lanes;
pub mod kernel;
pub mod num;
pub mod rotation;
pub mod simd;
pub mod svd;
pub mod sym;

pub use frame::{FRAME_IDENTITY, frame_matrix, frame_of, svd_in_frame, svd_kept, svd_warm};
pub use frame_lanes::{LaneSvd, frame_of_lanes, svd_warm_lanes};
pub use kernel::{Cubic, Kernel, KernelKind, LaneWeights, Quadratic, Weights};
pub use num::{Approx, Num};
pub use rotation::{
    QUAT_IDENTITY, Quat, polar3_warm, polar3_warm_lanes, quat_rows, quat_to_matrix,
};
pub use simd::{
    Lane, LaneMatrix, SIMD_WIDTH, SimdReal, array_fn, lane_det, lane_matrix, lane_norm, lane_sum,
};
pub use svd::{Svd, polar, polar2, polar3, svd, svd2, svd3};
pub use sym::{SYM_WORDS, SymTensor, sym_left_tensor, sym_matrix, sym_word};

/// The floating point type of all simulation state (single precision, as in production MPM).
pub type Real = f32;
/// A column vector of dimension `D`.
pub type Vector<const D: usize> = nalgebra::SVector<Real, D>;
/// A `D x D` matrix.
pub type Matrix<const D: usize> = nalgebra::SMatrix<Real, D, D>;
/// A 2-vector.
pub type Vector2 = Vector<2>;
/// A 3-vector.
pub type Vector3 = Vector<3>;
/// A 2x2 matrix.
pub type Matrix2 = Matrix<2>;
/// A 3x3 matrix.
pub type Matrix3 = Matrix<3>;

/// Determinant of a small matrix (`f32` or `f64`), written out for D = 2 and 3 (the only
/// dimensions firn runs).
///
/// # Panics
/// For any other `D`.
#[inline(always)]
pub fn det<T, const D: usize>(m: &nalgebra::SMatrix<T, D, D>) -> T
where
    T: nalgebra::Scalar + Copy + std::ops::Mul<Output = T> + std::ops::Sub<Output = T>,
    T: std::ops::Add<Output = T>,
{
    match D {
        2 => m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        3 => {
            m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
                - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
                + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
        }
        _ => panic!("firn supports only D = 2 and D = 3, got D = {D}"),
    }
}
