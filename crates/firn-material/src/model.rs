//! The constitutive model abstraction shared by every material.

use firn_math::{
    Lane, LaneMatrix, Matrix, Quat, Real, SIMD_WIDTH, SYM_WORDS, SimdReal, array_fn, det, frame_of,
    lane_matrix, svd_warm, sym_left_tensor,
};

/// Why a particle's state is no longer physical (reported by the divergence guard).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failure {
    /// A value became NaN or infinite.
    NonFinite,
    /// The volume ratio `J = det F` reached zero or below (element inversion). Every model
    /// reports it, also those whose energy stays defined for inverted `F` (fixed-corotated,
    /// the plastic models): a particle turned inside out is a numerical failure, not a state
    /// of any real material.
    Inverted {
        /// The offending volume ratio.
        j: Real,
    },
    /// The volume ratio fell below the divergence guard's floor on non-physical compression
    /// (`min_volume_ratio` of the simulation settings), checked by the stepper for every model.
    Collapsed {
        /// The offending volume ratio.
        j: Real,
        /// The floor it fell below.
        floor: Real,
    },
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::NonFinite => write!(f, "deformation state became NaN or infinite"),
            Failure::Inverted { j } => write!(f, "material inverted (J = det F = {j:.3e} <= 0)"),
            Failure::Collapsed { j, floor } => write!(
                f,
                "material collapsed (J = det F = {j:.3e}, below the floor min_volume_ratio = \
                 {floor})"
            ),
        }
    }
}

/// A constitutive model in dimension `D`: per-particle state, its update, and its stress.
pub trait Constitutive<const D: usize>: Clone + Send + Sync + 'static {
    /// Exactly the per-particle state this model needs.
    type State: Copy + Send + Sync + std::fmt::Debug + 'static;

    /// Model name, as in scene files.
    const NAME: &'static str;

    /// Rest density (kg/m^3).
    fn density(&self) -> Real;

    /// Dilational wave speed `sqrt((lambda + 2 mu) / rho)` (m/s) that bounds the stable time step.
    fn wave_speed(&self) -> Real;

    /// Wave speed (m/s) of a particle in state `s`, for models whose stiffness changes with the
    /// state (hardening); the time step follows the fastest particle. Defaults to
    /// [`Constitutive::wave_speed`].
    #[inline(always)]
    fn wave_speed_at(&self, _s: &Self::State) -> Real {
        self.wave_speed()
    }

    /// [`Constitutive::wave_speed_at`] for a batch: lane `l` is the wave speed of `s[l]` for
    /// `l < n`, and zero on the padding. The default runs `wave_speed_at` lane by lane; a model
    /// whose wave speed pays on lanes overrides it, and gives each lane the bits
    /// `wave_speed_at` gives it.
    #[inline(always)]
    fn wave_speed_lanes(&self, s: &[Self::State; SIMD_WIDTH], n: usize) -> [Real; SIMD_WIDTH] {
        let mut c = [0.0; SIMD_WIDTH];
        for (c, s) in c.iter_mut().zip(s).take(n) {
            *c = self.wave_speed_at(s);
        }
        c
    }

    /// State of an undeformed particle.
    fn rest_state(&self) -> Self::State;

    /// Kirchhoff stress `tau = J sigma = P F^T` (Pa).
    fn kirchhoff(&self, s: &Self::State) -> Matrix<D>;

    /// [`Constitutive::kirchhoff`] for a batch: lane `l` of the result is the stress of `s[l]`
    /// for `l < n` (the other lanes are padding, dropped by the caller). The default runs
    /// `kirchhoff` lane by lane; a model whose stress pays on lanes overrides it, and gives each
    /// lane the bits `kirchhoff` gives it.
    #[inline(always)]
    fn kirchhoff_lanes(&self, s: &[Self::State; SIMD_WIDTH], n: usize) -> LaneMatrix<D> {
        let mut tau = [[[0.0; SIMD_WIDTH]; D]; D];
        for (l, s) in s.iter().enumerate().take(n) {
            let t = self.kirchhoff(s);
            for (a, row) in tau.iter_mut().enumerate() {
                for (b, e) in row.iter_mut().enumerate() {
                    e[l] = t[(a, b)];
                }
            }
        }
        firn_math::array_fn(|a| firn_math::array_fn(|b| SimdReal::new(tau[a][b])))
    }

    /// Stored (elastic) energy per unit *reference* volume `psi` (J/m^3, J/m^2 per metre of
    /// thickness in 2D plane strain) of the state: the potential of [`Constitutive::kirchhoff`].
    /// For a perturbation `G` of the stress-producing deformation gradient `F` (the elastic
    /// `F_E` of a plastic model, with the plastic variables held fixed),
    /// `d/de psi(F + e G) |_{e=0} = tau : (G F^-1) = P : G` with `P = tau F^-T`.
    ///
    /// Only what the stress can give back is counted: plastic flow and viscous stress are
    /// dissipated, not stored. Zero at [`Constitutive::rest_state`], `>= 0` near it. Each
    /// model's doc comment says which formula; evaluated in `f64` from the `f32` state.
    fn energy_density(&self, s: &Self::State) -> Real;

    /// Advance the state by one step under the velocity gradient `grad_v` (1/s) over `dt`
    /// (seconds): `F <- (I + dt grad_v) F` followed by any plastic return mapping.
    fn advance(&self, s: &mut Self::State, grad_v: &Matrix<D>, dt: Real);

    /// [`Constitutive::advance`] for a batch: `s[l]` under lane `l` of `grad_v` for `l < n`
    /// (the other lanes are padding, dropped by the caller). The default runs `advance` lane by
    /// lane; a model whose update pays on lanes overrides it, and gives each lane the bits
    /// `advance` gives it, so a model is still written once.
    #[inline(always)]
    fn advance_lanes(
        &self,
        s: &mut [Self::State; SIMD_WIDTH],
        grad_v: &LaneMatrix<D>,
        dt: Real,
        n: usize,
    ) {
        for (l, s) in s.iter_mut().enumerate().take(n) {
            self.advance(s, &lane_matrix(grad_v, l), dt);
        }
    }

    /// Volume ratio `J = det F` of the state.
    fn volume_ratio(&self, s: &Self::State) -> Real;

    /// Check that the state is still physical; called by the divergence guard after each step.
    fn check(&self, s: &Self::State) -> Result<(), Failure>;

    /// Cauchy stress `sigma = tau / J` (Pa).
    fn cauchy(&self, s: &Self::State) -> Matrix<D> {
        self.kirchhoff(s) / self.volume_ratio(s)
    }

    /// Hencky (logarithmic) strain `ln V` of the deformation the state stores, for output:
    /// `V` is the left stretch of the polar decomposition `F = V R`. Which deformation that is
    /// depends on the model and is part of its contract: the whole `F` of an elastic model
    /// ([`crate::hencky_strain`]), the elastic `F_E` of a plastic one (the stress-producing
    /// part; the plastic part is not stored), and `(ln J / D) I` for a fluid, which stores only
    /// `J` ([`crate::volumetric_strain`]).
    fn strain(&self, s: &Self::State) -> Matrix<D>;
}

