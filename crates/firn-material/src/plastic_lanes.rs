//! The plastic models' shared steps for a batch of [`SIMD_WIDTH`] particles, one per lane
//! (`Constitutive::advance_lanes` and `kirchhoff_lanes` of snow, sand and von Mises): the
//! elastic trial, the warm-started SVD, the rebuild and the new frame of
//! [`crate::model::project_trial`], and the stress each state keeps from its return mapping
//! ([`ElasticPart::tau`]), on lanes in 3D ([`firn_math::svd_warm_lanes`]). What a model
//! adds is its projection of the singular values and its principal stresses, each written
//! once over [`firn_math::Lane`] (its branches as selects), so that they run on lanes here and
//! on a real in the scalar `advance`; a model is still written once, and each
//! lane gets the bits the scalar path gives it. In 2D the SVDs and rebuilds run per lane (the
//! closed-form 2x2 SVD is already cheap) and the projection on lanes.

use crate::hencky::Projected;
use crate::model::Principal;
use firn_math::{
    LaneMatrix, Matrix, QUAT_IDENTITY, Quat, Real, SIMD_WIDTH, SYM_WORDS, SimdReal, Svd, SymTensor,
    Vector, array_fn, frame_of, frame_of_lanes, lane_det, lane_matrix, svd_warm, svd_warm_lanes,
    sym_matrix,
};

/// What the shared steps read and write of a plastic model's state: the elastic part `F_E`,
/// its kept principal frame, and its stress, which the return mapping computes from the
/// decomposition it has in hand, so that P2G reads it instead of decomposing `F_E` a second
/// time.
pub(crate) trait ElasticPart<const D: usize> {
    /// The elastic part of the deformation gradient.
    fn fe(&self) -> &Matrix<D>;
    /// The kept right singular vectors of [`ElasticPart::fe`].
    fn frame(&self) -> &Quat;
    /// Store a new elastic part and frame.
    fn set(&mut self, fe: Matrix<D>, frame: Quat);
    /// The elastic part and frame, to store new ones entry by entry.
    fn parts_mut(&mut self) -> (&mut Matrix<D>, &mut Quat);
    /// The kept Kirchhoff stress of [`ElasticPart::fe`].
    fn tau(&self) -> &SymTensor<D>;
    /// The kept stress, to store a new one.
    fn tau_mut(&mut self) -> &mut SymTensor<D>;
}

/// [`ElasticPart`] of the plastic models' states, whose fields are named `fe`, `frame` and
/// `tau`.
macro_rules! elastic_part {
    ($($state:ident),*) => {$(
        impl<const D: usize> ElasticPart<D> for crate::$state<D> {
            #[inline(always)]
            fn fe(&self) -> &Matrix<D> {
                &self.fe
            }
            #[inline(always)]
            fn frame(&self) -> &Quat {
                &self.frame
            }
            #[inline(always)]
            fn set(&mut self, fe: Matrix<D>, frame: Quat) {
                (self.fe, self.frame) = (fe, frame);
            }
            #[inline(always)]
            fn parts_mut(&mut self) -> (&mut Matrix<D>, &mut Quat) {
                (&mut self.fe, &mut self.frame)
            }
            #[inline(always)]
            fn tau(&self) -> &SymTensor<D> {
                &self.tau
            }
            #[inline(always)]
            fn tau_mut(&mut self) -> &mut SymTensor<D> {
                &mut self.tau
            }
        }
    )*};
}

elastic_part!(
    SnowState,
    VariedSnowState,
    SandState,
    CorrectedSandState,
    VonMisesState
);

/// Stores lane `l` of the batch of stresses `tau` (upper triangles) in `s[l]` for each lane of
/// `lanes` (a bit mask), word by word: a whole tensor built aside and copied in is read back
/// in one wide load right after its narrow stores, a store-forwarding stall (8% of a sand
/// step's samples).
#[inline(always)]
pub(crate) fn store_stresses<S: ElasticPart<D>, const D: usize>(
    s: &mut [S; SIMD_WIDTH],
    lanes: u32,
    tau: &[SimdReal; SYM_WORDS],
) {
    let tau: [[Real; SIMD_WIDTH]; SYM_WORDS] = array_fn(|k| tau[k].to_array());
    for (l, s) in s.iter_mut().enumerate() {
        if lanes & (1 << l) != 0 {
            for (w, t) in s.tau_mut().0.iter_mut().zip(&tau) {
                *w = t[l];
            }
        }
    }
}

/// The lanes `0..n` of a batch, as a bit mask.
#[inline(always)]
pub(crate) fn first(n: usize) -> u32 {
    (1u32 << n) - 1
}

