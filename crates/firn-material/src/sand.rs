//! Drucker-Prager sand (Klar, Gast, Pradhana, Fu, Schroeder, Jiang, Teran 2016, "Drucker-Prager
//! elastoplasticity for sand animation", sec. 6-7: Hencky-strain elasticity, return mapping
//! in principal log-strain space, and friction-angle hardening), with cohesion: the cone's apex
//! is shifted from zero stress to an isotropic tension `c`, the usual extension to cohesive
//! soils (the Drucker-Prager counterpart of Mohr-Coulomb's cohesion, apex at `c_MC cot(phi)`).
//! [`CorrectedSand`] adds the volume correction of Tampubolon, Gast, Klar, Fu, Teran, Jiang and
//! Museth 2017 ("Multi-species simulation of porous sand and water mixtures", section on volume
//! correction). [`Inertial`] adds the rate-dependent friction of dense granular flow, the mu(I)
//! rheology of Jop, Forterre and Pouliquen 2006.

use crate::error::{MaterialError, positive};
use crate::hencky::Projected;
use crate::lame::Lame;
use crate::model::{Constitutive, Failure, admissible, finite};
use crate::plastic_lanes::{apply_lanes, field_lanes, kept_stresses, return_map, return_map_lanes};
use firn_math::{
    FRAME_IDENTITY, Lane, LaneMatrix, Matrix, Quat, Real, SIMD_WIDTH, Svd, SymTensor, det,
    lane_norm, lane_sum, svd,
};

/// Drucker-Prager sand with hardening `phi_F = h0 + (h1 q - h3) exp(-h2 q)` (degrees; Klar 2016,
/// eq. 29) of the friction angle with the accumulated plastic strain `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sand {
    /// Lamé parameters (Pa).
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
    /// Hardening parameters `h0, h1, h2, h3` (h0, h1, h3 in degrees).
    pub hardening: [Real; 4],
    /// Cohesion (Pa): the mean Kirchhoff stress at the cone's apex, i.e. the isotropic tension
    /// the material carries (0 for dry sand).
    pub cohesion: Real,
    /// Rate-dependent friction (mu(I)); `None` keeps Klar's rate-independent cone.
    pub inertial: Option<Inertial>,
    /// How the friction angle sets the cone's slope `alpha`.
    pub cone: Cone,
}

/// How a friction angle `phi` sets the slope `alpha` of the Drucker-Prager cone
/// `|dev tau| <= -alpha tr(tau)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Cone {
    /// Klar 2016, eq. 28: `alpha = sqrt(2/3) 2 sin(phi) / (3 - sin(phi))`, the cone through
    /// Mohr-Coulomb's triaxial-compression corners. Its flow friction `D alpha / sqrt(2)` is
    /// 1.5 times larger in 3D than in 2D (39.3 against 28.6 degrees for `phi = 35`).
    #[default]
    Compression,
    /// `alpha = sqrt(2) sin(phi) / D`: the cone that flows like a non-dilatant Mohr-Coulomb
    /// material in plane strain, with flow friction `sin(phi)` in 2D and 3D alike (Davis
    /// 1968; 29.8 degrees for `phi = 35`); in 2D it is Mohr-Coulomb of angle `phi` itself.
    PlaneStrain,
}

/// The mu(I) rheology of dense granular flow (Jop, Forterre and Pouliquen 2006, "A constitutive
/// law for dense granular flows"): friction rises from its static value by
/// `delta_mu I / (i0 + I)` with the inertial number `I = gamma_dot d / sqrt(p / rho)`, so a
/// fast avalanche brakes harder than a creeping one and a flow that slows down ends at the
/// static cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Grain diameter d (m).
    pub grain_diameter: Real,
    /// Friction rise at large I, `mu_2 - mu_s` (0.26 for Jop 2006's glass beads).
    pub delta_mu: Real,
    /// Inertial number at which half the rise is reached, `I_0` (0.279 in Jop 2006).
    pub i0: Real,
}

