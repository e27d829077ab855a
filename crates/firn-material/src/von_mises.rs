//! Von Mises (J2) plasticity with linear isotropic hardening, by radial return in principal
//! Hencky strain (Simo and Hughes 1998, "Computational Inelasticity", box 3.1, with the
//! logarithmic-strain principal-space formulation of Klar et al. 2016, sec. 6).

use crate::error::{MaterialError, positive};
use crate::hencky::Projected;
use crate::lame::Lame;
use crate::model::{Constitutive, Failure, admissible, finite};
use crate::plastic_lanes::{apply_lanes, field_lanes, kept_stresses, return_map, return_map_lanes};
use firn_math::{
    FRAME_IDENTITY, Lane, LaneMatrix, Matrix, Quat, Real, SIMD_WIDTH, Svd, SymTensor, det,
    lane_norm, lane_sum, svd,
};

/// Metal-like elastoplastic solid: Hencky elasticity, yield when
/// `|dev tau| > sqrt(2/3) (sigma_y + H alpha)`, `alpha` the equivalent plastic strain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VonMises {
    /// Lamé parameters (Pa).
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
    /// Initial yield stress `sigma_y` (Pa).
    pub yield_stress: Real,
    /// Linear isotropic hardening modulus `H` (Pa).
    pub hardening: Real,
}

/// Per-particle state: elastic deformation `F_E` and equivalent plastic strain `alpha`, and
/// the stress of `F_E` the return mapping keeps (as sand's, [`crate::SandState`]; a state
/// whose `fe` is set by hand gets it from [`VonMises::state`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VonMisesState<const D: usize> {
    /// Elastic part of the deformation gradient.
    pub fe: Matrix<D>,
    /// Equivalent plastic strain.
    pub alpha: Real,
    /// Right singular vectors of `fe` from the return mapping (the next one's warm start,
    /// `firn_math::frame`; a frame that does not fit `fe` is ignored).
    pub frame: Quat,
    /// The Kirchhoff stress of `fe` ([`VonMises::kirchhoff_of`]), kept by the return mapping.
    pub tau: SymTensor<D>,
}

impl VonMises {
    /// From E (Pa), nu, density (kg/m^3), yield stress (Pa) and hardening modulus (Pa, >= 0).
    pub fn new(
        e: Real,
        nu: Real,
        density: Real,
        yield_stress: Real,
        hardening: Real,
    ) -> Result<Self, MaterialError> {
        if !(hardening.is_finite() && hardening >= 0.0) {
            return Err(MaterialError::OutOfRange {
                name: "hardening_modulus",
                value: hardening as f64,
                expected: "a finite value >= 0",
            });
        }
        Ok(VonMises {
            lame: Lame::from_young(e, nu)?,
            density: positive("density", density)?,
            yield_stress: positive("yield_stress", yield_stress)?,
            hardening,
        })
    }

    /// The state of elastic part `fe` and plastic strain `alpha`, its stress computed from a
    /// full SVD.
    pub fn state<const D: usize>(&self, fe: Matrix<D>, alpha: Real) -> VonMisesState<D> {
        VonMisesState {
            fe,
            alpha,
            frame: FRAME_IDENTITY,
            tau: crate::hencky::full_stress(&self.lame, &fe),
        }
    }

