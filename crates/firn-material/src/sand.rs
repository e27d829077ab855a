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
    /// `delta q`. Of a particle, or of a batch on lanes: the three cases are evaluated and the
    /// one that applies is selected, so each lane gets the bits of a real.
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
    /// on lanes) with hardening state `q` and volume correction `vc`: the projected values, the
    /// plastic strain increment, and the new volume correction `v_c + ln det F_E(trial) - ln
    /// det F_E`, floored at 0 (Tampubolon 2017, volume correction).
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
mod tests {
    use super::*;
    use firn_math::{SimdReal, Vector3};
    use proptest::prelude::*;

    /// Drucker-Prager yield function in log-strain space, apex at `tr(eps) = tip_trace`: <= 0
    /// inside or on the cone.
    fn yield_value(m: &Sand, sigma: &Vector3, alpha: Real) -> Real {
        let eps = sigma.map(|s| s.ln());
        let tr = eps.sum();
        let hat = eps.add_scalar(-tr / 3.0).norm();
        let k = (3.0 * m.lame.lambda + 2.0 * m.lame.mu) / (2.0 * m.lame.mu);
        hat + k * (tr - m.tip_trace::<3>()) * alpha
    }

    /// [`Sand::project`] of a vector of stretches, rate-independent, after checking that the
    /// log strains it returns are those of the projected stretches (to two rounding errors of
    /// an exponential and a logarithm).
    fn project(m: &Sand, sigma: &Vector3, alpha: Real) -> (Vector3, Real) {
        let (p, dq) = m.project(&(*sigma).into(), alpha, None, 1e-4);
        for (s, log) in p.sigma.iter().zip(&p.log) {
            let err = (s.ln() - log).abs();
            assert!(err <= 4.0 * Real::EPSILON * (1.0 + log.abs()), "{s} {log}");
        }
        (p.sigma.into(), dq)
    }

    /// Klar's sand, or a cohesive soil of cohesion `c` (Pa) and constant 30 degree friction.
    fn material(c: Real) -> Sand {
        if c == 0.0 {
            Sand::klar_2016()
        } else {
            Sand::new(3.537e5, 0.3, 1800.0, [30.0, 0.0, 0.0, 0.0], c).unwrap()
        }
    }

    proptest! {
        #[test]
        fn projected_states_lie_on_or_inside_the_cone(
            s0 in 0.5f32..1.5, s1 in 0.5f32..1.5, s2 in 0.5f32..1.5, q in 0.0f32..5.0,
            c in prop_oneof![Just(0.0f32), 1.0f32..2e4],
        ) {
            let m = material(c);
            let alpha = m.alpha::<3>(q);
            let tip = m.tip_trace::<3>();
            let sigma = Vector3::new(s0, s1, s2);
            let (p, dq) = project(&m, &sigma, alpha);
            prop_assert!(dq >= 0.0);
            prop_assert!(yield_value(&m, &p, alpha) <= 1e-4, "{p}");
            let tr: Real = sigma.map(|s| s.ln()).sum();
            if tr >= tip {
                // Expansion past the apex maps to the apex: the isotropic stress `c`.
                let apex = Vector3::repeat((tip / 3.0).exp());
                prop_assert!((p - apex).norm() < 1e-6);
                let tau = m.kirchhoff_of(&Matrix::<3>::from_diagonal(&p));
                // Within 0.1% of c, or the stress of one f32 rounding of the stretches (the
                // apex stretch `exp(tip / 3)` is 1 + 1e-6 for c = 1 Pa, so ~10% of it rounds
                // away).
                let rounding = (3.0 * m.lame.lambda + 2.0 * m.lame.mu) * 4.0 * Real::EPSILON;
                prop_assert!((tau.trace() / 3.0 - c).abs() <= 1e-3 * c + rounding, "{tau}");
            } else if yield_value(&m, &sigma, alpha) <= 0.0 {
                // An elastic state is untouched.
                prop_assert_eq!(p, sigma);
                prop_assert_eq!(dq, 0.0);
            } else {
                // A projected state lies on the surface and keeps its volume (log-trace).
                prop_assert!(yield_value(&m, &p, alpha).abs() < 1e-4);
                let trp: Real = p.map(|s| s.ln()).sum();
                prop_assert!((trp - tr).abs() < 1e-4);
            }
        }
    }

