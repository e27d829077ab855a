//! Brittle fracture by isotropic damage with a spectral split (Miehe, Welschinger, Hofacker
//! 2010, eq. 47-49 for the tension/compression split of the energy) and a crack-band
//! regularisation of linear softening (Bazant and Oh 1983): the strain at full damage is
//! `eps_f = 2 G_f / (f_t h)` for an element size `h` (the grid spacing), so the energy
//! dissipated per unit crack area is `G_f` whatever the resolution.

use crate::error::{MaterialError, positive};
use crate::hencky::SIGMA_MIN;
use crate::lame::Lame;
use crate::model::{Constitutive, Failure, admissible, advance_f, finite};
use firn_math::{FRAME_IDENTITY, Matrix, Quat, Real, Vector, det, frame_of, svd_kept, svd_warm};

/// Elastic solid (Hencky energy) that cracks under tension.
///
/// Damage `d` grows once the largest principal log-strain passes `eps_0 = f_t / E` and reaches
/// 1 at `eps_f`; only the tensile part of the stress is degraded by `(1 - d)`, so broken pieces
/// still push on each other in compression. Fully broken particles keep their mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fracture {
    /// Lamé parameters (Pa).
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
    /// Strain at which damage starts, `f_t / E`.
    pub eps_0: Real,
    /// Strain at full damage, `2 G_f / (f_t h)`.
    pub eps_f: Real,
}

/// Per-particle state: deformation gradient and the largest principal strain seen (`kappa`,
/// the history variable that makes damage irreversible).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FractureState<const D: usize> {
    /// Deformation gradient.
    pub f: Matrix<D>,
    /// Largest principal log-strain reached so far.
    pub kappa: Real,
    /// Right singular vectors of `f` from the damage update (a hint for the stress,
    /// `firn_math::frame`; a frame that does not fit `f` is ignored).
    pub frame: Quat,
}

impl Fracture {
    /// From E (Pa), nu, density (kg/m^3), tensile strength `f_t` (Pa), fracture energy `G_f`
    /// (J/m^2) and the element size `h` (m, the grid spacing). Refuses an `h` so large that
    /// the softening would snap back (`eps_f <= eps_0`): the message gives the largest `h`.
    pub fn new(
        e: Real,
        nu: Real,
        density: Real,
        tensile_strength: Real,
        fracture_energy: Real,
        h: Real,
    ) -> Result<Self, MaterialError> {
        let lame = Lame::from_young(e, nu)?;
        let ft = positive("tensile_strength", tensile_strength)?;
        let gf = positive("fracture_energy", fracture_energy)?;
        let h = positive("dx", h)?;
        let eps_0 = ft / e;
        let eps_f = 2.0 * gf / (ft * h);
        if eps_f <= eps_0 {
            return Err(MaterialError::OutOfRange {
                name: "fracture_energy",
                value: gf as f64,
                expected: "G_f > f_t^2 dx / (2 E) (crack band: refine dx or raise G_f)",
            });
        }
        Ok(Fracture {
            lame,
            density: positive("density", density)?,
            eps_0,
            eps_f,
        })
    }

    /// Damage in [0, 1] for a history strain `kappa` (linear softening in stress).
    #[inline(always)]
    pub fn damage(&self, kappa: Real) -> Real {
        if kappa <= self.eps_0 {
            0.0
        } else if kappa >= self.eps_f {
            1.0
        } else {
            // sigma = E eps (1 - d) falls linearly from f_t at eps_0 to 0 at eps_f.
            (self.eps_f * (kappa - self.eps_0) / (kappa * (self.eps_f - self.eps_0)))
                .clamp(0.0, 1.0)
        }
    }

    /// Principal Kirchhoff stresses for principal log-strains `eps` and damage `d`, with the
    /// tensile part degraded: `tau_i = (1 - d) (lambda <tr>+ + 2 mu <eps_i>+) + lambda <tr>- +
    /// 2 mu <eps_i>-` (Miehe et al. 2010, eq. 49, in Hencky strain).
    #[inline(always)]
    pub fn principal_stress<const D: usize>(&self, eps: &Vector<D>, d: Real) -> Vector<D> {
        let (mu, lambda) = (self.lame.mu, self.lame.lambda);
        let tr = eps.sum();
        let (trp, trn) = (tr.max(0.0), tr.min(0.0));
        eps.map(|e| {
            (1.0 - d) * (lambda * trp + 2.0 * mu * e.max(0.0))
                + lambda * trn
                + 2.0 * mu * e.min(0.0)
        })
    }

