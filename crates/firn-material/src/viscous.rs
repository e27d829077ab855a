//! Weakly compressible Newtonian fluid: the Tait pressure of [`Fluid`] plus the viscous stress
//! `sigma_v = mu (grad v + grad v^T - 2/D div(v) I)` (shear viscosity only, no bulk viscosity).

use crate::error::{MaterialError, positive};
use crate::fluid::Fluid;
use crate::model::{Constitutive, Failure, admissible, finite};
use firn_math::{Matrix, Real, det};

/// Viscous weakly compressible fluid (honey, syrup, mud).
///
/// The viscous stress is explicit: `advance` evaluates it from the velocity gradient it is
/// given and stores it, and the next step's P2G applies it. Explicit diffusion is stable for
/// `dt <= rho dx^2 / (2 D mu)`; the model adds the speed `2 D mu / (rho dx)` to its sound speed
/// so that the stepper's `dt = cfl dx / (c + |v|)` (cfl <= 1) respects that limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViscousFluid {
    /// Pressure law and density.
    pub fluid: Fluid,
    /// Dynamic (shear) viscosity `mu` (Pa s).
    pub viscosity: Real,
    /// Grid spacing (m), for the viscous time step limit.
    pub dx: Real,
}

/// Per-particle state: volume ratio `J` and the viscous Kirchhoff stress `J sigma_v` (Pa) of the
/// last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViscousState<const D: usize> {
    /// Volume ratio `J`.
    pub j: Real,
    /// Viscous Kirchhoff stress `J sigma_v` (Pa).
    pub tau_v: Matrix<D>,
}

impl ViscousFluid {
    /// From the pressure law of `fluid`, the viscosity `mu` (Pa s, > 0) and the grid spacing
    /// `dx` (m).
    pub fn new(fluid: Fluid, viscosity: Real, dx: Real) -> Result<Self, MaterialError> {
        Ok(ViscousFluid {
            fluid,
            viscosity: positive("viscosity", viscosity)?,
            dx: positive("dx", dx)?,
        })
    }

    /// Kinematic viscosity `nu = mu / rho` (m^2/s).
    pub fn kinematic_viscosity(&self) -> Real {
        self.viscosity / self.fluid.density
    }
}

impl<const D: usize> Constitutive<D> for ViscousFluid {
    type State = ViscousState<D>;
    const NAME: &'static str = "fluid";

    fn density(&self) -> Real {
        self.fluid.density
    }

    fn wave_speed(&self) -> Real {
        // Sound speed plus the diffusion speed: cfl dx / (2 D nu / dx) = cfl dx^2 / (2 D nu).
        let sound = <Fluid as Constitutive<D>>::wave_speed(&self.fluid);
        sound + 2.0 * D as Real * self.kinematic_viscosity() / self.dx
    }

    fn rest_state(&self) -> ViscousState<D> {
        ViscousState {
            j: 1.0,
            tau_v: Matrix::<D>::zeros(),
        }
    }

    #[inline(always)]
    fn kirchhoff(&self, s: &ViscousState<D>) -> Matrix<D> {
        Matrix::<D>::identity() * (-s.j * self.fluid.pressure(s.j)) + s.tau_v
    }

    /// The pressure law's energy only, `psi(J) = -integral_1^J p(j) dj` ([`Fluid::energy`]):
    /// the viscous stress `tau_v` is dissipated, not stored, so `psi` is the potential of
    /// `tau - tau_v` and does not depend on `tau_v`.
    fn energy_density(&self, s: &ViscousState<D>) -> Real {
        self.fluid.energy(s.j) as Real
    }

    #[inline(always)]
    fn advance(&self, s: &mut ViscousState<D>, grad_v: &Matrix<D>, dt: Real) {
        let step = Matrix::<D>::identity() + grad_v * dt;
        s.j *= det(&step);
        // Newtonian deviatoric stress 2 mu dev(sym grad v), as a Kirchhoff stress (times J).
        let div = grad_v.trace();
        let strain_rate2 =
            grad_v + grad_v.transpose() - Matrix::<D>::identity() * (2.0 * div / D as Real);
        s.tau_v = strain_rate2 * (self.viscosity * s.j);
    }

    fn volume_ratio(&self, s: &ViscousState<D>) -> Real {
        s.j
    }

    fn strain(&self, s: &ViscousState<D>) -> Matrix<D> {
        crate::volumetric_strain(s.j)
    }

    #[inline(always)]
    fn check(&self, s: &ViscousState<D>) -> Result<(), Failure> {
        admissible(s.j.is_finite() && finite(&s.tau_v), s.j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Matrix2;

    fn honey() -> ViscousFluid {
        let f = Fluid::new(1e5, 7.0, 1420.0).unwrap();
        ViscousFluid::new(f, 5.0, 0.01).unwrap()
    }

    #[test]
    fn simple_shear_gives_mu_times_the_shear_rate() {
        let m = honey();
        let mut s = <ViscousFluid as Constitutive<2>>::rest_state(&m);
        // v_x = 2 y: shear rate 2 1/s, isochoric.
        let grad_v = Matrix2::new(0.0, 2.0, 0.0, 0.0);
        <ViscousFluid as Constitutive<2>>::advance(&m, &mut s, &grad_v, 1e-4);
        let tau = <ViscousFluid as Constitutive<2>>::kirchhoff(&m, &s);
        assert!((tau[(0, 1)] - 10.0).abs() < 1e-4, "{tau}");
        assert!((tau[(1, 0)] - 10.0).abs() < 1e-4, "{tau}");
        assert!(
            tau[(0, 0)].abs() < 1e-4 && tau[(1, 1)].abs() < 1e-4,
            "{tau}"
        );
        // A rigid rotation and a uniform dilation make no viscous stress.
        let spin = Matrix2::new(0.0, -1.0, 1.0, 0.0);
        <ViscousFluid as Constitutive<2>>::advance(&m, &mut s, &spin, 1e-4);
        assert!(s.tau_v.norm() < 1e-5);
        <ViscousFluid as Constitutive<2>>::advance(&m, &mut s, &Matrix2::identity(), 1e-4);
        assert!(s.tau_v.norm() < 1e-5);
    }

    #[test]
    fn the_time_step_respects_the_viscous_limit() {
        let m = honey();
        let c = <ViscousFluid as Constitutive<3>>::wave_speed(&m);
        // dt = dx / c (cfl 1) stays below rho dx^2 / (2 D mu).
        let limit = 1420.0 * 0.01f32.powi(2) / (2.0 * 3.0 * 5.0);
        assert!(0.01 / c <= limit, "{} > {limit}", 0.01 / c);
        // A thick enough fluid is limited by viscosity, not sound.
        let tar = ViscousFluid::new(m.fluid, 1e4, 0.01).unwrap();
        let ct = <ViscousFluid as Constitutive<3>>::wave_speed(&tar);
        assert!(0.01 / ct <= 1420.0 * 1e-4 / (6.0 * 1e4) * 1.0001);
        assert!(0.01 / ct > 0.9 * 1420.0 * 1e-4 / (6.0 * 1e4));
        assert!(ViscousFluid::new(m.fluid, -1.0, 0.01).is_err());
    }
}
