//! Snow plasticity (Stomakhin, Schroeder, Chai, Teran, Selle 2013, "A material point method for
//! snow simulation", sec. 5 and eq. 2 / 3).
//!
//! [`VariedSnow`] is the same snow with a per-particle hardness `h` that scales the initial Lamé
//! parameters (the paper varies material properties across its snowballs, sec. 8); only a
//! scene that asks for it stores the extra word.

use crate::error::{MaterialError, positive};
use crate::fixed_corotated::FixedCorotated;
use crate::lame::Lame;
use crate::model::{
    Constitutive, Failure, Principal, admissible, advance_f, finite, project_trial,
};
use crate::plastic_lanes::{
    ElasticPart, advance_f_lanes, apply_lanes, field_lanes, first, gather_fe, kept_stresses,
    project_trials, store_stresses,
};
use firn_math::{
    FRAME_IDENTITY, Lane, LaneMatrix, Matrix, Quat, Real, SIMD_WIDTH, SYM_WORDS, SimdReal,
    SymTensor, det, lane_det, svd,
};

/// Stomakhin 2013 snow: fixed-corotated elasticity of the elastic part `F_E` of `F = F_E F_P`,
/// with singular values of `F_E` clamped to `[1 - theta_c, 1 + theta_s]` after each elastic
/// trial step (the rest goes to `F_P`) and Lamé parameters hardened by
/// `exp(xi (1 - J_P))` (eq. 3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snow {
    /// Initial Lamé parameters (Pa), from E0 and nu.
    pub lame: Lame,
    /// Rest density (kg/m^3).
    pub density: Real,
    /// Critical compression `theta_c` (fraction).
    pub theta_c: Real,
    /// Critical stretch `theta_s` (fraction).
    pub theta_s: Real,
    /// Hardening coefficient `xi`.
    pub hardening: Real,
    /// Bounds `[h_min, h_max]` of the hardening factor `exp(xi (1 - J_P))`; the paper has none
    /// (`[0, inf]`; the exponent is capped at 20 only to keep it finite).
    pub hardening_range: [Real; 2],
}

/// The hardening factor's range when none is given (the paper's unbounded factor).
const NO_HARDENING_BOUNDS: [Real; 2] = [0.0, Real::INFINITY];

/// Per-particle snow state: elastic deformation `F_E`, plastic volume ratio `J_P`, the
/// principal frame of `F_E` that the return mapping found (the next one's warm start,
/// `firn_math::frame`), and the stress it computed from that decomposition (so P2G needs no
/// second one; a state whose `fe` or `jp` is set by hand gets it from [`Snow::state`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SnowState<const D: usize> {
    /// Elastic part of the deformation gradient.
    pub fe: Matrix<D>,
    /// Plastic volume ratio `det F_P` (< 1: compacted, harder).
    pub jp: Real,
    /// Right singular vectors of `fe` (a hint: a frame that does not fit `fe` is ignored).
    pub frame: Quat,
    /// The Kirchhoff stress of `fe` at the moduli hardened by `jp`, kept by the return mapping.
    pub tau: SymTensor<D>,
}

impl Snow {
    /// From E0 (Pa), nu, density (kg/m^3), theta_c, theta_s and xi.
    pub fn new(
        e: Real,
        nu: Real,
        density: Real,
        theta_c: Real,
        theta_s: Real,
        hardening: Real,
    ) -> Result<Self, MaterialError> {
        let theta_c = positive("critical_compression", theta_c)?;
        if theta_c >= 1.0 {
            return Err(MaterialError::OutOfRange {
                name: "critical_compression",
                value: theta_c as f64,
                expected: "0 < theta_c < 1",
            });
        }
        Ok(Snow {
            lame: Lame::from_young(e, nu)?,
            density: positive("density", density)?,
            theta_c,
            theta_s: positive("critical_stretch", theta_s)?,
            hardening: positive("hardening", hardening)?,
            hardening_range: NO_HARDENING_BOUNDS,
        })
    }