impl Inertial {
    /// The plastic shear increment of a return mapping whose rate-independent increment is
    /// `dgamma0 > 0`, on a cone of radius `c alpha` (log strain), at confining pressure `p`
    /// (Pa), density `rho` (kg/m^3) and step `dt` (s): the root `x` of
    /// `x = dgamma0 - c delta_alpha I / (i0 + I)` with `I = k x`, the inertial number of the
    /// plastic shear rate `sqrt(2) x / dt` (the simple-shear rate of a log-strain increment
    /// of norm `x`), and `delta_alpha = sqrt(2) delta_mu / D` (the cone's `alpha` per unit of
    /// flow friction, [`Sand::flow_friction`]). Implicit in the rate, so it stays stable at any
    /// `dt`; `x` is the positive root of `k x^2 + (i0 + k (c delta_alpha - dgamma0)) x -
    /// i0 dgamma0 = 0`.
    /// Of a particle, or of a batch on lanes (the same bits on each lane).
    pub fn plastic_shear<T: Lane, const D: usize>(
        &self,
        dgamma0: T,
        c: T,
        p: T,
        rho: Real,
        dt: Real,
    ) -> T {
        let sqrt2 = (2.0 as Real).sqrt();
        let k = T::splat(sqrt2 * self.grain_diameter) / (T::splat(dt) * (p / T::splat(rho)).sqrt());
        let delta_alpha = T::splat(sqrt2 * self.delta_mu / D as Real);
        let i0 = T::splat(self.i0);
        let b = i0 + k * (c * delta_alpha - dgamma0);
        let disc = (b * b + T::splat(4.0) * k * i0 * dgamma0).sqrt();
        // The two algebraically equal forms, each free of cancellation on its side of b = 0.
        let root = T::select(
            b.cmp_ge(T::splat(0.0)),
            T::splat(2.0 * self.i0) * dgamma0 / (b + disc),
            (disc - b) / (T::splat(2.0) * k),
        );
        let zero = T::splat(0.0);
        T::select(p.cmp_gt(zero) & T::splat(dt).cmp_gt(zero), root, dgamma0)
    }

    /// Jop et al. 2006's `delta_mu = 0.26` and `i0 = 0.279` for grains of `grain_diameter` (m).
    pub fn jop_2006(grain_diameter: Real) -> Result<Self, MaterialError> {
        Inertial::new(grain_diameter, 0.26, 0.279)
    }

    /// From the grain diameter (m, > 0), the friction rise (>= 0) and `i0` (> 0).
    pub fn new(grain_diameter: Real, delta_mu: Real, i0: Real) -> Result<Self, MaterialError> {
        if !(delta_mu.is_finite() && delta_mu >= 0.0) {
            return Err(MaterialError::OutOfRange {
                name: "delta_mu",
                value: delta_mu as f64,
                expected: "a finite value >= 0",
            });
        }
        Ok(Inertial {
            grain_diameter: positive("grain_diameter", grain_diameter)?,
            delta_mu,
            i0: positive("i0", i0)?,
        })
    }
}

/// Per-particle sand state: elastic deformation `F_E` and accumulated plastic strain `q`.
///
/// The return mapping also keeps `tau`, the stress of `fe`, so that a step decomposes `F_E`
/// once. A state whose `fe` is set by hand gets its stress from [`Sand::state`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SandState<const D: usize> {
    /// Elastic part of the deformation gradient.
    pub fe: Matrix<D>,
    /// Hardening state (accumulated plastic log-strain).
    pub q: Real,
    /// Right singular vectors of `fe` from the return mapping (the next one's warm start,
    /// `firn_math::frame`; a frame that does not fit `fe` is ignored).
    pub frame: Quat,
    /// The Kirchhoff stress of `fe` ([`Sand::kirchhoff_of`], to rounding: within 2e-6 of the
    /// P-wave modulus, `tests/kept_frame.rs`), kept by the return mapping from its
    /// decomposition for the next P2G.
    pub tau: SymTensor<D>,
}