/// A lane mask set on the lanes of `bits`.
#[inline(always)]
fn mask_of(bits: u32) -> SimdReal {
    let mut m = [0.0; SIMD_WIDTH];
    for (l, m) in m.iter_mut().enumerate() {
        if bits & (1 << l) != 0 {
            *m = Real::from_bits(u32::MAX);
        }
    }
    SimdReal::new(m)
}

/// Each state's `F_E` as a batch of matrices; on the lanes outside `keep`, the identity.
#[inline(always)]
pub(crate) fn gather_fe<S: ElasticPart<D>, const D: usize>(
    s: &[S; SIMD_WIDTH],
    keep: u32,
) -> LaneMatrix<D> {
    let mut e = [[[0.0; SIMD_WIDTH]; D]; D];
    for (l, s) in s.iter().enumerate() {
        let (f, kept) = (s.fe(), keep & (1 << l) != 0);
        for (a, row) in e.iter_mut().enumerate() {
            for (b, x) in row.iter_mut().enumerate() {
                x[l] = if kept {
                    f[(a, b)]
                } else if a == b {
                    1.0
                } else {
                    0.0
                };
            }
        }
    }
    pack(&e)
}

/// A batch of matrices from their entries lane by lane, `e[a][b][l]`.
#[inline(always)]
fn pack<const D: usize>(e: &[[[Real; SIMD_WIDTH]; D]; D]) -> LaneMatrix<D> {
    let mut out = [[SimdReal::ZERO; D]; D];
    for (o, e) in out.iter_mut().zip(e) {
        for (o, e) in o.iter_mut().zip(e) {
            *o = SimdReal::new(*e);
        }
    }
    out
}

/// Each state's frame as a batch of quaternions; on the lanes outside `keep`, the identity.
#[inline(always)]
fn gather_frame<S: ElasticPart<D>, const D: usize>(
    s: &[S; SIMD_WIDTH],
    keep: u32,
) -> [SimdReal; 4] {
    let mut e = [[0.0; SIMD_WIDTH]; 4];
    for (l, s) in s.iter().enumerate() {
        let q = if keep & (1 << l) != 0 {
            s.frame()
        } else {
            &QUAT_IDENTITY
        };
        for (c, x) in e.iter_mut().enumerate() {
            x[l] = q[c];
        }
    }
    let mut out = [SimdReal::ZERO; 4];
    for (o, e) in out.iter_mut().zip(&e) {
        *o = SimdReal::new(*e);
    }
    out
}

/// Lane by lane, the entries of a batch of 3x3 matrices: `out[a][b][l]`.
#[inline(always)]
fn scatter3(m: &LaneMatrix<3>) -> [[[Real; SIMD_WIDTH]; 3]; 3] {
    let mut out = [[[0.0; SIMD_WIDTH]; 3]; 3];
    for (o, m) in out.iter_mut().zip(m) {
        for (o, m) in o.iter_mut().zip(m) {
            *o = m.to_array();
        }
    }
    out
}

/// [`crate::model::advance_f`] of each state's `F_E` on lanes: `F + (grad_v F) dt`, in its
/// operations.
#[inline(always)]
pub(crate) fn advance_f_lanes<S: ElasticPart<D>, const D: usize>(
    s: &[S; SIMD_WIDTH],
    grad_v: &LaneMatrix<D>,
    dt: Real,
) -> LaneMatrix<D> {
    let f = gather_fe(s, u32::MAX);
    let dt = SimdReal::splat(dt);
    let mut out = f;
    for (r, row) in out.iter_mut().enumerate() {
        for (c, x) in row.iter_mut().enumerate() {
            let mut gf = grad_v[r][0] * f[0][c];
            for k in 1..D {
                gf += grad_v[r][k] * f[k][c];
            }
            *x = f[r][c] + gf * dt;
        }
    }
    out
}