    /// `Sand::project` (and `CorrectedSand`'s) on lanes takes all three cases and selects:
    /// each lane must get the bits the real gives it, on batches that mix the cases (elastic,
    /// apex, cone surface, with and without mu(I) friction at positive and zero pressure),
    /// NaN and zero stretches.
    #[test]
    fn the_projection_on_lanes_gives_each_lane_the_bits_of_a_real() {
        let soil = material(5e3).with_inertial(Inertial::jop_2006(1e-3).unwrap());
        let plane = Sand {
            cone: Cone::PlaneStrain,
            ..Sand::klar_2016().with_inertial(Inertial::jop_2006(2e-4).unwrap())
        };
        let mut rng = 7u32;
        let mut next = || {
            rng = rng.wrapping_mul(1664525).wrapping_add(1013904223);
            (rng >> 8) as Real / (1 << 24) as Real
        };
        let mut cases = [0usize; 3];
        for m in [Sand::klar_2016(), material(5e3), soil, plane] {
            for round in 0..200 {
                let sigma: [[Real; SIMD_WIDTH]; 3] = std::array::from_fn(|_| {
                    std::array::from_fn(|_| 1.0 + 0.2 * (next() - 0.5) * (round % 4) as Real)
                });
                let mut sigma = sigma;
                if round == 7 {
                    sigma[1][3] = Real::NAN;
                    sigma[0][5] = 0.0;
                }
                let q: [Real; SIMD_WIDTH] = std::array::from_fn(|_| 2.0 * next());
                let vc: [Real; SIMD_WIDTH] =
                    std::array::from_fn(|l| 0.01 * next() * (l % 2) as Real);
                let lanes = sigma.map(SimdReal::new);
                let (q8, vc8) = (SimdReal::new(q), SimdReal::new(vc));
                let alpha = m.alpha_lanes::<_, 3>(q8);
                let (p, dq) = m.project(&lanes, alpha, Some(vc8), 1e-4);
                let (p0, dq0) = m.project(&lanes, alpha, None, 1e-4);
                let (pz, dqz) = m.project(&lanes, alpha, Some(SimdReal::ZERO), 1e-4);
                let words = |p: &Projected<SimdReal, 3>, dq| {
                    let mut w: Vec<SimdReal> = p.sigma.iter().chain(&p.log).copied().collect();
                    w.push(dq);
                    w
                };
                for (a, b) in words(&p0, dq0).iter().zip(&words(&pz, dqz)) {
                    let bits = |x: &SimdReal| x.to_array().map(Real::to_bits);
                    assert_eq!(bits(a), bits(b), "no correction against a zero one");
                }
                let (cp, (cdq, cvc)) = CorrectedSand(m).project(&lanes, q8, vc8, 1e-4);
                for l in 0..SIMD_WIDTH {
                    let one: [Real; 3] = std::array::from_fn(|i| sigma[i][l]);
                    let a = m.alpha::<3>(q[l]);
                    assert_eq!(alpha.to_array()[l].to_bits(), a.to_bits());
                    let (want, want_dq) = m.project(&one, a, Some(vc[l]), 1e-4);
                    let same = |got: &Projected<SimdReal, 3>, want: &Projected<Real, 3>| {
                        for (g, w) in [(&got.sigma, &want.sigma), (&got.log, &want.log)] {
                            let g: [Real; 3] = std::array::from_fn(|i| g[i].to_array()[l]);
                            assert_eq!(g.map(Real::to_bits), w.map(Real::to_bits), "lane {l}");
                        }
                    };
                    same(&p, &want);
                    assert_eq!(dq.to_array()[l].to_bits(), want_dq.to_bits());
                    let (want, (want_dq, want_vc)) =
                        CorrectedSand(m).project(&one, q[l], vc[l], 1e-4);
                    same(&cp, &want);
                    assert_eq!(cdq.to_array()[l].to_bits(), want_dq.to_bits());
                    assert_eq!(cvc.to_array()[l].to_bits(), want_vc.to_bits());
                    let tr: Real = one.iter().map(|s| s.ln() + vc[l] / 3.0).sum();
                    if tr >= m.tip_trace::<3>() {
                        cases[1] += 1;
                    } else if want_dq == 0.0 {
                        cases[0] += 1;
                    } else {
                        cases[2] += 1;
                    }
                }
            }
        }
        // Each case was taken by many lanes.
        assert!(cases.iter().all(|c| *c > 100), "{cases:?}");
    }