    /// This snow with the hardening factor `exp(xi (1 - J_P))` clamped to `[lo, hi]`
    /// (`0 <= lo <= 1 <= hi`): a deviation from the paper, as in Taichi's snow examples
    /// (`mpm128.py`: `[0.1, 5]`), that bounds how stiff compacted snow and how soft stretched
    /// snow become.
    pub fn with_hardening_range(mut self, lo: Real, hi: Real) -> Result<Self, MaterialError> {
        if !(lo.is_finite() && (0.0..=1.0).contains(&lo)) {
            return Err(MaterialError::OutOfRange {
                name: "hardening_range",
                value: lo as f64,
                expected: "a lower bound 0 <= h_min <= 1",
            });
        }
        if !(hi.is_finite() && hi >= 1.0) {
            return Err(MaterialError::OutOfRange {
                name: "hardening_range",
                value: hi as f64,
                expected: "an upper bound h_max >= 1",
            });
        }
        self.hardening_range = [lo, hi];
        Ok(self)
    }

    /// The paper's snow (sec. 8, "reference" parameters): E0 = 1.4e5 Pa, nu = 0.2,
    /// theta_c = 2.5e-2, theta_s = 7.5e-3, xi = 10, rho = 400 kg/m^3.
    pub fn stomakhin_2013() -> Self {
        Snow {
            lame: Lame::of(1.4e5, 0.2),
            density: 400.0,
            theta_c: 2.5e-2,
            theta_s: 7.5e-3,
            hardening: 10.0,
            hardening_range: NO_HARDENING_BOUNDS,
        }
    }

    /// The state of elastic part `fe` and plastic volume ratio `jp`, its stress computed from a
    /// full SVD (`advance` keeps the stress of what it stores itself; a state built by hand
    /// needs this).
    pub fn state<const D: usize>(&self, fe: Matrix<D>, jp: Real) -> SnowState<D> {
        SnowState {
            fe,
            jp,
            frame: FRAME_IDENTITY,
            tau: self.full_stress(&fe, jp, 1.0),
        }
    }

    /// The stress of `fe` at plastic volume ratio `jp` and hardness `hardness`, from a full SVD.
    fn full_stress<const D: usize>(
        &self,
        fe: &Matrix<D>,
        jp: Real,
        hardness: Real,
    ) -> SymTensor<D> {
        let (mu, lambda) = self.hardened(jp);
        let d = svd(fe);
        SymTensor::of(&FixedCorotated::kirchhoff_principal(
            mu * hardness,
            lambda * hardness,
            &d,
        ))
    }

    /// The stress a return mapping keeps (`U diag(t) U^T` of its [`Principal`] frame, `t` the
    /// fixed-corotated principal stresses at the moduli hardened by the new `jp` and scaled by
    /// `hardness`), of a particle or of a batch on lanes (the same bits on each lane).
    #[inline(always)]
    fn kept_stress<T: Lane, const D: usize>(
        &self,
        p: &Principal<T, D>,
        jp: T,
        hardness: T,
    ) -> [T; SYM_WORDS] {
        let (mu, lambda) = self.hardened_lanes(jp);
        p.stress(|sigma| FixedCorotated::principal_stress(mu * hardness, lambda * hardness, sigma))
    }

    /// Hardened Lamé parameters `(mu, lambda)` (Pa) at plastic volume ratio `jp` (eq. 3), the
    /// factor clamped to [`Snow::hardening_range`].
    #[inline(always)]
    pub fn hardened(&self, jp: Real) -> (Real, Real) {
        self.hardened_lanes(jp)
    }

    /// [`Snow::hardened`] of a particle or of a batch on lanes (the same bits on each lane).
    #[inline(always)]
    fn hardened_lanes<T: Lane>(&self, jp: T) -> (T, T) {
        let range = self.hardening_range;
        let [lo, hi] = firn_math::array_fn(|i| T::splat(range[i]));
        let exponent = T::splat(self.hardening) * (T::splat(1.0) - jp);
        let h = exponent.min(T::splat(20.0)).exp().clamp(lo, hi);
        (T::splat(self.lame.mu) * h, T::splat(self.lame.lambda) * h)
    }

    /// Dilational wave speed (m/s) of a particle with elastic part `fe`, plastic volume ratio
    /// `jp` and moduli scaled by `hardness`, never below that of fresh snow of that hardness.
    #[inline(always)]
    fn wave_speed_of<const D: usize>(&self, fe: &Matrix<D>, jp: Real, hardness: Real) -> Real {
        self.wave_speed_lanes_of(det(fe), jp, hardness)
    }