/// [`crate::model::project_trial`] of `trial` for the states of `lanes` (a bit mask), with the
/// model's projection run once on lanes: `project(sigma)` takes the batch of trial singular
/// values (1 on the lanes outside the mask) and returns the projected ones and what it keeps
/// of the step, which is returned with the batch's [`Principal`] frames (the identity's on the
/// lanes outside the mask). `s[l]`'s `F_E` and frame become the projected trial `l` and its
/// new frame; states outside the mask are left as they are. A `project` written over
/// [`firn_math::Lane`] gives each lane the bits its scalar form gives the scalar
/// [`crate::model::project_trial`].
#[inline(always)]
pub(crate) fn project_trials<S: ElasticPart<D>, const D: usize, R>(
    s: &mut [S; SIMD_WIDTH],
    trial: &LaneMatrix<D>,
    lanes: u32,
    project: impl FnOnce(&[SimdReal; D]) -> ([SimdReal; D], R),
) -> (R, Principal<SimdReal, D>) {
    let chosen = |l: usize| lanes & (1 << l) != 0;
    if D != 3 {
        let d: [Option<Svd<D>>; SIMD_WIDTH] = std::array::from_fn(|l| {
            chosen(l).then(|| svd_warm(&lane_matrix(trial, l), s[l].frame()))
        });
        let mut sigma = [[1.0; SIMD_WIDTH]; D];
        for (l, d) in d.iter().enumerate() {
            if let Some(d) = d {
                for (i, x) in sigma.iter_mut().enumerate() {
                    x[l] = d.sigma[i];
                }
            }
        }
        let (sigma, kept) = project(&array_fn(|i| SimdReal::new(sigma[i])));
        let projected: [[Real; SIMD_WIDTH]; D] = array_fn(|i| sigma[i].to_array());
        let mut u = [[[0.0; SIMD_WIDTH]; D]; D];
        for (s, (l, d)) in s.iter_mut().zip(d.iter().enumerate()) {
            if let Some(d) = d {
                let fe = d.rebuild(&Vector::<D>::from_fn(|i, _| projected[i][l]));
                s.set(fe, frame_of(&d.v));
            }
            for (a, row) in u.iter_mut().enumerate() {
                for (i, x) in row.iter_mut().enumerate() {
                    x[l] = d.as_ref().map_or(Real::from(a == i), |d| d.u[(a, i)]);
                }
            }
        }
        let u = array_fn(|a| array_fn(|i| SimdReal::new(u[a][i])));
        return (kept, Principal { u, sigma });
    }
    // Lanes outside the mask decompose the identity in the identity frame (no rotation, no
    // fallback).
    let keep = mask_of(lanes);
    let mut t3 = [[SimdReal::ZERO; 3]; 3];
    for (a, row) in t3.iter_mut().enumerate() {
        for (b, x) in row.iter_mut().enumerate() {
            let identity = SimdReal::splat(if a == b { 1.0 } else { 0.0 });
            *x = keep.select(trial[a][b], identity);
        }
    }
    let q = gather_frame(s, lanes);
    let (mut d, scalar) = svd_warm_lanes(&t3, &q);
    for (l, s) in s.iter().enumerate() {
        if chosen(l) && scalar & (1 << l) != 0 {
            let t = lane_matrix(&t3, l);
            d.set_lane(l, &svd_warm(&t, s.frame()));
        }
    }
    let mut sigma = [SimdReal::ZERO; D];
    for (i, x) in sigma.iter_mut().enumerate() {
        *x = d.sigma[i];
    }
    let (projected, kept) = project(&sigma);
    let rebuilt = d.rebuild(&[projected[0], projected[1], projected[2]]);
    let fe = scatter3(&rebuilt);
    let q = frame_of_lanes(&d.v);
    let q = [
        q[0].to_array(),
        q[1].to_array(),
        q[2].to_array(),
        q[3].to_array(),
    ];
    // Entry by entry into the state, as the kept stress (`return_map_lanes`).
    for (l, s) in s.iter_mut().enumerate().filter(|(l, _)| chosen(*l)) {
        let (f, frame) = s.parts_mut();
        for (a, row) in fe.iter().enumerate().take(D) {
            for (b, x) in row.iter().enumerate().take(D) {
                f[(a, b)] = x[l];
            }
        }
        for (w, q) in frame.iter_mut().zip(&q) {
            *w = q[l];
        }
    }
    let u = array_fn(|a| array_fn(|i| d.u[a][i]));
    (
        kept,
        Principal {
            u,
            sigma: projected,
        },
    )
}

/// A per-particle value of the states `0..n` of a batch on lanes (1 on the padding).
#[inline(always)]
pub(crate) fn field_lanes<S>(
    s: &[S; SIMD_WIDTH],
    n: usize,
    value: impl Fn(&S) -> Real,
) -> SimdReal {
    let mut v = [1.0; SIMD_WIDTH];
    for (v, s) in v.iter_mut().zip(s).take(n) {
        *v = value(s);
    }
    SimdReal::new(v)
}

/// Hands each state of `lanes` (a bit mask) its lane of `value`: `apply(state, value[l])`
/// (the caller adds it to a field or stores it).
#[inline(always)]
pub(crate) fn apply_lanes<S>(
    s: &mut [S; SIMD_WIDTH],
    lanes: u32,
    value: SimdReal,
    mut apply: impl FnMut(&mut S, Real),
) {
    for (l, (s, v)) in s.iter_mut().zip(value.to_array()).enumerate() {
        if lanes & (1 << l) != 0 {
            apply(s, v);
        }
    }
}

