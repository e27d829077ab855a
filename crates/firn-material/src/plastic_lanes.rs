//! The plastic models' shared steps for a batch of [`SIMD_WIDTH`] particles, one per lane
//! (`Constitutive::advance_lanes` and `kirchhoff_lanes` of snow, sand and von Mises): the
//! elastic trial, the warm-started SVD, the rebuild and the new frame of
//! [`crate::model::project_trial`], and the stress `U diag(t) U^T` in the kept frame, on lanes
//! in 3D ([`firn_math::svd_warm_lanes`], [`firn_math::svd_in_frame_lanes`]). What a model
//! adds, the projection of the singular values and the principal stresses, runs per lane in
//! the model's own scalar code, so a model is still written once; each lane gets the bits the
//! scalar `advance` and `kirchhoff` give it. In 2D every step runs per lane (the closed-form
//! 2x2 SVD is already cheap).

use crate::model::project_trial;
use firn_math::{
    LaneMatrix, LaneSvd, Matrix, Matrix3, QUAT_IDENTITY, Quat, Real, SIMD_WIDTH, SimdReal, Vector,
    frame_of_lanes, lane_matrix, lanes_of, quat_lanes, svd_in_frame_lanes, svd_kept, svd_warm,
    svd_warm_lanes,
};

/// The lanes `0..n` of a batch, as a bit mask.
#[inline(always)]
pub(crate) fn first(n: usize) -> u32 {
    (1u32 << n) - 1
}

/// [`crate::model::advance_f`] on lanes: `F + (grad_v F) dt`, in its operations.
#[inline(always)]
pub(crate) fn advance_f_lanes<const D: usize>(
    f: &[Matrix<D>; SIMD_WIDTH],
    grad_v: &LaneMatrix<D>,
    dt: Real,
) -> LaneMatrix<D> {
    let f: LaneMatrix<D> = std::array::from_fn(|a| {
        std::array::from_fn(|b| SimdReal::new(std::array::from_fn(|l| f[l][(a, b)])))
    });
    let dt = SimdReal::splat(dt);
    std::array::from_fn(|r| {
        std::array::from_fn(|c| {
            let mut gf = grad_v[r][0] * f[0][c];
            for k in 1..D {
                gf += grad_v[r][k] * f[k][c];
            }
            f[r][c] + gf * dt
        })
    })
}

/// [`project_trial`] for the lanes of `lanes` (a bit mask): `fe[l]` and `frame[l]` become the
/// projected trial `l` and its new frame, and lane `l` of the result is what `project(l, sigma)`
/// kept of the step. Lanes outside the mask are left as they are (their result is `R`'s
/// default).
#[inline(always)]
pub(crate) fn project_trials<const D: usize, R: Copy + Default>(
    trial: &LaneMatrix<D>,
    lanes: u32,
    fe: &mut [Matrix<D>; SIMD_WIDTH],
    frame: &mut [Quat; SIMD_WIDTH],
    mut project: impl FnMut(usize, &Vector<D>) -> (Vector<D>, R),
) -> [R; SIMD_WIDTH] {
    let mut kept = [R::default(); SIMD_WIDTH];
    let chosen = |l: usize| lanes & (1 << l) != 0;
    if D != 3 {
        for l in (0..SIMD_WIDTH).filter(|&l| chosen(l)) {
            let t = lane_matrix(trial, l);
            kept[l] = project_trial(&t, &mut fe[l], &mut frame[l], |s| project(l, s));
        }
        return kept;
    }
    // Lanes outside the mask decompose the identity in the identity frame (no rotation, no
    // fallback).
    let trials: [Matrix3; SIMD_WIDTH] = std::array::from_fn(|l| {
        if chosen(l) {
            Matrix3::from_fn(|a, b| trial[a][b].as_array()[l])
        } else {
            Matrix3::identity()
        }
    });
    let frames: [Quat; SIMD_WIDTH] =
        std::array::from_fn(|l| if chosen(l) { frame[l] } else { QUAT_IDENTITY });
    let (mut d, scalar) = svd_warm_lanes(&lanes_of(&trials), &quat_lanes(&frames));
    for l in (0..SIMD_WIDTH).filter(|&l| chosen(l) && scalar & (1 << l) != 0) {
        d.set_lane(l, &svd_warm(&trials[l], &frames[l]));
    }
    let sigma = d.sigma.map(|s| s.to_array());
    let mut projected = [[1.0; SIMD_WIDTH]; 3];
    for l in (0..SIMD_WIDTH).filter(|&l| chosen(l)) {
        let (s, k) = project(l, &Vector::<D>::from_fn(|i, _| sigma[i][l]));
        for (i, p) in projected.iter_mut().enumerate() {
            p[l] = s[i];
        }
        kept[l] = k;
    }
    let rebuilt = d.rebuild(&projected.map(SimdReal::new));
    let q = frame_of_lanes(&d.v).map(|c| c.to_array());
    for l in (0..SIMD_WIDTH).filter(|&l| chosen(l)) {
        fe[l] = Matrix::<D>::from_fn(|a, b| rebuilt[a][b].as_array()[l]);
        frame[l] = std::array::from_fn(|c| q[c][l]);
    }
    kept
}