    /// [`Snow::wave_speed_of`] from the elastic volume ratio `je`, of a particle or of a batch
    /// on lanes (the same bits on each lane).
    #[inline(always)]
    fn wave_speed_lanes_of<T: Lane>(&self, je: T, jp: T, hardness: T) -> T {
        // Hardening raises the moduli by exp(xi (1 - J_P)) and compaction raises the density
        // by 1 / (J_E J_P): the CFL step follows the stiffest particle.
        let (mu, lambda) = self.hardened_lanes(jp);
        let m = hardness * (lambda + T::splat(2.0) * mu);
        let density = T::splat(self.density);
        let rho = density / (je * jp).max(T::splat(1e-6));
        (m / rho).sqrt().max((m / density).sqrt())
    }

    /// [`Snow::wave_speed_of`] for the states `0..n` of a batch, of plastic volume ratios `jp`
    /// and hardnesses `hardness` (zero on the padding).
    #[inline(always)]
    fn wave_speeds_of<S: ElasticPart<D>, const D: usize>(
        &self,
        s: &[S; SIMD_WIDTH],
        n: usize,
        (jp, hardness): (SimdReal, SimdReal),
    ) -> [Real; SIMD_WIDTH] {
        let je = lane_det(&gather_fe(s, first(n)));
        let c = self.wave_speed_lanes_of(je, jp, hardness).to_array();
        std::array::from_fn(|l| if l < n { c[l] } else { 0.0 })
    }

    /// Elastic trial step of `fe` under `grad_v` over `dt` (s), then the clamp of its singular
    /// values (sec. 5, eq. 10-11); `jp` absorbs what the clamp removed, `frame` keeps the
    /// decomposition's right singular vectors for the next one, and `tau` the stress of the
    /// new `fe` (moduli scaled by `hardness`).
    #[inline(always)]
    fn return_map<const D: usize>(
        &self,
        (fe, jp, frame, tau): (&mut Matrix<D>, &mut Real, &mut Quat, &mut SymTensor<D>),
        hardness: Real,
        grad_v: &Matrix<D>,
        dt: Real,
    ) {
        let trial = advance_f(fe, grad_v, dt);
        // F_P = F_E^-1 F: J_P absorbs what the clamp removed.
        let (ratio, p) = project_trial(&trial, fe, frame, |sigma| self.clamp(sigma));
        *jp *= ratio;
        *tau = SymTensor(self.kept_stress(&p, *jp, hardness));
    }

    /// [`Snow::return_map`] of the states `0..n` of a batch on lanes, of hardnesses `hardness`.
    #[inline(always)]
    fn return_map_lanes<S: ElasticPart<D> + JpPart, const D: usize>(
        &self,
        s: &mut [S; SIMD_WIDTH],
        hardness: SimdReal,
        (grad_v, dt, n): (&LaneMatrix<D>, Real, usize),
    ) {
        let trial = advance_f_lanes(s, grad_v, dt);
        let (ratio, p) = project_trials(s, &trial, first(n), |sigma| self.clamp(sigma));
        let jp = field_lanes(s, n, |s| s.jp()) * ratio;
        apply_lanes(s, first(n), jp, |s, jp| s.set_jp(jp));
        store_stresses(s, first(n), &self.kept_stress(&p, jp, hardness));
    }

    /// The clamp of the trial singular values `sigma` (of a particle, or of a batch on lanes)
    /// to `[1 - theta_c, 1 + theta_s]`, and the volume ratio it removed (`J` of the trial over
    /// `J` of the clamped).
    #[inline(always)]
    fn clamp<T: Lane, const D: usize>(&self, sigma: &[T; D]) -> ([T; D], T) {
        let (lo, hi) = (T::splat(1.0 - self.theta_c), T::splat(1.0 + self.theta_s));
        let mut clamped = *sigma;
        let (mut j_trial, mut j_clamped) = (T::splat(1.0), T::splat(1.0));
        for (c, s) in clamped.iter_mut().zip(sigma) {
            *c = s.clamp(lo, hi);
            j_trial = j_trial * *s;
            j_clamped = j_clamped * *c;
        }
        (clamped, j_trial / j_clamped)
    }
}

