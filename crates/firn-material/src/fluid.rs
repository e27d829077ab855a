//! Weakly compressible fluid (Tait equation of state; Becker and Teschner 2007, eq. 6).

use crate::error::{MaterialError, positive};
use crate::model::{Constitutive, Failure, admissible};
use firn_math::{LaneMatrix, Matrix, Real, SIMD_WIDTH, SimdReal, det, lane_det};

/// Weakly compressible inviscid fluid. Stores only the volume ratio `J` per particle.
///
/// Pressure `p = K / gamma (J^-gamma - 1)`, Cauchy stress `sigma = -p I`, so the Kirchhoff
/// stress is `tau = -J p I`. With `gamma = 1` this is `tau = K (J - 1) I`, the model of
/// Taichi's `mpm3d` example.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fluid {
    /// Bulk modulus `K` (Pa).
    pub bulk: Real,
    /// Tait exponent `gamma` (7 for water, 1 for a linear law).
    pub gamma: Real,
    /// Rest density (kg/m^3).
    pub density: Real,
}

impl Fluid {
    /// From bulk modulus (Pa), Tait exponent (> 0) and density (kg/m^3).
    pub fn new(bulk: Real, gamma: Real, density: Real) -> Result<Self, MaterialError> {
        Ok(Fluid {
            bulk: positive("bulk_modulus", bulk)?,
            gamma: positive("gamma", gamma)?,
            density: positive("density", density)?,
        })
    }

    /// Pressure (Pa) at volume ratio `j`. Water's exponent 7 is four products and a division
    /// (`powi` with a constant exponent) instead of `powf`, which took 8% of a water pour's
    /// step; other exponents take `powf`.
    #[inline(always)]
    pub fn pressure(&self, j: Real) -> Real {
        if self.gamma == 1.0 {
            self.bulk * (1.0 / j - 1.0)
        } else if self.gamma == 7.0 {
            self.bulk / 7.0 * (j.powi(-7) - 1.0)
        } else {
            self.bulk / self.gamma * (j.powf(-self.gamma) - 1.0)
        }
    }

    /// Stored energy per unit reference volume (J/m^3) at volume ratio `j`, the potential of
    /// the pressure law, `psi(J) = -integral_1^J p(j) dj`: `K (J - 1 - ln J)` for `gamma = 1`,
    /// else `K / gamma ((J - 1) + (J^(1 - gamma) - 1) / (gamma - 1))`, both `K (J - 1)^2 / 2`
    /// to leading order. Evaluated in `f64` with `ln_1p` / `exp_m1` of `J - 1` (no cancellation
    /// in `J^(1 - gamma) - 1`, none in `1 / (gamma - 1)` as `gamma -> 1`). `+inf` for `J <= 0`,
    /// where it is undefined and `check` reports the inversion.
    pub fn energy(&self, j: Real) -> f64 {
        if j.is_nan() {
            return f64::NAN;
        }
        if j <= 0.0 {
            return f64::INFINITY;
        }
        let (k, gamma) = (f64::from(self.bulk), f64::from(self.gamma));
        let x = f64::from(j) - 1.0;
        let ln_j = x.ln_1p();
        if self.gamma == 1.0 {
            k * (x - ln_j)
        } else {
            k / gamma * (x + ((1.0 - gamma) * ln_j).exp_m1() / (gamma - 1.0))
        }
    }
}

