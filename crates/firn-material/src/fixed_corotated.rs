//! Fixed-corotated elasticity (Stomakhin et al. 2012, eq. 2; Jiang et al. 2016, eq. 49).

use crate::error::{MaterialError, positive};
use crate::lame::Lame;
use crate::model::{Constitutive, Failure, admissible, advance_f, finite};
use firn_math::{
    Lane, LaneMatrix, Matrix, Matrix2, Matrix3, QUAT_IDENTITY, Quat, Real, SIMD_WIDTH, SimdReal,
    Svd, Vector, array_fn, det, lane_matrix, polar, polar3_warm, polar3_warm_lanes, quat_rows,
    quat_to_matrix,
};

/// Fixed-corotated solid: `psi = mu |F - R|^2 + lambda/2 (J - 1)^2`, with `R` the rotation of
/// the polar decomposition. Well defined for inverted `F` (Stomakhin 2012), so its stress stays
/// finite under extreme compression where neo-Hookean's diverges; an inverted particle is
/// still reported as [`Failure::Inverted`] by the divergence guard (`check`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedCorotated {
    /// Lamé parameters (Pa).
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
}

impl FixedCorotated {
    /// From Young's modulus (Pa), Poisson's ratio and density (kg/m^3).
    pub fn new(e: Real, nu: Real, density: Real) -> Result<Self, MaterialError> {
        Ok(FixedCorotated {
            lame: Lame::from_young(e, nu)?,
            density: positive("density", density)?,
        })
    }

    /// Kirchhoff stress for given Lamé parameters: `tau = 2 mu (F - R) F^T + lambda (J - 1) J I`.
    /// Shared with plastic models that harden `mu` and `lambda`.
    #[inline(always)]
    pub fn kirchhoff_with<const D: usize>(mu: Real, lambda: Real, f: &Matrix<D>) -> Matrix<D> {
        let r = polar(f);
        let j = det(f);
        let mut tau = ((f - r) * f.transpose()) * (2.0 * mu);
        let diag = lambda * (j - 1.0) * j;
        for a in 0..D {
            tau[(a, a)] += diag;
        }
        tau
    }

    /// The same stress from an SVD `F = U diag(sigma) V^T`:
    /// `tau = U diag(2 mu (sigma_i - 1) sigma_i + lambda (J - 1) J) U^T`, `J = prod sigma_i`
    /// (`R = U V^T`, so `(F - R) F^T = U diag((sigma_i - 1) sigma_i) U^T`). The plastic models
    /// that keep `F_E`'s principal frame evaluate it without a new decomposition.
    #[inline(always)]
    pub fn kirchhoff_principal<const D: usize>(mu: Real, lambda: Real, d: &Svd<D>) -> Matrix<D> {
        let sigma: [Real; D] = d.sigma.into();
        d.left_tensor(&Vector::<D>::from(Self::principal_stress(
            mu, lambda, &sigma,
        )))
    }

    /// The principal Kirchhoff stresses of [`FixedCorotated::kirchhoff_principal`] at singular
    /// values `sigma` (of a particle, or of a batch on lanes):
    /// `2 mu (sigma_i - 1) sigma_i + lambda (J - 1) J`.
    #[inline(always)]
    pub fn principal_stress<T: Lane, const D: usize>(mu: T, lambda: T, sigma: &[T; D]) -> [T; D] {
        let one = T::splat(1.0);
        let mut j = one;
        for s in sigma {
            j = j * *s;
        }
        let diag = lambda * (j - one) * j;
        let two_mu = T::splat(2.0) * mu;
        let mut t = *sigma;
        for t in &mut t {
            *t = two_mu * (*t - one) * *t + diag;
        }
        t
    }
}

/// Per-particle state of a 3D fixed-corotated particle: `F` and its polar rotation as a unit
/// quaternion, kept so the next step's polar decomposition starts from it (Müller et al. 2016).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corotated3 {
    /// Deformation gradient.
    pub f: Matrix3,
    /// Polar rotation of `f` (unit quaternion `w, x, y, z`).
    pub q: Quat,
}

impl Constitutive<2> for FixedCorotated {
    /// 2D: `F` only; the 2x2 polar rotation has a closed form.
    type State = Matrix2;
    const NAME: &'static str = "fixed-corotated";

