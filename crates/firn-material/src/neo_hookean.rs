//! Compressible neo-Hookean elasticity (Bonet and Wood 2008, eq. 6.28; Jiang et al. 2016, eq. 48).

use crate::error::{MaterialError, positive};
use crate::lame::Lame;
use crate::model::{Constitutive, Failure, admissible, advance_f, finite};
use firn_math::{Matrix, Real, det};

/// Neo-Hookean solid: `psi = mu/2 (tr(F^T F) - d) - mu ln J + lambda/2 (ln J)^2`.
///
/// Inversion policy: the energy is undefined at `J <= 0`, so such a state is reported as
/// [`Failure::Inverted`] by the divergence guard (the run stops with a clear message) rather than
/// clamped, as for every model. Its stress grows without bound as `J -> 0`;
/// [`crate::FixedCorotated`]'s stays finite under extreme compression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeoHookean {
    /// Lamé parameters (Pa).
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
}

impl NeoHookean {
    /// From Young's modulus (Pa), Poisson's ratio and density (kg/m^3).
    pub fn new(e: Real, nu: Real, density: Real) -> Result<Self, MaterialError> {
        Ok(NeoHookean {
            lame: Lame::from_young(e, nu)?,
            density: positive("density", density)?,
        })
    }
}

impl<const D: usize> Constitutive<D> for NeoHookean {
    type State = Matrix<D>;
    const NAME: &'static str = "neo-hookean";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> Matrix<D> {
        Matrix::<D>::identity()
    }

    #[inline(always)]
    fn kirchhoff(&self, f: &Matrix<D>) -> Matrix<D> {
        // tau = mu (F F^T - I) + lambda ln(J) I
        let j = det(f);
        let mut tau = (f * f.transpose()) * self.lame.mu;
        let diag = self.lame.lambda * j.ln() - self.lame.mu;
        for a in 0..D {
            tau[(a, a)] += diag;
        }
        tau
    }

    /// `psi = mu/2 (|F|^2 - D) - mu ln J + lambda/2 (ln J)^2` (the type's formula; in 2D the
    /// plane-strain restriction of the 3D energy, whose out-of-plane stretch 1 adds nothing),
    /// `+inf` for `J <= 0`, where it is undefined and `check` reports the inversion.
    fn energy_density(&self, f: &Matrix<D>) -> Real {
        let j = crate::energy::det64(f);
        if j.is_nan() {
            return Real::NAN;
        }
        if j <= 0.0 {
            return Real::INFINITY;
        }
        let (mu, lambda) = (f64::from(self.lame.mu), f64::from(self.lame.lambda));
        let norm2: f64 = f.iter().map(|&x| f64::from(x).powi(2)).sum();
        let ln_j = j.ln();
        (0.5 * mu * (norm2 - D as f64) - mu * ln_j + 0.5 * lambda * ln_j * ln_j) as Real
    }

    #[inline(always)]
    fn advance(&self, f: &mut Matrix<D>, grad_v: &Matrix<D>, dt: Real) {
        *f = advance_f(f, grad_v, dt);
    }

    fn volume_ratio(&self, f: &Matrix<D>) -> Real {
        det(f)
    }

    fn strain(&self, f: &Matrix<D>) -> Matrix<D> {
        crate::hencky_strain(f)
    }

    #[inline(always)]
    fn check(&self, f: &Matrix<D>) -> Result<(), Failure> {
        admissible(finite(f), det(f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Matrix3;

    #[test]
    fn zero_stress_at_rest() {
        let m = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
        let tau = <NeoHookean as Constitutive<3>>::kirchhoff(&m, &Matrix3::identity());
        assert!(tau.norm() < 1e-3, "{tau}");
    }

    #[test]
    fn uniaxial_stretch_gives_tension_along_the_axis() {
        let m = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
        let f = Matrix3::from_diagonal(&firn_math::Vector3::new(1.1, 1.0, 1.0));
        let tau = <NeoHookean as Constitutive<3>>::kirchhoff(&m, &f);
        assert!(tau[(0, 0)] > 0.0 && tau[(0, 0)] > tau[(1, 1)]);
        // Small strain limit: tau_xx ~ (lambda + 2 mu) eps.
        let eps = 1e-3;
        let f = Matrix3::from_diagonal(&firn_math::Vector3::new(1.0 + eps, 1.0, 1.0));
        let tau = <NeoHookean as Constitutive<3>>::kirchhoff(&m, &f);
        let expect = m.lame.p_modulus() * eps;
        assert!(
            (tau[(0, 0)] - expect).abs() < 0.01 * expect,
            "{} vs {expect}",
            tau[(0, 0)]
        );
    }

    #[test]
    fn inversion_is_reported() {
        let m = NeoHookean::new(1e4, 0.3, 1000.0).unwrap();
        let f = Matrix3::from_diagonal(&firn_math::Vector3::new(-0.5, 1.0, 1.0));
        assert!(matches!(
            <NeoHookean as Constitutive<3>>::check(&m, &f),
            Err(Failure::Inverted { .. })
        ));
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(NeoHookean::new(-1.0, 0.3, 1000.0).is_err());
        assert!(NeoHookean::new(1.0, 0.5, 1000.0).is_err());
        assert!(NeoHookean::new(1.0, 0.3, -5.0).is_err());
    }
}