impl Sand {
    /// From E (Pa), nu, density (kg/m^3), the hardening parameters (h0, h1, h3 in degrees) and
    /// the cohesion (Pa, >= 0).
    pub fn new(
        e: Real,
        nu: Real,
        density: Real,
        hardening: [Real; 4],
        cohesion: Real,
    ) -> Result<Self, MaterialError> {
        for (name, h) in ["h0", "h1", "h2", "h3"].into_iter().zip(hardening) {
            if !(h.is_finite() && h >= 0.0) {
                return Err(MaterialError::OutOfRange {
                    name,
                    value: h as f64,
                    expected: "a finite value >= 0",
                });
            }
        }
        if !(cohesion.is_finite() && cohesion >= 0.0) {
            return Err(MaterialError::OutOfRange {
                name: "cohesion",
                value: cohesion as f64,
                expected: "a finite value >= 0 (Pa)",
            });
        }
        Ok(Sand {
            lame: Lame::from_young(e, nu)?,
            density: positive("density", density)?,
            hardening,
            cohesion,
            inertial: None,
            cone: Cone::Compression,
        })
    }

    /// This sand with the rate-dependent friction `inertial`.
    pub fn with_inertial(self, inertial: Inertial) -> Self {
        Sand {
            inertial: Some(inertial),
            ..self
        }
    }

    /// Klar et al. 2016's sand: E = 3.537e5 Pa, nu = 0.3, rho = 2200 kg/m^3, h0 = 35 deg,
    /// h1 = 9 deg, h2 = 0.2, h3 = 10 deg.
    pub fn klar_2016() -> Self {
        Sand {
            lame: Lame::of(3.537e5, 0.3),
            density: 2200.0,
            hardening: [35.0, 9.0, 0.2, 10.0],
            cohesion: 0.0,
            inertial: None,
            cone: Cone::Compression,
        }
    }

    /// Trace of the log strain at the cone's apex, `tr(eps_tip) = D c / (D lambda + 2 mu)`: the
    /// Hencky stress `tau = 2 mu eps + lambda tr(eps) I` of `eps_tip = tr/D I` has mean `c`.
    pub fn tip_trace<const D: usize>(&self) -> Real {
        let d = D as Real;
        d * self.cohesion / (d * self.lame.lambda + 2.0 * self.lame.mu)
    }

    /// The state of elastic part `fe` and hardening state `q`, its stress computed from a full
    /// SVD (`advance` keeps the stress of what it stores itself; a state built by hand needs
    /// this).
    pub fn state<const D: usize>(&self, fe: Matrix<D>, q: Real) -> SandState<D> {
        SandState {
            fe,
            q,
            frame: FRAME_IDENTITY,
            tau: crate::hencky::full_stress(&self.lame, &fe),
        }
    }

    /// Friction angle (radians) at hardening state `q` (Klar 2016, eq. 29), of a particle or
    /// of a batch on lanes (the same bits on each lane; [`Lane::exp`]).
    pub fn friction_angle<T: Lane>(&self, q: T) -> T {
        let h = self.hardening;
        let [h0, h1, h2, h3] = firn_math::array_fn(|i| T::splat(h[i]));
        (h0 + (h1 * q - h3) * (-h2 * q).exp()) * T::splat((1.0 as Real).to_radians())
    }

    /// Friction coefficient `alpha` of the cone in `D` dimensions at hardening state `q`:
    /// `sqrt(2/3) 2 sin(phi) / (3 - sin(phi))` (Klar 2016, eq. 28) or, for
    /// [`Cone::PlaneStrain`], `sqrt(2) sin(phi) / D`.
    pub fn alpha<const D: usize>(&self, q: Real) -> Real {
        self.alpha_lanes::<Real, D>(q)
    }