impl<const D: usize> Constitutive<D> for Fluid {
    type State = Real;
    const NAME: &'static str = "fluid";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        (self.bulk / self.density).sqrt()
    }

    fn rest_state(&self) -> Real {
        1.0
    }

    #[inline(always)]
    fn kirchhoff(&self, j: &Real) -> Matrix<D> {
        Matrix::<D>::identity() * (-*j * self.pressure(*j))
    }

    /// `psi(J) = -integral_1^J p(j) dj` ([`Fluid::energy`]): with `dJ = J tr(G F^-1)` its
    /// derivative is `-p J tr(G F^-1) = tau : (G F^-1)`.
    fn energy_density(&self, j: &Real) -> Real {
        self.energy(*j) as Real
    }

    #[inline(always)]
    fn advance(&self, j: &mut Real, grad_v: &Matrix<D>, dt: Real) {
        // J <- det(I + dt grad_v) J, the determinant of the F update (Jiang et al. 2016, eq. 181).
        let step = Matrix::<D>::identity() + grad_v * dt;
        *j *= det(&step);
    }

    /// `J <- det(I + dt grad_v) J` on lanes, each lane bit for bit [`Constitutive::advance`].
    #[inline(always)]
    fn advance_lanes(
        &self,
        j: &mut [Real; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        let dt = SimdReal::splat(dt);
        let step: LaneMatrix<D> = std::array::from_fn(|a| {
            std::array::from_fn(|b| {
                let identity = SimdReal::splat(if a == b { 1.0 } else { 0.0 });
                identity + grad_v[a][b] * dt
            })
        });
        let ratio = lane_det(&step).to_array();
        for (j, r) in j.iter_mut().zip(ratio).take(n) {
            *j *= r;
        }
    }

    fn volume_ratio(&self, j: &Real) -> Real {
        *j
    }

    fn strain(&self, j: &Real) -> Matrix<D> {
        crate::volumetric_strain(*j)
    }

    #[inline(always)]
    fn check(&self, j: &Real) -> Result<(), Failure> {
        admissible(j.is_finite(), *j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_state_has_no_pressure() {
        let f = Fluid::new(1e5, 7.0, 1000.0).unwrap();
        let tau = <Fluid as Constitutive<3>>::kirchhoff(&f, &1.0);
        assert!(tau.norm() < 1e-6);
    }

    #[test]
    fn compression_raises_pressure_and_linear_law_matches_taichi() {
        let f = Fluid::new(400.0, 1.0, 1.0).unwrap();
        let tau = <Fluid as Constitutive<3>>::kirchhoff(&f, &0.9);
        assert!((tau[(0, 0)] - 400.0 * (0.9 - 1.0)).abs() < 1e-3);
        assert!(f.pressure(0.9) > 0.0);
        let w = Fluid::new(1e5, 7.0, 1000.0).unwrap();
        assert!(w.pressure(0.99) > 0.0 && w.pressure(1.01) < 0.0);
    }

    #[test]
    fn the_water_exponent_by_products_agrees_with_powf() {
        // Over J in [0.5, 1.5], water's pressure by products agrees with the f64 law and with
        // the f32 `powf` form to 1e-5 of the pressure plus 0.05 Pa (the cancellation in
        // J^-7 - 1 near J = 1 is f32's either way).
        let w = Fluid::new(1e5, 7.0, 1000.0).unwrap();
        for i in 0..=1000 {
            let j = 0.5 + i as Real / 1000.0;
            let exact = (f64::from(j).powf(-7.0) - 1.0) * 1e5 / 7.0;
            let p = f64::from(w.pressure(j));
            assert!(
                (p - exact).abs() <= 1e-5 * exact.abs() + 0.05,
                "J = {j}: {p} against {exact}"
            );
            let q = f64::from(w.bulk / w.gamma * (j.powf(-w.gamma) - 1.0));
            assert!(
                (p - q).abs() <= 1e-5 * q.abs() + 0.05,
                "J = {j}: {p} against powf {q}"
            );
        }
    }

    /// The batch update against `advance` lane by lane, bit for bit, in 2D and 3D.
    #[test]
    fn the_batch_advance_gives_each_lane_the_bits_of_advance() {
        fn check<const D: usize>()
        where
            Fluid: Constitutive<D, State = Real>,
        {
            let w = Fluid::new(1e5, 7.0, 1000.0).unwrap();
            let grad = |l: usize| {
                Matrix::<D>::from_fn(|a, b| (l as Real + 1.0) * (a as Real - 2.0 * b as Real + 0.3))
            };
            let lanes: LaneMatrix<D> = std::array::from_fn(|a| {
                std::array::from_fn(|b| SimdReal::new(std::array::from_fn(|l| grad(l)[(a, b)])))
            });
            let start: [Real; SIMD_WIDTH] = std::array::from_fn(|l| 0.9 + 0.03 * l as Real);
            let mut batch = start;
            w.advance_lanes(&mut batch, &lanes, 1e-3, 6);
            for l in 0..SIMD_WIDTH {
                let mut one = start[l];
                if l < 6 {
                    w.advance(&mut one, &grad(l), 1e-3);
                }
                assert_eq!(batch[l].to_bits(), one.to_bits(), "{D}D lane {l}");
            }
            assert_ne!(batch[0], start[0]);
        }
        check::<2>();
        check::<3>();
    }
}