    proptest! {
        #[test]
        fn inertial_friction_solves_its_rate_equation_and_only_brakes(
            dgamma0 in 1e-7f32..1e-2, c in 1e-4f32..1e-2, p in 1.0f32..1e5,
            dt in 1e-6f32..1e-3, d in 1e-4f32..1e-2,
        ) {
            let r = Inertial::jop_2006(d).unwrap();
            let x = r.plastic_shear::<Real, 3>(dgamma0, c, p, 2200.0, dt);
            // 0 < x <= dgamma0: rate dependence only adds friction.
            prop_assert!(x > 0.0 && x <= dgamma0, "{x} vs {dgamma0}");
            // x is the root of x = dgamma0 - c delta_alpha I / (i0 + I), I = k x.
            let k = (2.0f32).sqrt() * d / (dt * (p / 2200.0).sqrt());
            let i = k * x;
            let rhs = dgamma0 - c * (2.0f32).sqrt() * r.delta_mu / 3.0 * i / (r.i0 + i);
            prop_assert!((x - rhs).abs() <= 1e-4 * dgamma0, "{x} vs {rhs}");
        }
    }

    #[test]
    fn inertial_friction_vanishes_for_slow_flow_and_saturates_for_fast() {
        let r = Inertial::jop_2006(5e-4).unwrap();
        let (dgamma0, c, p) = (1e-3, 1e-3, 100.0);
        // A very long step means a slow shear rate: Klar's increment.
        let slow = r.plastic_shear::<Real, 2>(dgamma0, c, p, 2200.0, 1e6);
        assert!((slow - dgamma0).abs() < 1e-6 * dgamma0);
        // A very short step: the friction rises by the whole delta_mu.
        let fast = r.plastic_shear::<Real, 2>(dgamma0, c, p, 2200.0, 1e-12);
        let full = dgamma0 - c * (2.0f32).sqrt() * r.delta_mu / 2.0;
        assert!((fast - full).abs() < 1e-3 * dgamma0, "{fast} vs {full}");
        assert!(Inertial::new(-1e-3, 0.26, 0.279).is_err());
        assert!(Inertial::new(1e-3, f32::NAN, 0.279).is_err());
        assert!(Inertial::new(1e-3, 0.26, 0.0).is_err());
    }

    /// Shear stress over mean pressure, `|tau_xy| / p`, and over the normal stress on the shear
    /// plane, `|tau_xy| / -tau_yy`, after shearing a pre-compressed point of `m` by
    /// `u_x = gamma y` up to `gamma = 2`.
    fn steady_shear_ratio<const D: usize>(m: &Sand) -> (Real, Real) {
        let mut s = m.state::<D>(Matrix::<D>::identity() * 0.99, 0.0);
        let mut grad_v = Matrix::<D>::zeros();
        grad_v[(0, 1)] = 1.0;
        for _ in 0..2000 {
            m.advance(&mut s, &grad_v, 1e-3);
        }
        let tau = m.kirchhoff(&s);
        let p = -tau.trace() / D as Real;
        (tau[(0, 1)].abs() / p, tau[(0, 1)].abs() / -tau[(1, 1)])
    }

