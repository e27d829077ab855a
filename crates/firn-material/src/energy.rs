//! Stored energy densities: the potentials whose gradients are the models' Kirchhoff stresses,
//! evaluated in `f64` from the `f32` state ([`crate::Constitutive::energy_density`]).
//!
//! The state's entries are exact in `f64`, so the squares and differences that cancel near rest
//! (`|F|^2 - D`, `sigma - 1`, `J - 1`) lose nothing; singular values are recomputed in `f64`
//! (closed form in 2D, nalgebra's SVD in 3D) with firn's sign convention (`firn_math::svd`):
//! the smallest one carries the sign of `det F`.

use crate::hencky::SIGMA_MIN;
use firn_math::{Matrix, Real};

/// A `D`-vector of `f64`.
pub(crate) type Vec64<const D: usize> = nalgebra::SVector<f64, D>;

/// `f`'s entries in `f64` (exact).
#[inline]
fn to_f64<const D: usize>(f: &Matrix<D>) -> nalgebra::SMatrix<f64, D, D> {
    f.map(f64::from)
}

/// `det F` in `f64` of the `f32` matrix `f` (2D exact, 3D to a few `f64` epsilons).
///
/// # Panics
/// For `D` other than 2 and 3.
pub(crate) fn det64<const D: usize>(f: &Matrix<D>) -> f64 {
    firn_math::det(&to_f64(f))
}

/// Signed singular values of `f` in `f64`, descending in magnitude, the last negative exactly
/// when `det F < 0` (the convention of `firn_math::svd`, so that `F = R S` with `R` the proper
/// polar rotation and `S` of eigenvalues `sigma`). NaN for a non-finite `f`.
///
/// # Panics
/// For `D` other than 2 and 3.
pub(crate) fn signed_stretches<const D: usize>(f: &Matrix<D>) -> Vec64<D> {
    if !f.iter().all(|x| x.is_finite()) {
        return Vec64::<D>::repeat(f64::NAN);
    }
    let m = to_f64(f);
    let j = det64(f);
    match D {
        2 => {
            // F = R diag(s0, s1) W^T: |(f00 + f11, f10 - f01)| = |s0 + s1| and
            // |(f00 - f11, f10 + f01)| = |s0 - s1|; the smaller one from det F = s0 s1, free
            // of cancellation (and signed).
            let q = (m[(0, 0)] + m[(1, 1)]).hypot(m[(1, 0)] - m[(0, 1)]);
            let r = (m[(0, 0)] - m[(1, 1)]).hypot(m[(1, 0)] + m[(0, 1)]);
            let s0 = 0.5 * (q + r);
            let s1 = if s0 > 0.0 { j / s0 } else { 0.0 };
            Vec64::<D>::from_fn(|i, _| if i == 0 { s0 } else { s1 })
        }
        3 => {
            let m3 = nalgebra::Matrix3::<f64>::from_fn(|a, b| m[(a, b)]);
            let mut s: [f64; 3] = m3.singular_values_unordered().into();
            s.sort_by(|a, b| b.total_cmp(a));
            if j < 0.0 {
                s[2] = -s[2];
            }
            Vec64::<D>::from_fn(|i, _| s[i])
        }
        _ => panic!("firn supports only D = 2 and D = 3, got D = {D}"),
    }
}

/// Fixed-corotated energy `mu |F - R|^2 + lambda/2 (J - 1)^2 = mu sum (sigma_i - 1)^2 +
/// lambda/2 (J - 1)^2` (J/m^3) with `R` the polar rotation of `f`, whose Kirchhoff stress is
/// [`crate::FixedCorotated::kirchhoff_with`].
pub(crate) fn corotated<const D: usize>(mu: Real, lambda: Real, f: &Matrix<D>) -> f64 {
    let sigma = signed_stretches(f);
    let j = det64(f);
    f64::from(mu) * sigma.map(|s| (s - 1.0) * (s - 1.0)).sum()
        + 0.5 * f64::from(lambda) * (j - 1.0) * (j - 1.0)
}

/// An isotropic energy of the principal Hencky strains `eps_i = ln sigma_i` (J/m^3), with the
/// continuation of `crate::hencky::kirchhoff` below [`SIGMA_MIN`]: there the stretch is clamped
/// to `s_i = max(sigma_i, SIGMA_MIN)` and the energy goes on linearly with the slope
/// `dpsi/dsigma_i = t_i(ln s) / s_i` (`t = stress(ln s)`, the principal Kirchhoff stresses):
/// `psi = energy(ln s) + sum_i t_i / s_i (sigma_i - s_i)`.
///
/// Above `SIGMA_MIN` (every physical state: `J > 0` with no stretch below 1/20) the stress is
/// exactly this energy's gradient. Below it the stress is not the gradient of any potential when
/// the strains are coupled (`lambda != 0`): a clamped `s_i` no longer responds to the other
/// stretches, so the cross derivatives differ; the continuation matches the stress along each
/// clamped stretch only.
pub(crate) fn hencky<const D: usize>(
    f: &Matrix<D>,
    energy: impl Fn(&Vec64<D>) -> f64,
    stress: impl Fn(&Vec64<D>) -> Vec64<D>,
) -> f64 {
    let sigma = signed_stretches(f);
    let floor = f64::from(SIGMA_MIN);
    let s = sigma.map(|x| x.max(floor));
    let eps = s.map(f64::ln);
    let mut psi = energy(&eps);
    if s != sigma {
        let t = stress(&eps);
        for i in 0..D {
            psi += t[i] / s[i] * (sigma[i] - s[i]);
        }
    }
    psi
}

/// Hencky (St. Venant-Kirchhoff in log strain) energy `mu |ln S|^2 + lambda/2 (tr ln S)^2`
/// (J/m^3) of `f`, whose stress is `tau = U (2 mu ln S + lambda tr(ln S) I) U^T` (Klar et al.
/// 2016, eq. 26), continued below [`SIGMA_MIN`] as [`hencky`] says.
pub(crate) fn hencky_lame<const D: usize>(mu: Real, lambda: Real, f: &Matrix<D>) -> f64 {
    let (mu, lambda) = (f64::from(mu), f64::from(lambda));
    hencky(
        f,
        |e| mu * e.norm_squared() + 0.5 * lambda * e.sum() * e.sum(),
        |e| e * (2.0 * mu) + Vec64::<D>::repeat(lambda * e.sum()),
    )
}