    /// [`Sand::alpha`] of a particle or of a batch on lanes (the same bits on each lane;
    /// [`Lane::sin`]).
    #[inline(always)]
    pub fn alpha_lanes<T: Lane, const D: usize>(&self, q: T) -> T {
        let s = self.friction_angle(q).sin();
        match self.cone {
            Cone::Compression => {
                T::splat((2.0 / 3.0 as Real).sqrt() * 2.0) * s / (T::splat(3.0) - s)
            }
            Cone::PlaneStrain => T::splat((2.0 as Real).sqrt()) * s / T::splat(D as Real),
        }
    }

    /// Friction coefficient of steady plastic shear flow at hardening state `q`: the ratio of
    /// shear to normal stress on the shear plane, `D alpha / sqrt(2)` in `D` dimensions. The
    /// return mapping flows along `dev tau` without dilation, so in steady simple shear the
    /// stress deviator is pure shear (Davis 1968's non-dilatant flow): `|dev tau| = sqrt(2) s`
    /// and `-tr tau = D p` turn the cone into `s / p = D alpha / sqrt(2)`. A layer flows down a
    /// slope steeper than `atan` of this and stops on a gentler one: 28.6 degrees in 2D and
    /// 39.3 degrees in 3D for `phi = 35` (the 2D cone's static Mohr-Coulomb angle is 33.1).
    /// This is the small-elastic-strain value: at Klar's stiffness the elastic shear strain
    /// tilts the stress a little and the shear plane sees up to 5% less (3D: 0.78 for 0.82).
    pub fn flow_friction<const D: usize>(&self, q: Real) -> Real {
        D as Real * self.alpha::<D>(q) / (2.0 as Real).sqrt()
    }

    /// Return mapping of principal stretches `sigma` (Klar 2016, sec. 7.3, algorithm 2, with the
    /// apex shifted to `tr(eps) = tip_trace`) of the log strain `ln sigma + vc / D` (the volume
    /// correction of Tampubolon 2017; `None` without it: the bits of a zero `vc`, one
    /// exponential fewer), over a step of `dt` seconds (used only by [`Inertial`] friction):
    /// the projected stretches with their log strains, and the plastic strain increment
    /// `delta q`. Of a particle, or of a batch on lanes: the three cases are evaluated (the
    /// surface's exponentials only where some lane is on it) and the one that applies is
    /// selected, so each lane gets the bits of a real.
    #[inline(always)]
    pub fn project<T: Lane, const D: usize>(
        &self,
        sigma: &[T; D],
        alpha: T,
        vc: Option<T>,
        dt: Real,
    ) -> (Projected<T, D>, T) {
        let (mu, lambda) = (self.lame.mu, self.lame.lambda);
        let d = D as Real;
        let shift = vc.map_or(T::splat(0.0), |vc| vc / T::splat(d));
        let mut eps = *sigma;
        for e in &mut eps {
            *e = e.abs().max(T::splat(1e-6)).ln() + shift;
        }
        let tip = self.tip_trace::<D>();
        let tr = lane_sum(&eps);
        // Case II: expansion past the apex projects to the apex (pulled sand falls apart; soil
        // keeps the tension `c`).
        let expands = tr.cmp_ge(T::splat(tip));
        let eps_tip = T::splat(tip / d);
        let (mut off_apex, mut eps_hat) = (eps, eps);
        let mean = tr / T::splat(d);
        for ((a, h), e) in off_apex.iter_mut().zip(&mut eps_hat).zip(&eps) {
            *a = *e - eps_tip;
            *h = *e - mean;
        }
        let hat_norm = lane_norm(&eps_hat);
        // `c alpha` is the cone's radius in log-strain space at this trace.
        let c = T::splat(-(d * lambda + 2.0 * mu) / (2.0 * mu)) * (tr - T::splat(tip));
        let mut dgamma = hat_norm - c * alpha;
        // Case I: inside the cone (a purely volumetric compression included), elastic.
        let elastic = dgamma.cmp_le(T::splat(0.0));
        if let Some(r) = self.inertial {
            dgamma =
                r.plastic_shear::<T, D>(dgamma, c, self.pressure::<T, D>(tr), self.density, dt);
        }
        // Case III: project onto the cone surface along the deviatoric direction (where it
        // applies `hat_norm > 0`, since `dgamma > 0` and `tr < tip`).
        // The apex is one constant: its exponential on a real has the bits of each lane's.
        let apex = T::splat(<Real as Lane>::exp(tip / d));
        let along = dgamma / hat_norm;
        // `e^0` is exactly 1 (`exp_of_zero_is_one`), so no correction keeps `p` as it is.
        let scale = vc.map(|_| shift.exp());
        let mut surface = eps;
        for (s, h) in surface.iter_mut().zip(&eps_hat) {
            *s = *s - *h * along;
        }
        // Where no lane is on the surface its exponentials are skipped (the selects below
        // take none of them).
        let off_surface = T::all(expands | elastic);
        let mut p = Projected {
            sigma: *sigma,
            log: eps,
        };
        for i in 0..D {
            let on_surface = if off_surface {
                surface[i]
            } else {
                surface[i].exp()
            };
            let elastic_p = scale.map_or(sigma[i], |s| sigma[i] * s);
            p.sigma[i] = T::select(expands, apex, T::select(elastic, elastic_p, on_surface));
            p.log[i] = T::select(expands, eps_tip, T::select(elastic, eps[i], surface[i]));
        }
        let plastic = T::select(elastic, T::splat(0.0), dgamma);
        (p, T::select(expands, lane_norm(&off_apex), plastic))
    }