    /// Radial return of principal stretches `sigma` at plastic strain `alpha` (Simo and Hughes
    /// 1998, box 3.1): projected stretches with their log strains, and the new `alpha`. Of a
    /// particle, or of a batch on lanes: the elastic and the plastic results are both evaluated
    /// (the returned stretches' exponentials only where some lane is plastic) and the one that
    /// applies is selected, so each lane gets the bits of a real.
    #[inline(always)]
    pub fn project<T: Lane, const D: usize>(
        &self,
        sigma: &[T; D],
        alpha: T,
    ) -> (Projected<T, D>, T) {
        let mut eps = *sigma;
        for e in &mut eps {
            *e = e.abs().max(T::splat(1e-6)).ln();
        }
        let mean = lane_sum(&eps) / T::splat(D as Real);
        let mut dev = eps;
        for d in &mut dev {
            *d = *d - mean;
        }
        let dev_norm = lane_norm(&dev);
        let root = (2.0 / 3.0 as Real).sqrt();
        let radius =
            T::splat(root) * (T::splat(self.yield_stress) + T::splat(self.hardening) * alpha);
        let f = T::splat(2.0 * self.lame.mu) * dev_norm - radius;
        let elastic = f.cmp_le(T::splat(0.0)) | dev_norm.cmp_eq(T::splat(0.0));
        let dgamma = f / T::splat(2.0 * self.lame.mu + 2.0 / 3.0 * self.hardening);
        let shrink = T::splat(1.0) - dgamma / dev_norm;
        // Where every lane is elastic the returned state's exponentials are skipped.
        let all_elastic = T::all(elastic);
        let mut p = Projected {
            sigma: *sigma,
            log: eps,
        };
        for i in 0..D {
            let returned = dev[i] * shrink + mean;
            let returned_sigma = if all_elastic {
                returned
            } else {
                returned.exp()
            };
            p.sigma[i] = T::select(elastic, sigma[i], returned_sigma);
            p.log[i] = T::select(elastic, eps[i], returned);
        }
        (
            p,
            T::select(elastic, alpha, alpha + T::splat(root) * dgamma),
        )
    }

    /// Hencky Kirchhoff stress `tau = U (2 mu ln S + lambda tr(ln S) I) U^T`.
    pub fn kirchhoff_of<const D: usize>(&self, fe: &Matrix<D>) -> Matrix<D> {
        self.kirchhoff_svd(&svd(fe))
    }

    /// [`VonMises::kirchhoff_of`] from an SVD of `F_E` (in any column order).
    #[inline(always)]
    pub fn kirchhoff_svd<const D: usize>(&self, d: &Svd<D>) -> Matrix<D> {
        crate::hencky::lame(self.lame.mu, self.lame.lambda, d)
    }
}