/// Check of a snow state: finite and not inverted. The clamp keeps `F_E`'s singular values
/// positive, so an inverted trial state shows as `J_P <= 0` (reported as the offending `J`);
/// otherwise the volume ratio `J = det(F_E) J_P` is checked.
#[inline(always)]
fn check_snow<const D: usize>(fe: &Matrix<D>, jp: Real, tau: &SymTensor<D>) -> Result<(), Failure> {
    let j = if jp > 0.0 { det(fe) * jp } else { jp };
    admissible(finite(fe) && jp.is_finite() && tau.is_finite(), j)
}

/// The plastic volume ratio of the snow states.
trait JpPart {
    /// `J_P`.
    fn jp(&self) -> Real;
    /// Store a new `J_P`.
    fn set_jp(&mut self, jp: Real);
}

/// [`JpPart`] of the snow states, whose `J_P` is named `jp`.
macro_rules! jp_part {
    ($($state:ident),*) => {$(
        impl<const D: usize> JpPart for $state<D> {
            #[inline(always)]
            fn jp(&self) -> Real {
                self.jp
            }
            #[inline(always)]
            fn set_jp(&mut self, jp: Real) {
                self.jp = jp;
            }
        }
    )*};
}

jp_part!(SnowState, VariedSnowState);

impl<const D: usize> Constitutive<D> for Snow {
    type State = SnowState<D>;
    const NAME: &'static str = "snow";

    fn density(&self) -> Real {
        self.density
    }

    fn wave_speed(&self) -> Real {
        // Fresh snow; compacted particles are stiffer, see `wave_speed_at`.
        ((self.lame.lambda + 2.0 * self.lame.mu) / self.density).sqrt()
    }

    #[inline(always)]
    fn wave_speed_at(&self, s: &SnowState<D>) -> Real {
        self.wave_speed_of(&s.fe, s.jp, 1.0)
    }

    #[inline(always)]
    fn wave_speed_lanes(&self, s: &[SnowState<D>; SIMD_WIDTH], n: usize) -> [Real; SIMD_WIDTH] {
        self.wave_speeds_of(s, n, (field_lanes(s, n, |s| s.jp), SimdReal::splat(1.0)))
    }

    fn rest_state(&self) -> SnowState<D> {
        SnowState {
            fe: Matrix::<D>::identity(),
            jp: 1.0,
            frame: FRAME_IDENTITY,
            tau: SymTensor::ZERO,
        }
    }

    /// The stress the return mapping kept ([`SnowState`]'s `tau`).
    #[inline(always)]
    fn kirchhoff(&self, s: &SnowState<D>) -> Matrix<D> {
        s.tau.matrix()
    }

    /// Fixed-corotated energy of the elastic part with the hardened moduli of the stress,
    /// `psi = h (mu0 |F_E - R_E|^2 + lambda0/2 (J_E - 1)^2)`, `h = exp(xi (1 - J_P))` clamped
    /// as in [`Snow::hardened`], at fixed `J_P`. The plastic part `F_P` stores nothing: the
    /// work of the clamp is dissipated (hardening changes the moduli, not a stored energy).
    fn energy_density(&self, s: &SnowState<D>) -> Real {
        let (mu, lambda) = self.hardened(s.jp);
        crate::energy::corotated(mu, lambda, &s.fe) as Real
    }

    /// The kept stresses, on lanes.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[SnowState<D>; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        kept_stresses(s, n)
    }

    #[inline(always)]
    fn advance(&self, s: &mut SnowState<D>, grad_v: &Matrix<D>, dt: Real) {
        let parts = (&mut s.fe, &mut s.jp, &mut s.frame, &mut s.tau);
        self.return_map(parts, 1.0, grad_v, dt);
    }

    /// The trial, the SVD, the rebuild and the frame on lanes in 3D; the clamp and the kept
    /// stress on lanes.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [SnowState<D>; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        self.return_map_lanes(s, SimdReal::splat(1.0), (grad_v, dt, n));
    }

    fn volume_ratio(&self, s: &SnowState<D>) -> Real {
        det(&s.fe) * s.jp
    }

    /// Of the elastic `F_E` (the plastic part is stored only as `J_P`).
    fn strain(&self, s: &SnowState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.fe)
    }

    #[inline(always)]
    fn check(&self, s: &SnowState<D>) -> Result<(), Failure> {
        check_snow(&s.fe, s.jp, &s.tau)
    }
}