    #[inline(always)]
    fn density(&self) -> Real {
        self.density
    }

    #[inline(always)]
    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> Matrix2 {
        Matrix2::identity()
    }

    #[inline(always)]
    fn kirchhoff(&self, f: &Matrix2) -> Matrix2 {
        Self::kirchhoff_with(self.lame.mu, self.lame.lambda, f)
    }

    /// `psi = mu |F - R|^2 + lambda/2 (J - 1)^2 = mu sum (sigma_i - 1)^2 + lambda/2 (J - 1)^2`
    /// with `R` the polar rotation of `F` (the one [`FixedCorotated::kirchhoff_with`] takes);
    /// plane strain: the out-of-plane stretch is 1 and adds nothing.
    fn energy_density(&self, f: &Matrix2) -> Real {
        crate::energy::corotated(self.lame.mu, self.lame.lambda, f) as Real
    }

    #[inline(always)]
    fn advance(&self, f: &mut Matrix2, grad_v: &Matrix2, dt: Real) {
        *f = advance_f(f, grad_v, dt);
    }

    #[inline(always)]
    fn volume_ratio(&self, f: &Matrix2) -> Real {
        det(f)
    }

    fn strain(&self, f: &Matrix2) -> Matrix2 {
        crate::hencky_strain(f)
    }

    #[inline(always)]
    fn check(&self, f: &Matrix2) -> Result<(), Failure> {
        admissible(finite(f), det(f))
    }
}

impl Constitutive<3> for FixedCorotated {
    /// 3D: `F` and the warm start of its polar rotation.
    type State = Corotated3;
    const NAME: &'static str = "fixed-corotated";

    #[inline(always)]
    fn density(&self) -> Real {
        self.density
    }

    #[inline(always)]
    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> Corotated3 {
        Corotated3 {
            f: Matrix3::identity(),
            q: QUAT_IDENTITY,
        }
    }

    #[inline(always)]
    fn kirchhoff(&self, s: &Corotated3) -> Matrix3 {
        // tau = 2 mu (F - R) F^T + lambda (J - 1) J I, with R kept current by `advance`.
        let r = quat_to_matrix(&s.q);
        let j = det(&s.f);
        let mut tau = ((s.f - r) * s.f.transpose()) * (2.0 * self.lame.mu);
        let diag = self.lame.lambda * (j - 1.0) * j;
        for a in 0..3 {
            tau[(a, a)] += diag;
        }
        tau
    }