    /// Damage in [0, 1] of a particle in state `s`.
    #[inline(always)]
    pub fn damage_of<const D: usize>(&self, s: &FractureState<D>) -> Real {
        self.damage(s.kappa)
    }

    /// Energy per unit rest volume (J/m^3) at principal log-strains `eps` and damage `d`:
    /// `psi = (1 - d) psi+ + psi-`, `psi+- = lambda/2 <tr eps>+-^2 + mu sum <eps_i>+-^2`
    /// (Miehe et al. 2010, eq. 47); [`Fracture::principal_stress`] is its gradient.
    #[inline(always)]
    pub fn principal_energy<const D: usize>(&self, eps: &Vector<D>, d: Real) -> Real {
        let (mu, lambda) = (self.lame.mu, self.lame.lambda);
        let tr = eps.sum();
        let (trp, trn) = (tr.max(0.0), tr.min(0.0));
        let pos = 0.5 * lambda * trp * trp + mu * eps.map(|e| e.max(0.0).powi(2)).sum();
        let neg = 0.5 * lambda * trn * trn + mu * eps.map(|e| e.min(0.0).powi(2)).sum();
        (1.0 - d) * pos + neg
    }

    /// Principal log-strains of a fully broken particle with the crack opening it need not
    /// remember removed, such that its energy and stress are unchanged: at `d = 1` only
    /// `<tr eps>-` and the negative `eps_i` enter `psi` and `tau`, so when `tr eps > 0` the
    /// positive strains are scaled down until `tr eps = 0` (to zero when none is negative);
    /// when `tr eps <= 0` they carry volumetric pressure and are kept. The result keeps every
    /// positive strain below the sum of the negative ones, which bounds `F`.
    #[inline(always)]
    pub fn release_opening<const D: usize>(eps: &Vector<D>) -> Vector<D> {
        let pos: Real = eps.map(|e| e.max(0.0)).sum();
        let neg: Real = -eps.map(|e| e.min(0.0)).sum();
        if pos <= neg {
            return *eps;
        }
        let scale = neg / pos;
        eps.map(|e| if e > 0.0 { e * scale } else { e })
    }
}