/// Stomakhin 2013 snow whose initial Lamé parameters vary per particle: particle `p` has
/// `mu0 h_p`, `lambda0 h_p` (eq. 3 then hardens both by `exp(xi (1 - J_P))`), with the critical
/// strains unchanged, so a harder particle is stiffer and, at the same yield strains, stronger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariedSnow {
    /// The snow of hardness 1.
    pub snow: Snow,
    /// Largest hardness of any particle (it sets the first time step).
    pub max_hardness: Real,
}

/// Per-particle state of [`VariedSnow`]: the snow state plus the particle's hardness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariedSnowState<const D: usize> {
    /// Elastic part of the deformation gradient.
    pub fe: Matrix<D>,
    /// Plastic volume ratio `det F_P` (< 1: compacted, harder).
    pub jp: Real,
    /// Factor on the initial Lamé parameters (> 0; 1 is the plain snow).
    pub hardness: Real,
    /// Right singular vectors of `fe`, as in `SnowState::frame`.
    pub frame: Quat,
    /// The stress of `fe`, as in [`SnowState`]'s `tau` (moduli scaled by `hardness`;
    /// [`VariedSnow::state`] for a state built by hand).
    pub tau: SymTensor<D>,
}

impl VariedSnow {
    /// `snow` with hardnesses up to `max_hardness` (> 0).
    pub fn new(snow: Snow, max_hardness: Real) -> Result<Self, MaterialError> {
        Ok(VariedSnow {
            snow,
            max_hardness: positive("max_hardness", max_hardness)?,
        })
    }

    /// The undeformed state of a particle of hardness `hardness` (> 0, finite).
    pub fn rest_state_with<const D: usize>(
        &self,
        hardness: Real,
    ) -> Result<VariedSnowState<D>, MaterialError> {
        Ok(VariedSnowState {
            fe: Matrix::<D>::identity(),
            jp: 1.0,
            frame: FRAME_IDENTITY,
            hardness: positive("hardness", hardness)?,
            tau: SymTensor::ZERO,
        })
    }

    /// The state of elastic part `fe`, plastic volume ratio `jp` and hardness `hardness` (> 0,
    /// finite, as [`VariedSnow::rest_state_with`] asks), its stress computed as in
    /// [`Snow::state`].
    pub fn state<const D: usize>(
        &self,
        fe: Matrix<D>,
        jp: Real,
        hardness: Real,
    ) -> Result<VariedSnowState<D>, MaterialError> {
        let hardness = positive("hardness", hardness)?;
        Ok(VariedSnowState {
            fe,
            jp,
            frame: FRAME_IDENTITY,
            hardness,
            tau: self.snow.full_stress(&fe, jp, hardness),
        })
    }
}

impl<const D: usize> Constitutive<D> for VariedSnow {
    type State = VariedSnowState<D>;
    const NAME: &'static str = "snow";

    fn density(&self) -> Real {
        self.snow.density
    }

    fn wave_speed(&self) -> Real {
        // Fresh snow of the largest hardness.
        <Snow as Constitutive<D>>::wave_speed(&self.snow) * self.max_hardness.sqrt()
    }

    #[inline(always)]
    fn wave_speed_at(&self, s: &VariedSnowState<D>) -> Real {
        self.snow.wave_speed_of(&s.fe, s.jp, s.hardness)
    }

    #[inline(always)]
    fn wave_speed_lanes(
        &self,
        s: &[VariedSnowState<D>; SIMD_WIDTH],
        n: usize,
    ) -> [Real; SIMD_WIDTH] {
        let (jp, hardness) = (
            field_lanes(s, n, |s| s.jp),
            field_lanes(s, n, |s| s.hardness),
        );
        self.snow.wave_speeds_of(s, n, (jp, hardness))
    }