impl<const D: usize> Constitutive<D> for VonMises {
    type State = VonMisesState<D>;
    const NAME: &'static str = "von-mises";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> VonMisesState<D> {
        VonMisesState {
            fe: Matrix::<D>::identity(),
            alpha: 0.0,
            frame: FRAME_IDENTITY,
            tau: SymTensor::ZERO,
        }
    }

    /// The stress the return mapping kept ([`VonMisesState::tau`]).
    #[inline(always)]
    fn kirchhoff(&self, s: &VonMisesState<D>) -> Matrix<D> {
        s.tau.matrix()
    }

    /// Hencky energy of the elastic part, `psi = mu |ln S_E|^2 + lambda/2 (tr ln S_E)^2`
    /// (continued below the stretch `0.05` as the stress is, `hencky.rs`). The plastic part
    /// stores nothing: the radial return's work is dissipated. A thermodynamic hardening energy
    /// `H alpha^2 / 2` is not counted either: it gives no stress back to the motion.
    fn energy_density(&self, s: &VonMisesState<D>) -> Real {
        crate::energy::hencky_lame(self.lame.mu, self.lame.lambda, &s.fe) as Real
    }

    /// The kept stresses, on lanes.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[VonMisesState<D>; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        kept_stresses(s, n)
    }

    /// The trial, the SVD, the rebuild and the frame (on lanes in 3D), the radial return and
    /// the kept stress on lanes.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [VonMisesState<D>; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        let alpha = field_lanes(s, n, |s| s.alpha);
        let (lanes, alpha) = return_map_lanes(s, (grad_v, dt, n), &self.lame, |sigma| {
            self.project(sigma, alpha)
        });
        apply_lanes(s, lanes, alpha, |s, alpha| s.alpha = alpha);
    }

    #[inline(always)]
    fn advance(&self, s: &mut VonMisesState<D>, grad_v: &Matrix<D>, dt: Real) {
        let alpha = s.alpha;
        if let Some(alpha) = return_map(s, (grad_v, dt), &self.lame, |sigma| {
            self.project(sigma, alpha)
        }) {
            s.alpha = alpha;
        }
    }

    fn volume_ratio(&self, s: &VonMisesState<D>) -> Real {
        det(&s.fe)
    }

    /// Of the elastic `F_E`.
    fn strain(&self, s: &VonMisesState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.fe)
    }

    #[inline(always)]
    fn check(&self, s: &VonMisesState<D>) -> Result<(), Failure> {
        admissible(
            finite(&s.fe) && s.alpha.is_finite() && s.tau.is_finite(),
            det(&s.fe),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::{Matrix3, Vector3};
    use proptest::prelude::*;

    fn metal() -> VonMises {
        VonMises::new(5e7, 0.3, 7800.0, 2e5, 2e6).unwrap()
    }

    fn dev_norm(m: &VonMises, sigma: &Vector3) -> Real {
        let eps = sigma.map(|s| s.ln());
        2.0 * m.lame.mu * eps.add_scalar(-eps.sum() / 3.0).norm()
    }

    proptest! {
        #[test]
        fn returned_states_lie_on_or_inside_the_yield_surface(
            s0 in 0.8f32..1.2, s1 in 0.8f32..1.2, s2 in 0.8f32..1.2, alpha in 0.0f32..0.5,
        ) {
            let m = metal();
            let sigma = Vector3::new(s0, s1, s2);
            let (p, a) = m.project(&sigma.into(), alpha);
            // The log strains it returns are those of the returned stretches.
            for (s, log) in p.sigma.iter().zip(&p.log) {
                prop_assert!((s.ln() - log).abs() <= 4.0 * Real::EPSILON * (1.0 + log.abs()));
            }
            let p = Vector3::from(p.sigma);
            let radius = (2.0f32 / 3.0).sqrt() * (m.yield_stress + m.hardening * a);
            prop_assert!(dev_norm(&m, &p) <= radius * (1.0 + 1e-3));
            prop_assert!(a >= alpha);
            // Plastic flow is isochoric: the log-volume is kept.
            let tr0: Real = sigma.map(|s| s.ln()).sum();
            let tr1: Real = p.map(|s| s.ln()).sum();
            prop_assert!((tr0 - tr1).abs() < 1e-4);
            if dev_norm(&m, &sigma) <= (2.0f32 / 3.0).sqrt() * (m.yield_stress + m.hardening * alpha) {
                prop_assert_eq!(p, sigma);
            }
        }
    }

    #[test]
    fn uniaxial_pull_yields_and_hardening_raises_the_flow_stress() {
        let m = metal();
        let mut s = <VonMises as Constitutive<3>>::rest_state(&m);
        let grad = Matrix3::from_diagonal(&Vector3::new(1.0, -0.5, -0.5));
        let mut first_flow = None;
        for step in 0..200 {
            <VonMises as Constitutive<3>>::advance(&m, &mut s, &grad, 1e-4);
            if s.alpha > 0.0 && first_flow.is_none() {
                first_flow = Some((step, <VonMises as Constitutive<3>>::kirchhoff(&m, &s)));
            }
        }
        let (_, tau_yield) = first_flow.expect("a 2% pull must yield");
        let tau_end = <VonMises as Constitutive<3>>::kirchhoff(&m, &s);
        // Uniaxial deviatoric flow: tau_xx - tau_yy = sigma_y (+ H alpha) on the surface.
        let flow0 = tau_yield[(0, 0)] - tau_yield[(1, 1)];
        let flow1 = tau_end[(0, 0)] - tau_end[(1, 1)];
        assert!(
            (flow0 - m.yield_stress).abs() < 0.05 * m.yield_stress,
            "{flow0}"
        );
        let expect = m.yield_stress + m.hardening * s.alpha;
        assert!(
            (flow1 - expect).abs() < 0.02 * expect,
            "{flow1} vs {expect}"
        );
        assert!(flow1 > flow0);
    }
}