/// The return mapping of the Hencky models (sand, von Mises; Lamé parameters `lame`) for the
/// states `0..n`: the trial of each ([`advance_f_lanes`]), kept where inverted
/// ([`keep_inverted`]) and projected elsewhere ([`project_trials`]), and the stress each new
/// `F_E` keeps ([`ElasticPart::tau`]): from the return mapping's `U`, projected singular values
/// and their log strains ([`Projected`]) on the projected lanes, from a full SVD on the
/// inverted ones ([`crate::hencky::full_stress`]).
/// Returns the mask of the projected lanes and what `project` kept of each.
#[inline(always)]
pub(crate) fn return_map_lanes<S: ElasticPart<D>, const D: usize, R>(
    s: &mut [S; SIMD_WIDTH],
    (grad_v, dt, n): (&LaneMatrix<D>, Real, usize),
    lame: &crate::Lame,
    project: impl FnOnce(&[SimdReal; D]) -> (Projected<SimdReal, D>, R),
) -> (u32, R) {
    let trial = advance_f_lanes(s, grad_v, dt);
    let lanes = keep_inverted(s, &trial, n);
    let ((log, kept), principal) = project_trials(s, &trial, lanes, |sigma| {
        let (p, kept) = project(sigma);
        (p.sigma, (p.log, kept))
    });
    let (mu, lambda) = (SimdReal::splat(lame.mu), SimdReal::splat(lame.lambda));
    let tau = principal.stress(|sigma| {
        crate::hencky::lame_projected(mu, lambda, &Projected { sigma: *sigma, log })
    });
    store_stresses(s, lanes, &tau);
    for (l, s) in s.iter_mut().enumerate().take(n) {
        if lanes & (1 << l) == 0 {
            *s.tau_mut() = crate::hencky::full_stress(lame, s.fe());
        }
    }
    (lanes, kept)
}

/// [`return_map_lanes`] of one particle, its reference: the trial, kept unprojected with its
/// full-SVD stress where inverted (then `None`), or projected ([`crate::model::project_trial`])
/// with the stress from the return mapping's `U` and projected singular values; returns what
/// `project` kept.
#[inline(always)]
pub(crate) fn return_map<S: ElasticPart<D>, const D: usize, R>(
    s: &mut S,
    (grad_v, dt): (&Matrix<D>, Real),
    lame: &crate::Lame,
    project: impl FnOnce(&[Real; D]) -> (Projected<Real, D>, R),
) -> Option<R> {
    let trial = crate::model::advance_f(s.fe(), grad_v, dt);
    let (mut fe, mut frame) = (trial, *s.frame());
    if crate::model::inverted_trial(&trial) {
        s.set(fe, frame);
        *s.tau_mut() = crate::hencky::full_stress(lame, &trial);
        return None;
    }
    let ((log, kept), principal) =
        crate::model::project_trial(&trial, &mut fe, &mut frame, |sigma| {
            let (p, kept) = project(sigma);
            (p.sigma, (p.log, kept))
        });
    s.set(fe, frame);
    let tau = principal.stress(|sigma| {
        crate::hencky::lame_projected(lame.mu, lame.lambda, &Projected { sigma: *sigma, log })
    });
    *s.tau_mut() = SymTensor(tau);
    Some(kept)
}

/// The kept stresses ([`ElasticPart::tau`]) of the states `0..n` on lanes (zero on the padding).
#[inline(always)]
pub(crate) fn kept_stresses<S: ElasticPart<D>, const D: usize>(
    s: &[S; SIMD_WIDTH],
    n: usize,
) -> LaneMatrix<D> {
    let mut w = [[0.0; SIMD_WIDTH]; SYM_WORDS];
    for (l, s) in s.iter().enumerate().take(n) {
        for (w, x) in w.iter_mut().zip(&s.tau().0) {
            w[l] = *x;
        }
    }
    sym_matrix(&array_fn(|k| SimdReal::new(w[k])))
}

/// The lanes of `0..n` whose trial can be projected, as a bit mask; each inverted (or NaN)
/// trial is stored unprojected in its state (frame kept), as [`crate::model::inverted_trial`]
/// has the scalar models do.
#[inline(always)]
fn keep_inverted<S: ElasticPart<D>, const D: usize>(
    s: &mut [S; SIMD_WIDTH],
    trial: &LaneMatrix<D>,
    n: usize,
) -> u32 {
    let j = lane_det(trial).to_array();
    let mut lanes = 0;
    for (l, s) in s.iter_mut().enumerate().take(n) {
        if j[l].is_nan() || j[l] <= 0.0 {
            let frame = *s.frame();
            s.set(lane_matrix(trial, l), frame);
        } else {
            lanes |= 1 << l;
        }
    }
    lanes
}

#[cfg(test)]
#[path = "plastic_lanes_tests.rs"]
mod tests;