    /// Confining pressure (Pa) of a log strain of trace `tr`, measured from the apex:
    /// `-(tr(tau) - D c) / D`.
    #[inline(always)]
    fn pressure<T: Lane, const D: usize>(&self, tr: T) -> T {
        let d = D as Real;
        T::splat(-(d * self.lame.lambda + 2.0 * self.lame.mu))
            * (tr - T::splat(self.tip_trace::<D>()))
            / T::splat(d)
    }

    /// Kirchhoff stress of the Hencky (St. Venant-Kirchhoff in log strain) energy:
    /// `tau = U (2 mu ln S + lambda tr(ln S) I) U^T` (Klar 2016, eq. 26 with `tau = P F^T`).
    pub fn kirchhoff_of<const D: usize>(&self, fe: &Matrix<D>) -> Matrix<D> {
        self.kirchhoff_svd(&svd(fe))
    }

    /// [`Sand::kirchhoff_of`] from an SVD of `F_E` (in any column order).
    #[inline(always)]
    pub fn kirchhoff_svd<const D: usize>(&self, d: &Svd<D>) -> Matrix<D> {
        crate::hencky::lame(self.lame.mu, self.lame.lambda, d)
    }

    /// Hencky energy per unit reference volume (J/m^3) of the elastic part `fe`,
    /// `psi = mu |ln S|^2 + lambda/2 (tr ln S)^2`, whose gradient is
    /// [`Sand::kirchhoff_of`] (continued below the stretch `0.05` as the stress is,
    /// `hencky.rs`).
    pub fn energy_of<const D: usize>(&self, fe: &Matrix<D>) -> f64 {
        crate::energy::hencky_lame(self.lame.mu, self.lame.lambda, fe)
    }
}