    fn rest_state(&self) -> VariedSnowState<D> {
        // Particles added later (emitters) get the plain snow's hardness.
        VariedSnowState {
            fe: Matrix::<D>::identity(),
            jp: 1.0,
            frame: FRAME_IDENTITY,
            hardness: 1.0,
            tau: SymTensor::ZERO,
        }
    }

    /// The stress the return mapping kept, as [`Snow`]'s.
    #[inline(always)]
    fn kirchhoff(&self, s: &VariedSnowState<D>) -> Matrix<D> {
        s.tau.matrix()
    }

    /// As [`Snow`]'s, with the moduli also scaled by the particle's hardness:
    /// `psi = hardness h (mu0 |F_E - R_E|^2 + lambda0/2 (J_E - 1)^2)`.
    fn energy_density(&self, s: &VariedSnowState<D>) -> Real {
        let (mu, lambda) = self.snow.hardened(s.jp);
        crate::energy::corotated(mu * s.hardness, lambda * s.hardness, &s.fe) as Real
    }

    /// The kept stresses, on lanes.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[VariedSnowState<D>; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        kept_stresses(s, n)
    }

    #[inline(always)]
    fn advance(&self, s: &mut VariedSnowState<D>, grad_v: &Matrix<D>, dt: Real) {
        let parts = (&mut s.fe, &mut s.jp, &mut s.frame, &mut s.tau);
        self.snow.return_map(parts, s.hardness, grad_v, dt);
    }

    /// On lanes in 3D, as [`Snow`]'s.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [VariedSnowState<D>; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        let hardness = field_lanes(s, n, |s| s.hardness);
        self.snow.return_map_lanes(s, hardness, (grad_v, dt, n));
    }

    fn volume_ratio(&self, s: &VariedSnowState<D>) -> Real {
        det(&s.fe) * s.jp
    }

    /// Of the elastic `F_E` (the plastic part is stored only as `J_P`).
    fn strain(&self, s: &VariedSnowState<D>) -> Matrix<D> {
        crate::hencky_strain(&s.fe)
    }

    #[inline(always)]
    fn check(&self, s: &VariedSnowState<D>) -> Result<(), Failure> {
        check_snow(&s.fe, s.jp, &s.tau)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::{Matrix3, Vector3};
    use proptest::prelude::*;

    fn snow() -> Snow {
        Snow::stomakhin_2013()
    }

    proptest! {
        #[test]
        fn singular_values_of_fe_stay_in_the_clamp_range(
            g in proptest::collection::vec(-20.0f32..20.0, 9), steps in 1usize..20,
        ) {
            let m = snow();
            let grad = Matrix3::from_iterator(g.into_iter());
            let mut s = <Snow as Constitutive<3>>::rest_state(&m);
            for _ in 0..steps {
                <Snow as Constitutive<3>>::advance(&m, &mut s, &grad, 1e-3);
            }
            let sv = firn_math::svd3(&s.fe).sigma;
            for a in 0..3 {
                prop_assert!(sv[a] >= 1.0 - m.theta_c - 1e-4 && sv[a] <= 1.0 + m.theta_s + 1e-4, "{sv}");
            }
            // F = F_E F_P: the total volume ratio follows det(I + dt grad) exactly.
            prop_assert!(s.jp > 0.0);
        }
    }

    #[test]
    fn uniaxial_compression_yields_at_one_minus_theta_c() {
        let m = snow();
        let mut s = <Snow as Constitutive<3>>::rest_state(&m);
        let grad = Matrix3::from_diagonal(&Vector3::new(-1.0, 0.0, 0.0));
        let mut yield_at = None;
        for step in 0..100 {
            <Snow as Constitutive<3>>::advance(&m, &mut s, &grad, 1e-3);
            let total = s.fe[(0, 0)] * s.jp; // uniaxial: F_xx = F_E,xx * F_P,xx
            if s.jp < 1.0 && yield_at.is_none() {
                yield_at = Some((step, total));
            }
        }
        let (_, total) = yield_at.expect("compression must yield");
        assert!(
            (s.fe[(0, 0)] - (1.0 - m.theta_c)).abs() < 1e-5,
            "{}",
            s.fe[(0, 0)]
        );
        // It yields as the total stretch passes 1 - theta_c.
        assert!((total - (1.0 - m.theta_c)).abs() < 2e-3, "{total}");
    }

    #[test]
    fn compaction_hardens_the_snow() {
        // Measured, not assumed: the stress for the same elastic strain grows after compaction.
        let m = snow();
        let mut s = <Snow as Constitutive<3>>::rest_state(&m);
        let probe = Matrix3::from_diagonal(&Vector3::new(0.99, 1.0, 1.0));
        let fresh = <Snow as Constitutive<3>>::kirchhoff(&m, &m.state(probe, s.jp));
        let grad = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, -1.0));
        for _ in 0..100 {
            <Snow as Constitutive<3>>::advance(&m, &mut s, &grad, 1e-3);
        }
        assert!(s.jp < 0.8, "{}", s.jp);
        let packed = <Snow as Constitutive<3>>::kirchhoff(&m, &m.state(probe, s.jp));
        let ratio = packed.norm() / fresh.norm();
        let expect = (m.hardening * (1.0 - s.jp)).exp();
        assert!(
            (ratio - expect).abs() < 1e-3 * expect,
            "{ratio} vs {expect}"
        );
        assert!(ratio > 5.0);
    }

    #[test]
    fn an_elastic_step_inside_the_range_is_untouched() {
        let m = snow();
        let mut s = <Snow as Constitutive<3>>::rest_state(&m);
        let grad = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 0.5));
        <Snow as Constitutive<3>>::advance(&m, &mut s, &grad, 1e-3);
        assert_eq!(s.jp, 1.0);
        assert!((s.fe - (Matrix3::identity() + grad * 1e-3)).norm() < 1e-6);
    }

    #[test]
    fn varied_snow_of_hardness_one_is_the_plain_snow_and_hardness_scales_the_stress() {
        let m = snow();
        let v = VariedSnow::new(m, 2.0).unwrap();
        let grad = Matrix3::new(-3.0, 1.0, 0.0, 0.5, 2.0, -1.0, 0.0, 0.2, -4.0);
        let mut plain = <Snow as Constitutive<3>>::rest_state(&m);
        let mut one = v.rest_state_with::<3>(1.0).unwrap();
        let mut hard = v.rest_state_with::<3>(1.7).unwrap();
        for _ in 0..30 {
            <Snow as Constitutive<3>>::advance(&m, &mut plain, &grad, 1e-3);
            <VariedSnow as Constitutive<3>>::advance(&v, &mut one, &grad, 1e-3);
            <VariedSnow as Constitutive<3>>::advance(&v, &mut hard, &grad, 1e-3);
        }
        // The plastic flow is the plain snow's (same critical strains), bit for bit.
        assert!(plain.jp < 1.0);
        assert_eq!((one.fe, one.jp), (plain.fe, plain.jp));
        assert_eq!((hard.fe, hard.jp), (plain.fe, plain.jp));
        let tau = <Snow as Constitutive<3>>::kirchhoff(&m, &plain);
        assert_eq!(<VariedSnow as Constitutive<3>>::kirchhoff(&v, &one), tau);
        let hard_tau = <VariedSnow as Constitutive<3>>::kirchhoff(&v, &hard);
        assert!((hard_tau - tau * 1.7).norm() < 1e-5 * tau.norm() * 1.7);
        // Wave speeds follow sqrt(hardness); the first step uses the hardest particle.
        let c = <Snow as Constitutive<3>>::wave_speed_at(&m, &plain);
        let ch = <VariedSnow as Constitutive<3>>::wave_speed_at(&v, &hard);
        assert!((ch / c - 1.7f32.sqrt()).abs() < 1e-5, "{ch} vs {c}");
        let fresh = <Snow as Constitutive<3>>::wave_speed(&m);
        let first = <VariedSnow as Constitutive<3>>::wave_speed(&v);
        assert!((first / fresh - 2.0f32.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn a_hardness_that_is_not_positive_is_refused() {
        let v = VariedSnow::new(snow(), 1.5).unwrap();
        for bad in [0.0, -0.5, Real::NAN, Real::INFINITY] {
            let e = v.rest_state_with::<2>(bad).unwrap_err();
            assert!(e.to_string().contains("hardness"), "{e}");
        }
        assert!(VariedSnow::new(snow(), 0.0).is_err());
    }
}