/// The stress `U diag(t) U^T` of lanes `0..n`, from the SVD of `fe[l]` in its kept frame
/// ([`svd_kept`]) and `t = principal(l, sigma)`; the other lanes are zero.
#[inline(always)]
pub(crate) fn principal_stresses<const D: usize>(
    fe: &[Matrix<D>; SIMD_WIDTH],
    frame: &[Quat; SIMD_WIDTH],
    n: usize,
    mut principal: impl FnMut(usize, &Vector<D>) -> Vector<D>,
) -> LaneMatrix<D> {
    if D != 3 {
        let mut tau = [[[0.0; SIMD_WIDTH]; D]; D];
        for l in 0..n {
            let d = svd_kept(&fe[l], &frame[l]);
            let t = d.left_tensor(&principal(l, &d.sigma));
            for (a, row) in tau.iter_mut().enumerate() {
                for (b, e) in row.iter_mut().enumerate() {
                    e[l] = t[(a, b)];
                }
            }
        }
        return tau.map(|row| row.map(SimdReal::new));
    }
    let fes: [Matrix3; SIMD_WIDTH] = std::array::from_fn(|l| {
        if l < n {
            Matrix3::from_fn(|a, b| fe[l][(a, b)])
        } else {
            Matrix3::identity()
        }
    });
    let frames: [Quat; SIMD_WIDTH] =
        std::array::from_fn(|l| if l < n { frame[l] } else { QUAT_IDENTITY });
    let (mut d, scalar): (LaneSvd, u32) = svd_in_frame_lanes(&lanes_of(&fes), &quat_lanes(&frames));
    for l in (0..n).filter(|l| scalar & (1 << l) != 0) {
        d.set_lane(l, &svd_kept(&fes[l], &frames[l]));
    }
    let sigma = d.sigma.map(|s| s.to_array());
    let mut t = [[0.0; SIMD_WIDTH]; 3];
    for l in 0..n {
        let p = principal(l, &Vector::<D>::from_fn(|i, _| sigma[i][l]));
        for (i, e) in t.iter_mut().enumerate() {
            e[l] = p[i];
        }
    }
    let tau = d.left_tensor(&t.map(SimdReal::new));
    std::array::from_fn(|a| std::array::from_fn(|b| tau[a][b]))
}

/// The lanes of `0..n` whose trial can be projected, as a bit mask; each inverted (or NaN)
/// trial is kept unprojected in `fe`, as [`crate::model::inverted_trial`] has the scalar
/// models do.
#[inline(always)]
pub(crate) fn keep_inverted<const D: usize>(
    trial: &LaneMatrix<D>,
    n: usize,
    fe: &mut [Matrix<D>; SIMD_WIDTH],
) -> u32 {
    let j = firn_math::lane_det(trial).to_array();
    let mut lanes = 0;
    for (l, j) in j.iter().enumerate().take(n) {
        if j.is_nan() || *j <= 0.0 {
            fe[l] = lane_matrix(trial, l);
        } else {
            lanes |= 1 << l;
        }
    }
    lanes
}

#[cfg(test)]
#[path = "plastic_lanes_tests.rs"]
mod tests;