impl<const D: usize> Constitutive<D> for Sand {
    type State = SandState<D>;
    const NAME: &'static str = "sand";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        (self.lame.p_modulus() / self.density).sqrt()
    }

    fn rest_state(&self) -> SandState<D> {
        SandState {
            fe: Matrix::<D>::identity(),
            q: 0.0,
            frame: FRAME_IDENTITY,
            tau: SymTensor::ZERO,
        }
    }

    /// The stress the return mapping kept ([`SandState::tau`]).
    #[inline(always)]
    fn kirchhoff(&self, s: &SandState<D>) -> Matrix<D> {
        s.tau.matrix()
    }

    /// Hencky energy of the elastic part, `psi = mu |ln S_E|^2 + lambda/2 (tr ln S_E)^2`
    /// ([`Sand::energy_of`]). The plastic part stores nothing: the return mapping's work is
    /// dissipated. With cohesion the apex state (isotropic tension `c`) holds this energy too.
    fn energy_density(&self, s: &SandState<D>) -> Real {
        self.energy_of(&s.fe) as Real
    }

    /// The kept stresses, on lanes.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[SandState<D>; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        kept_stresses(s, n)
    }

    /// The trial, the return mapping and the stress it keeps
    /// (`plastic_lanes::return_map`).
    #[inline(always)]
    fn advance(&self, s: &mut SandState<D>, grad_v: &Matrix<D>, dt: Real) {
        let alpha = self.alpha::<D>(s.q);
        if let Some(dq) = return_map(s, (grad_v, dt), &self.lame, |sigma| {
            self.project(sigma, alpha, None, dt)
        }) {
            s.q += dq;
        }
    }

    /// The trial, the SVD, the rebuild and the frame (on lanes in 3D), the projection and the
    /// kept stress on lanes.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [SandState<D>; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        let alpha = self.alpha_lanes::<_, D>(field_lanes(s, n, |s| s.q));
        let (lanes, dq) = return_map_lanes(s, (grad_v, dt, n), &self.lame, |sigma| {
            self.project(sigma, alpha, None, dt)
        });
        apply_lanes(s, lanes, dq, |s, dq| s.q += dq);
    }

    fn volume_ratio(&self, s: &SandState<D>) -> Real {
        det(&s.fe)
    }

    /// Of the elastic `F_E`.
    fn strain(&self, s: &SandState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.fe)
    }

    #[inline(always)]
    fn check(&self, s: &SandState<D>) -> Result<(), Failure> {
        admissible(
            finite(&s.fe) && s.q.is_finite() && s.tau.is_finite(),
            det(&s.fe),
        )
    }
}

/// Sand with Tampubolon et al. 2017's volume correction: the log volume a return
/// mapping removes from `F_E` (expansion projected to the apex) is kept in `v_c` and given back
/// to the next return mappings' log strain, so sand that was pulled apart compacts back to its
/// density without stress instead of resisting at its loosened volume (the spurious volume gain
/// of plain Drucker-Prager sand).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectedSand(pub Sand);

/// Per-particle state of [`CorrectedSand`]: the sand state plus the volume correction `v_c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectedSandState<const D: usize> {
    /// Elastic part of the deformation gradient.
    pub fe: Matrix<D>,
    /// Hardening state (accumulated plastic log-strain).
    pub q: Real,
    /// Log volume removed by plasticity and not yet recovered, `v_c >= 0`.
    pub vc: Real,
    /// Right singular vectors of `fe`, as in [`SandState::frame`].
    pub frame: Quat,
    /// The stress of `fe`, as in [`SandState::tau`] ([`CorrectedSand::state`] for a state
    /// built by hand).
    pub tau: SymTensor<D>,
}

impl CorrectedSand {
    /// The state of elastic part `fe`, hardening state `q` and volume correction `vc`, its
    /// stress computed as in [`Sand::state`].
    pub fn state<const D: usize>(&self, fe: Matrix<D>, q: Real, vc: Real) -> CorrectedSandState<D> {
        let s = self.0.state(fe, q);
        CorrectedSandState {
            fe,
            q,
            vc,
            frame: s.frame,
            tau: s.tau,
        }
    }