    #[test]
    fn steady_simple_shear_mobilises_the_flow_friction() {
        // Davis 1968: non-dilatant flow along dev tau makes the deviator pure shear, so the
        // shear plane carries s / p = D alpha / sqrt(2), not the Mohr-Coulomb tan(phi).
        let m = Sand {
            hardening: [35.0, 0.0, 0.0, 0.0],
            ..Sand::klar_2016()
        };
        for (d, (over_p, over_n), f) in [
            (2, steady_shear_ratio::<2>(&m), m.flow_friction::<2>(0.0)),
            (3, steady_shear_ratio::<3>(&m), m.flow_friction::<3>(0.0)),
        ] {
            assert!((over_p - f).abs() < 0.005 * f, "{d}D: {over_p} vs {f}");
            // The finite elastic shear strain (about p / mu) tilts the principal axes a little
            // and raises tau_yy above p: the shear plane sees up to 5% less (3D: 0.783).
            assert!(
                over_n <= over_p && over_n > 0.95 * f,
                "{d}D: {over_n} vs {f}"
            );
        }
    }

    #[test]
    fn cohesive_soil_carries_tension_that_sand_does_not() {
        let soil = material(5e3);
        let sand = material(0.0);
        // A small isotropic stretch below the apex is elastic for soil: tensile stress.
        let stretch = Vector3::repeat(1.0 + 0.5 * soil.tip_trace::<3>() / 3.0);
        let (p, dq) = project(&soil, &stretch, soil.alpha::<3>(0.0));
        assert_eq!((p, dq), (stretch, 0.0));
        assert!(soil.kirchhoff_of(&Matrix::<3>::from_diagonal(&p))[(0, 0)] > 0.0);
        let (p, _) = project(&sand, &stretch, sand.alpha::<3>(0.0));
        assert_eq!(p, Vector3::repeat(1.0));
        // A purely volumetric compression is elastic (case I), not sent to the apex.
        let squeeze = Vector3::repeat(0.99);
        assert_eq!(
            project(&sand, &squeeze, sand.alpha::<3>(0.0)),
            (squeeze, 0.0)
        );
    }

    /// Expand isotropically by `ln(1 + r dt)` per step for `n` steps, then compress back exactly:
    /// the total deformation returns to `I` after each cycle. Returns `ln det F_E` at the end.
    fn cycle<M: Constitutive<2>>(m: &M, s: &mut M::State, cycles: usize) -> Real {
        let (dt, r, n) = (1e-3, 10.0, 20);
        let expand = Matrix::<2>::identity() * r;
        // (1 - r' dt) = 1 / (1 + r dt): the exact inverse step.
        let compress = Matrix::<2>::identity() * (-r / (1.0 + r * dt));
        for _ in 0..cycles {
            for _ in 0..n {
                m.advance(s, &expand, dt);
            }
            for _ in 0..n {
                m.advance(s, &compress, dt);
            }
        }
        m.volume_ratio(s).ln()
    }