/// `(I + dt grad_v) F`, the explicit update of the deformation gradient (Jiang et al. 2016, eq. 181).
#[inline(always)]
pub(crate) fn advance_f<const D: usize>(f: &Matrix<D>, grad_v: &Matrix<D>, dt: Real) -> Matrix<D> {
    f + (grad_v * f) * dt
}

/// What a return mapping leaves for the stress of the `F_E = U diag(sigma) V^T` it stores, of
/// a particle or of a batch on lanes: `U` (`u[a][i]`, entry `a` of column `i`) and the
/// projected singular values `sigma`.
pub(crate) struct Principal<T, const D: usize> {
    /// The left singular vectors of the trial, which the projection keeps.
    pub(crate) u: [[T; D]; D],
    /// The projected singular values.
    pub(crate) sigma: [T; D],
}

impl<T: Lane, const D: usize> Principal<T, D> {
    /// The upper triangle of the stress `U diag(t) U^T`, `t = principal(sigma)` the principal
    /// stresses ([`firn_math::sym_left_tensor`]; the same bits on a real as on each lane).
    #[inline(always)]
    pub(crate) fn stress(&self, principal: impl FnOnce(&[T; D]) -> [T; D]) -> [T; SYM_WORDS] {
        sym_left_tensor(&self.u, &principal(&self.sigma))
    }
}

/// The projection step every plastic model shares (trial `F_E` -> SVD -> project -> rebuild):
/// the SVD of `trial` warm-started from the kept `frame`, the model's `project` of its singular
/// values (in the frame's column order), then `fe = U diag(projected) V^T` and the new frame.
/// `project` returns the projected singular values and what the model keeps of the step (a
/// plastic strain increment, the volume the clamp removed, ...), which is returned with the
/// [`Principal`] frame of the new `fe`.
#[inline(always)]
pub(crate) fn project_trial<const D: usize, R>(
    trial: &Matrix<D>,
    fe: &mut Matrix<D>,
    frame: &mut Quat,
    project: impl FnOnce(&[Real; D]) -> ([Real; D], R),
) -> (R, Principal<Real, D>) {
    let d = svd_warm(trial, frame);
    let (sigma, kept) = project(&d.sigma.into());
    *fe = d.rebuild(&sigma.into());
    *frame = frame_of(&d.v);
    let u = array_fn(|a| array_fn(|i| d.u[(a, i)]));
    (kept, Principal { u, sigma })
}

/// The check every model shares: a finite state (`finite`, which the model computes from all
/// its fields) whose volume ratio `j` is positive.
#[inline(always)]
pub(crate) fn admissible(finite: bool, j: Real) -> Result<(), Failure> {
    if !finite || j.is_nan() {
        Err(Failure::NonFinite)
    } else if j <= 0.0 {
        Err(Failure::Inverted { j })
    } else {
        Ok(())
    }
}

/// Whether a plastic model's trial `F_E` is inverted (or NaN). Its return mapping works on the
/// singular values' magnitudes and would fold an inverted trial back into plain compression,
/// hiding the failure; such a trial is kept unprojected instead, for `check` to report.
#[inline(always)]
pub(crate) fn inverted_trial<const D: usize>(trial: &Matrix<D>) -> bool {
    let j = det(trial);
    j.is_nan() || j <= 0.0
}

/// Finiteness check of a matrix.
#[inline(always)]
pub(crate) fn finite<const D: usize>(m: &Matrix<D>) -> bool {
    m.iter().all(|x| x.is_finite())
}