    /// The return mapping of trial singular values `trial_sigma` of a particle (or of a batch
    /// on lanes) with hardening state `q` and volume correction `vc`: the projected values with
    /// their log strains, the plastic strain increment, and the new volume correction
    /// `v_c + ln det F_E(trial) - ln det F_E` (the latter the sum of the projection's log
    /// strains), floored at 0 (Tampubolon 2017, volume correction).
    #[inline(always)]
    fn project<T: Lane, const D: usize>(
        &self,
        trial_sigma: &[T; D],
        q: T,
        vc: T,
        dt: Real,
    ) -> (Projected<T, D>, (T, T)) {
        let (p, dq) = self
            .0
            .project(trial_sigma, self.0.alpha_lanes::<T, D>(q), Some(vc), dt);
        let mut ln_trial = *trial_sigma;
        for l in &mut ln_trial {
            *l = l.abs().max(T::splat(1e-6)).ln();
        }
        let vc = (vc + lane_sum(&ln_trial) - lane_sum(&p.log)).max(T::splat(0.0));
        (p, (dq, vc))
    }
}

impl<const D: usize> Constitutive<D> for CorrectedSand {
    type State = CorrectedSandState<D>;
    const NAME: &'static str = "sand";

    fn density(&self) -> Real {
        self.0.density
    }

    fn wave_speed(&self) -> Real {
        <Sand as Constitutive<D>>::wave_speed(&self.0)
    }

    fn rest_state(&self) -> CorrectedSandState<D> {
        CorrectedSandState {
            fe: Matrix::<D>::identity(),
            q: 0.0,
            frame: FRAME_IDENTITY,
            vc: 0.0,
            tau: SymTensor::ZERO,
        }
    }

    /// The stress the return mapping kept, as [`Sand`]'s.
    #[inline(always)]
    fn kirchhoff(&self, s: &CorrectedSandState<D>) -> Matrix<D> {
        s.tau.matrix()
    }

    /// As [`Sand`]'s, of `F_E` only: the volume correction `v_c` enters no stress, so it
    /// stores no energy.
    fn energy_density(&self, s: &CorrectedSandState<D>) -> Real {
        self.0.energy_of(&s.fe) as Real
    }

    /// The kept stresses, on lanes.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[CorrectedSandState<D>; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        kept_stresses(s, n)
    }

    #[inline(always)]
    fn advance(&self, s: &mut CorrectedSandState<D>, grad_v: &Matrix<D>, dt: Real) {
        let (q, vc) = (s.q, s.vc);
        if let Some((dq, vc)) = return_map(s, (grad_v, dt), &self.0.lame, |trial_sigma| {
            self.project(trial_sigma, q, vc, dt)
        }) {
            s.vc = vc;
            s.q += dq;
        }
    }

    /// On lanes in 3D, as [`Sand`]'s.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [CorrectedSandState<D>; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        let (q, vc) = (field_lanes(s, n, |s| s.q), field_lanes(s, n, |s| s.vc));
        let (lanes, (dq, vc)) = return_map_lanes(s, (grad_v, dt, n), &self.0.lame, |sigma| {
            self.project(sigma, q, vc, dt)
        });
        apply_lanes(s, lanes, vc, |s, vc| s.vc = vc);
        apply_lanes(s, lanes, dq, |s, dq| s.q += dq);
    }

    fn volume_ratio(&self, s: &CorrectedSandState<D>) -> Real {
        det(&s.fe)
    }

    /// Of the elastic `F_E`.
    fn strain(&self, s: &CorrectedSandState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.fe)
    }

    #[inline(always)]
    fn check(&self, s: &CorrectedSandState<D>) -> Result<(), Failure> {
        admissible(
            finite(&s.fe) && s.q.is_finite() && s.vc.is_finite() && s.tau.is_finite(),
            det(&s.fe),
        )
    }
}

#[cfg(test)]
#[path = "sand_tests.rs"]
mod tests;