    /// The same stress on lanes, in the same operations (`R` from the quaternion, `J` by
    /// cofactors along the first row, `(F - R) F^T` summed in column order).
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[Corotated3; SIMD_WIDTH], n: usize) -> LaneMatrix<3> {
        let at = |l: usize| &s[l.min(n - 1)];
        let f: LaneMatrix<3> =
            array_fn(|a| array_fn(|b| SimdReal::new(array_fn(|l| at(l).f[(a, b)]))));
        let q = array_fn(|c| SimdReal::new(array_fn(|l| at(l).q[c])));
        let r = quat_rows(&q);
        let j = f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1])
            - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
            + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
        let two_mu = SimdReal::splat(2.0 * self.lame.mu);
        let one = SimdReal::splat(1.0);
        let diag = SimdReal::splat(self.lame.lambda) * (j - one) * j;
        array_fn(|a| {
            array_fn(|b| {
                let d = |k: usize| f[a][k] - r[a][k];
                let t = (d(0) * f[b][0] + d(1) * f[b][1] + d(2) * f[b][2]) * two_mu;
                if a == b { t + diag } else { t }
            })
        })
    }

    /// `psi = mu |F - R|^2 + lambda/2 (J - 1)^2` with `R` the state's stored rotation `q`,
    /// the one the stress uses (the polar rotation of `F` to the warm start's tolerance,
    /// `1e-6` rad), so that `tau = 2 mu (F - R) F^T + lambda (J - 1) J I` is exactly its
    /// gradient at fixed `q`; at the polar `R` the dependence of `R` on `F` adds nothing to
    /// first order (`R` minimises `|F - R|`).
    fn energy_density(&self, s: &Corotated3) -> Real {
        let r = quat_to_matrix(&s.q);
        let shear: f64 =
            s.f.iter()
                .zip(r.iter())
                .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
                .sum();
        let j = crate::energy::det64(&s.f);
        (f64::from(self.lame.mu) * shear + 0.5 * f64::from(self.lame.lambda) * (j - 1.0).powi(2))
            as Real
    }

    #[inline(always)]
    fn advance(&self, s: &mut Corotated3, grad_v: &Matrix3, dt: Real) {
        s.f = advance_f(&s.f, grad_v, dt);
        polar3_warm(&s.f, &mut s.q);
    }

    /// `F` updated per lane, then the warm-started polar rotation on lanes
    /// ([`polar3_warm_lanes`]); the lanes it leaves to the scalar path take [`polar3_warm`]
    /// from their own start, so every lane gets the bits of [`Constitutive::advance`].
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [Corotated3; SIMD_WIDTH],
        grad_v: &LaneMatrix<3>,
        dt: Real,
        n: usize,
    ) {
        for (l, s) in s.iter_mut().enumerate().take(n) {
            s.f = advance_f(&s.f, &lane_matrix(grad_v, l), dt);
        }
        let f: LaneMatrix<3> =
            array_fn(|a| array_fn(|b| SimdReal::new(array_fn(|l| s[l].f[(a, b)]))));
        let mut q: [SimdReal; 4] = array_fn(|c| SimdReal::new(array_fn(|l| s[l].q[c])));
        let scalar = polar3_warm_lanes(&f, &mut q);
        let q = array_fn::<_, 4>(|c| q[c].to_array());
        for (l, s) in s.iter_mut().enumerate().take(n) {
            if scalar & (1 << l) == 0 {
                // Word by word: a quaternion built aside and copied in is a store-forwarding
                // stall (plastic_lanes.rs, return_map_lanes).
                for (w, q) in s.q.iter_mut().zip(&q) {
                    *w = q[l];
                }
            } else {
                polar3_warm(&s.f, &mut s.q);
            }
        }
    }

    #[inline(always)]
    fn volume_ratio(&self, s: &Corotated3) -> Real {
        det(&s.f)
    }

    fn strain(&self, s: &Corotated3) -> Matrix3 {
        crate::hencky_strain(&s.f)
    }

    #[inline(always)]
    fn check(&self, s: &Corotated3) -> Result<(), Failure> {
        admissible(finite(&s.f), det(&s.f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::{Matrix2, Matrix3, Vector3};

    fn rot3(angle: Real) -> Matrix3 {
        let (s, c) = angle.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn zero_stress_at_rest_and_under_rotation() {
        let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
        let rest = <FixedCorotated as Constitutive<3>>::rest_state(&m);
        let tau = <FixedCorotated as Constitutive<3>>::kirchhoff(&m, &rest);
        assert!(tau.norm() < 1e-3, "{tau}");
        let mut s = rest;
        let w = firn_math::Matrix3::new(0.0, -0.7, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0);
        // Spin by 0.7 rad in 700 small steps: F stays a rotation, the stress stays zero.
        for _ in 0..700 {
            <FixedCorotated as Constitutive<3>>::advance(&m, &mut s, &w, 1e-3);
        }
        let r = s.f.svd(true, true);
        let ortho = r.u.unwrap() * r.v_t.unwrap();
        let tau = FixedCorotated::kirchhoff_with(m.lame.mu, m.lame.lambda, &ortho);
        assert!(tau.norm() < 1e-2, "{tau}");
        let tau =
            <FixedCorotated as Constitutive<3>>::kirchhoff(&m, &Corotated3 { f: ortho, q: s.q });
        assert!(tau.norm() < 2e-2, "{tau}");
        let _ = rot3(0.0);
        let tau = <FixedCorotated as Constitutive<2>>::kirchhoff(&m, &Matrix2::identity());
        assert!(tau.norm() < 1e-3, "{tau}");
    }

    #[test]
    fn inverted_state_stays_finite_and_pushes_back() {
        let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
        let f = Matrix3::from_diagonal(&Vector3::new(-0.2, 1.0, 1.0));
        let mut q = QUAT_IDENTITY;
        polar3_warm(&f, &mut q);
        let s = Corotated3 { f, q };
        let tau = <FixedCorotated as Constitutive<3>>::kirchhoff(&m, &s);
        assert!(tau.iter().all(|x| x.is_finite()));
        // Finite, but turned inside out: the guard reports it.
        assert_eq!(
            <FixedCorotated as Constitutive<3>>::check(&m, &s),
            Err(Failure::Inverted { j: -0.2 })
        );
        // Same stress as the SVD-based polar rotation.
        let reference = FixedCorotated::kirchhoff_with(m.lame.mu, m.lame.lambda, &f);
        assert!(
            (tau - reference).norm() < 1e-2 * reference.norm(),
            "{tau} vs {reference}"
        );
        // Compressed through zero along x: the first Piola stress P = tau F^-T resists, P_xx < 0
        // (tau_xx itself is positive because F_xx < 0 flips the sign of P F^T).
        let p = tau * f.try_inverse().unwrap().transpose();
        assert!(p[(0, 0)] < 0.0, "{p}");
    }

    /// The batch update against `advance` lane by lane, bit for bit, on a partial batch: the
    /// gradients turn and stretch each particle by a different amount, up to one that needs
    /// several iterations, and one state is broken (NaN), which the scalar path handles.
    #[test]
    fn the_batch_advance_gives_each_lane_the_bits_of_advance() {
        let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
        for n in [1, 5, 8] {
            let mut start = [<FixedCorotated as Constitutive<3>>::rest_state(&m); SIMD_WIDTH];
            let mut grads = [Matrix3::zeros(); SIMD_WIDTH];
            for (l, (s, g)) in start.iter_mut().zip(grads.iter_mut()).enumerate() {
                let t = l as Real;
                s.f =
                    rot3(0.2 * t) * Matrix3::new(1.1, 0.02, 0.0, 0.0, 0.95, 0.01, 0.03, 0.0, 1.02);
                polar3_warm(&s.f.clone(), &mut s.q);
                *g = Matrix3::new(0.0, -30.0 * t, 1.0, 30.0 * t, 2.0, 0.0, -1.0, 0.5, -1.0);
            }
            start[2].f[(0, 1)] = Real::NAN;
            let lanes: LaneMatrix<3> = std::array::from_fn(|a| {
                std::array::from_fn(|b| SimdReal::new(std::array::from_fn(|l| grads[l][(a, b)])))
            });
            let mut batch = start;
            m.advance_lanes(&mut batch, &lanes, 1e-3, n);
            for l in 0..n {
                let mut one = start[l];
                m.advance(&mut one, &grads[l], 1e-3);
                let bits = |s: &Corotated3| (s.f.map(Real::to_bits), s.q.map(Real::to_bits));
                assert_eq!(bits(&batch[l]), bits(&one), "lane {l} of {n}");
            }
            assert_ne!(batch[0].q, start[0].q, "the rotation moved");
        }
    }

    /// The batch stress against `kirchhoff` lane by lane, bit for bit, on a partial batch.
    #[test]
    fn the_batch_stress_gives_each_lane_the_bits_of_kirchhoff() {
        let m = FixedCorotated::new(1e4, 0.3, 1000.0).unwrap();
        let mut s = [<FixedCorotated as Constitutive<3>>::rest_state(&m); SIMD_WIDTH];
        for (l, s) in s.iter_mut().enumerate() {
            let t = l as Real;
            s.f = rot3(0.3 * t) * Matrix3::new(1.2, 0.1 * t, 0.0, 0.05, 0.9, 0.02, 0.0, -0.1, 1.05);
            polar3_warm(&s.f.clone(), &mut s.q);
        }
        for n in [3, 8] {
            let lanes: LaneMatrix<3> = m.kirchhoff_lanes(&s, n);
            for (l, s) in s.iter().enumerate().take(n) {
                let want = <FixedCorotated as Constitutive<3>>::kirchhoff(&m, s).map(Real::to_bits);
                let got = lane_matrix(&lanes, l).map(Real::to_bits);
                assert_eq!(got, want, "lane {l} of {n}");
            }
        }
    }
}