    #[test]
    fn volume_correction_undoes_the_volume_gain_of_expansion_to_the_tip() {
        let sand = Sand::klar_2016();
        // Each cycle stretches by 2 * 20 ln(1.01) = 0.40 in log volume.
        let pulled: Real = 2.0 * 20.0 * (1.01 as Real).ln();
        let mut plain = <Sand as Constitutive<2>>::rest_state(&sand);
        let mut corrected = <CorrectedSand as Constitutive<2>>::rest_state(&CorrectedSand(sand));
        for cycles in 1..=3 {
            let lp = cycle(&sand, &mut plain, 1);
            let lc = cycle(&CorrectedSand(sand), &mut corrected, 1);
            // Plain sand forgets the expansion: back at its initial volume it is compressed by
            // all of it (ln det F_E = -0.40), i.e. its stress-free volume grew by e^0.40.
            assert!(
                (lp + pulled).abs() < 1e-3,
                "cycle {cycles}: plain ln J_E = {lp}"
            );
            // Corrected sand is back at rest, stress free, with nothing left to recover.
            assert!(lc.abs() < 1e-4, "cycle {cycles}: corrected ln J_E = {lc}");
            assert!(corrected.vc.abs() < 1e-4, "vc = {}", corrected.vc);
            let tau =
                <CorrectedSand as Constitutive<2>>::kirchhoff(&CorrectedSand(sand), &corrected);
            assert!(tau.norm() < 1e-3 * sand.lame.mu, "{tau}");
        }
    }

    #[test]
    fn negative_cohesion_is_refused() {
        let e = Sand::new(3.537e5, 0.3, 1800.0, [30.0, 0.0, 0.0, 0.0], -1.0).unwrap_err();
        assert!(matches!(
            e,
            MaterialError::OutOfRange {
                name: "cohesion",
                ..
            }
        ));
    }

    #[test]
    fn friction_coefficient_and_hardening_follow_the_paper() {
        let m = Sand::klar_2016();
        // q = 0: phi = h0 - h3 = 25 degrees.
        assert!((m.friction_angle(0.0).to_degrees() - 25.0).abs() < 1e-4);
        // q -> infinity: phi -> h0 = 35 degrees.
        assert!((m.friction_angle(100.0).to_degrees() - 35.0).abs() < 1e-3);
        let s = 25f32.to_radians().sin();
        let expect = (2.0f32 / 3.0).sqrt() * 2.0 * s / (3.0 - s);
        assert!((m.alpha::<2>(0.0) - expect).abs() < 1e-6);
        assert_eq!(m.alpha::<2>(0.0), m.alpha::<3>(0.0));
    }

    #[test]
    fn the_plane_strain_cone_flows_alike_in_2d_and_3d() {
        let m = Sand {
            hardening: [35.0, 0.0, 0.0, 0.0],
            cone: Cone::PlaneStrain,
            ..Sand::klar_2016()
        };
        let s = 35f32.to_radians().sin();
        // In 2D the cone is Mohr-Coulomb of angle phi: sin(phi_2D) = sqrt(2) alpha.
        assert!(((2.0f32).sqrt() * m.alpha::<2>(0.0) - s).abs() < 1e-6);
        // Flow friction sin(phi) in both dimensions, from the formula and from shearing a point.
        for (d, f, (over_p, _)) in [
            (2, m.flow_friction::<2>(0.0), steady_shear_ratio::<2>(&m)),
            (3, m.flow_friction::<3>(0.0), steady_shear_ratio::<3>(&m)),
        ] {
            assert!((f - s).abs() < 1e-6, "{d}D: {f} vs {s}");
            assert!((over_p - s).abs() < 0.005 * s, "{d}D: {over_p} vs {s}");
        }
    }

    #[test]
    fn sand_resists_compression_but_not_tension() {
        let m = Sand::klar_2016();
        let compressed = Matrix::<3>::from_diagonal(&Vector3::new(0.99, 0.99, 0.99));
        let tau = m.kirchhoff_of(&compressed);
        assert!(tau[(0, 0)] < 0.0);
        let mut s = <Sand as Constitutive<3>>::rest_state(&m);
        let stretch = Matrix::<3>::from_diagonal(&Vector3::new(10.0, 0.0, 0.0));
        <Sand as Constitutive<3>>::advance(&m, &mut s, &stretch, 1e-3);
        assert!(
            (s.fe - Matrix::<3>::identity()).norm() < 1e-5,
            "pulled sand falls apart"
        );
        assert!(s.q > 0.0);
    }
}