impl<const D: usize> Constitutive<D> for Fracture {
    type State = FractureState<D>;
    const NAME: &'static str = "fracture";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> FractureState<D> {
        FractureState {
            f: Matrix::<D>::identity(),
            kappa: 0.0,
            frame: FRAME_IDENTITY,
        }
    }

    #[inline(always)]
    fn kirchhoff(&self, s: &FractureState<D>) -> Matrix<D> {
        let d = self.damage(s.kappa);
        crate::hencky::kirchhoff(&svd_kept(&s.f, &s.frame), |eps| {
            self.principal_stress(eps, d)
        })
    }

    /// The degraded energy of the split, `psi = (1 - d) psi+ + psi-` with
    /// `psi+- = lambda/2 <tr eps>+-^2 + mu sum <eps_i>+-^2` of the principal Hencky strains
    /// ([`Fracture::principal_energy`], in `f64`) at the damage `d(kappa)` of the state's
    /// history (held fixed: damage changes only in `advance`), continued below the stretch
    /// `0.05` as the stress is (`hencky.rs`). The energy the damage released (`d psi+` and the
    /// softening work, `G_f` per unit crack area) is dissipated, not stored.
    fn energy_density(&self, s: &FractureState<D>) -> Real {
        let (mu, lambda) = (f64::from(self.lame.mu), f64::from(self.lame.lambda));
        let d = f64::from(self.damage(s.kappa));
        let pos = |x: f64| x.max(0.0);
        let neg = |x: f64| x.min(0.0);
        crate::energy::hencky(
            &s.f,
            |e| {
                let tr = e.sum();
                let plus = 0.5 * lambda * pos(tr).powi(2) + mu * e.map(|x| pos(x).powi(2)).sum();
                let minus = 0.5 * lambda * neg(tr).powi(2) + mu * e.map(|x| neg(x).powi(2)).sum();
                (1.0 - d) * plus + minus
            },
            |e| {
                let tr = e.sum();
                e.map(|x| {
                    (1.0 - d) * (lambda * pos(tr) + 2.0 * mu * pos(x))
                        + lambda * neg(tr)
                        + 2.0 * mu * neg(x)
                })
            },
        ) as Real
    }

    #[inline(always)]
    fn advance(&self, s: &mut FractureState<D>, grad_v: &Matrix<D>, dt: Real) {
        s.f = advance_f(&s.f, grad_v, dt);
        let dec = svd_warm(&s.f, &s.frame);
        s.frame = frame_of(&dec.v);
        // The warm SVD keeps the frame's column order: the largest stretch may be any of them.
        let eps_max = dec.sigma.abs().max().max(1e-6).ln();
        s.kappa = s.kappa.max(eps_max);
        if self.damage(s.kappa) >= 1.0 {
            // A fully broken particle's opening strain carries neither energy nor stress but,
            // left alone, grows without bound in a fragment stretched by its affine velocity.
            // It is released without changing psi or tau (`release_opening`); clamping every
            // stretch to 1 instead raised `lambda/2 <tr eps>-^2` whenever a broken particle
            // was stretched one way and squeezed another, which fed energy into fast impacts.
            let eps = dec.sigma.map(|x| x.max(SIGMA_MIN).ln());
            let kept = Self::release_opening(&eps);
            if kept != eps {
                let mut sigma = dec.sigma;
                for i in 0..D {
                    if kept[i] != eps[i] {
                        sigma[i] = kept[i].exp();
                    }
                }
                s.f = dec.rebuild(&sigma);
            }
        }
    }

    fn volume_ratio(&self, s: &FractureState<D>) -> Real {
        det(&s.f)
    }

    /// Of the whole `F`: damage softens the stress, it splits off no plastic deformation.
    fn strain(&self, s: &FractureState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.f)
    }

    #[inline(always)]
    fn check(&self, s: &FractureState<D>) -> Result<(), Failure> {
        admissible(finite(&s.f) && s.kappa.is_finite(), det(&s.f))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::svd;
    use firn_math::{Matrix3, Vector3};

    fn glass(h: Real) -> Fracture {
        Fracture::new(1e6, 0.2, 2500.0, 1e4, 20.0, h).unwrap()
    }

    #[test]
    fn damage_starts_at_the_tensile_strength_and_is_irreversible() {
        let m = glass(0.01);
        assert_eq!(m.damage(0.5 * m.eps_0), 0.0);
        assert!(m.damage(0.5 * (m.eps_0 + m.eps_f)) > 0.0);
        assert_eq!(m.damage(2.0 * m.eps_f), 1.0);
        let mut s = <Fracture as Constitutive<3>>::rest_state(&m);
        let pull = Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 0.0));
        for _ in 0..100 {
            <Fracture as Constitutive<3>>::advance(&m, &mut s, &pull, 1e-3);
        }
        let k = s.kappa;
        // Unloading keeps the history.
        <Fracture as Constitutive<3>>::advance(&m, &mut s, &(-pull), 5e-2);
        assert_eq!(s.kappa, k);
    }

    #[test]
    fn a_broken_particle_transmits_no_tension_but_still_pushes() {
        let m = glass(0.01);
        let broken = |f: Matrix3| FractureState {
            f,
            kappa: 2.0 * m.eps_f,
            frame: FRAME_IDENTITY,
        };
        let pulled = <Fracture as Constitutive<3>>::kirchhoff(
            &m,
            &broken(Matrix3::from_diagonal(&Vector3::new(1.05, 1.0, 1.0))),
        );
        assert!(pulled.norm() < 1e-3, "{pulled}");
        let pushed = <Fracture as Constitutive<3>>::kirchhoff(
            &m,
            &broken(Matrix3::from_diagonal(&Vector3::new(0.95, 1.0, 1.0))),
        );
        assert!(
            pushed[(0, 0)] < -0.01 * m.lame.p_modulus() * 0.05,
            "{pushed}"
        );
    }

    #[test]
    fn dissipated_energy_per_crack_area_does_not_depend_on_dx() {
        // Uniaxial strain path on one element of size h, integrated to full damage: the work
        // per unit area h * integral(tau d eps) must equal G_f for any h (crack band).
        let energy = |h: Real| {
            let m = glass(h);
            let n = 200_000;
            let end = 1.2 * m.eps_f;
            let mut w = 0.0f64;
            for i in 0..n {
                let e = (i as Real + 0.5) * end / n as Real;
                // Uniaxial stress path in 1D: sigma = E e (1 - d(e)).
                let e_mod = m.lame.mu * (3.0 * m.lame.lambda + 2.0 * m.lame.mu)
                    / (m.lame.lambda + m.lame.mu);
                w += (e_mod * e * (1.0 - m.damage(e))) as f64 * (end / n as Real) as f64;
            }
            w * h as f64
        };
        let (a, b) = (energy(0.01), energy(0.005));
        assert!((a - 20.0).abs() < 0.02 * 20.0, "{a}");
        assert!((a - b).abs() < 0.02 * a, "{a} vs {b}");
    }

    #[test]
    fn a_broken_fragment_stretched_forever_stays_finite() {
        let m = glass(0.01);
        let mut s = FractureState {
            f: Matrix3::identity(),
            kappa: 2.0 * m.eps_f,
            frame: FRAME_IDENTITY,
        };
        let stretch = Matrix3::from_diagonal(&Vector3::new(2000.0, 0.0, 0.0));
        for _ in 0..10_000 {
            <Fracture as Constitutive<3>>::advance(&m, &mut s, &stretch, 1e-3);
        }
        assert!(s.f.iter().all(|x| x.is_finite()), "{}", s.f);
        assert!(<Fracture as Constitutive<3>>::check(&m, &s).is_ok());
    }

    /// Deformation gradients of broken particles stretched one way and squeezed another (the
    /// state of fragments in a fast impact), plus pure stretch and pure squeeze.
    fn mixed_states() -> Vec<Matrix3> {
        let r = firn_math::Matrix3::new(0.8, -0.6, 0.0, 0.6, 0.8, 0.0, 0.0, 0.0, 1.0);
        [
            (1.10, 0.95, 1.0),
            (1.05, 0.80, 0.97),
            (1.30, 1.20, 0.60),
            (1.02, 1.01, 1.03),
            (0.90, 0.95, 0.99),
            (2.50, 0.70, 1.00),
        ]
        .iter()
        .map(|&(a, b, c)| r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * r.transpose())
        .collect()
    }

    #[test]
    fn releasing_a_broken_particles_opening_keeps_its_energy_and_stress() {
        // The old projection (every stretch clamped to 1) raised the energy of the first three
        // states, e.g. (1.10, 0.95, 1): tr eps goes from +0.044 to -0.051, psi from
        // mu 0.0026 to mu 0.0026 + lambda/2 0.0026. This is what fed the fast-impact blow-up.
        let m = glass(0.01);
        for f in mixed_states() {
            let mut s = FractureState {
                f,
                kappa: 2.0 * m.eps_f,
                frame: FRAME_IDENTITY,
            };
            let (psi, tau) = (
                m.energy_density(&s),
                <Fracture as Constitutive<3>>::kirchhoff(&m, &s),
            );
            <Fracture as Constitutive<3>>::advance(&m, &mut s, &Matrix3::zeros(), 1e-3);
            let scale = m.lame.p_modulus() * 1e-6;
            assert!(
                (m.energy_density(&s) - psi).abs() <= 1e-4 * psi + scale * 1e-6,
                "{f}"
            );
            let t = <Fracture as Constitutive<3>>::kirchhoff(&m, &s);
            assert!(
                (t - tau).norm() <= 1e-4 * tau.norm() + scale,
                "{f}: {tau} -> {t}"
            );
            // The opening is gone: no positive strain exceeds the total compression.
            let eps = svd(&s.f).sigma.map(|x| x.ln());
            let neg: Real = -eps.map(|e| e.min(0.0)).sum();
            assert!(eps.max() <= neg + 1e-5, "{f}: {eps}");
        }
    }

    #[test]
    fn the_energy_is_the_potential_of_the_split_stress() {
        let m = glass(0.01);
        let h = 1e-4;
        for d in [0.0, 0.4, 1.0] {
            for f in mixed_states() {
                let eps = svd(&f).sigma.map(|x| x.ln());
                let tau = m.principal_stress(&eps, d);
                for i in 0..3 {
                    let mut e = eps;
                    e[i] += h;
                    let up = m.principal_energy(&e, d);
                    e[i] -= 2.0 * h;
                    let down = m.principal_energy(&e, d);
                    let numeric = (up - down) / (2.0 * h);
                    assert!(
                        (numeric - tau[i]).abs() < 2e-3 * m.lame.p_modulus() * eps.norm(),
                        "d {d}, eps {eps}: {numeric} vs {}",
                        tau[i]
                    );
                }
            }
        }
    }

    #[test]
    fn too_coarse_a_grid_is_refused() {
        // h > 2 G_f E / f_t^2 = 0.4 m snaps back.
        assert!(Fracture::new(1e6, 0.2, 2500.0, 1e4, 20.0, 0.5).is_err());
    }
}
