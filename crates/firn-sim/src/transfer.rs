//! P2G and G2P for one particle block: the hot loops (public for the distributed stepper).
//!
//! Notation follows Hu et al. 2018 (MLS-MPM) and Jiang et al. 2015 (APIC). With grid-unit
//! offsets `o_i` of stencil node `i` from the particle's first node and `f = x_p / dx - base`,
//! the node offset is `x_i - x_p = (o_i - f) dx`.

use crate::batch;
use crate::config::{Lanes, Transfer};
use crate::fast::{self, T2, T3};
use crate::slots::Slots;
use crate::stencil::{Stencil, node_offset, node_tile_offset, particle_block, stencil};
use firn_grid::{Channels, delta_code, nodes_per_tile};
use firn_material::{Constitutive, Failure};
use firn_math::{Kernel, Matrix, Real, Vector};

/// Per-step constants shared by all particles.
#[derive(Clone, Copy, Debug)]
pub struct StepCtx<const D: usize> {
    /// Domain origin (m): node `i` sits at `origin + i dx`.
    pub origin: Vector<D>,
    /// Grid spacing (m).
    pub dx: Real,
    /// 1 / dx.
    pub inv_dx: Real,
    /// Time step (s).
    pub dt: Real,
    /// Transfer scheme.
    pub transfer: Transfer,
    /// Lower bound of valid grid-unit positions (stencil inside the domain).
    pub lo: Real,
    /// Upper bound of valid grid-unit positions, per axis.
    pub hi: Vector<D>,
    /// Runaway speed (m/s).
    pub max_speed: Real,
    /// Floor on the volume ratio `J` (0: off); see [`crate::SimConfig::min_volume_ratio`].
    pub min_volume_ratio: Real,
    /// Which kernels run the MLS-MPM scatter and gather; see [`crate::SimConfig::lanes`].
    pub lanes: Lanes,
    /// The clamped planes, whose images each P2G tile folds in ([`crate::clamp::fold_tile`]).
    pub(crate) mirrors: crate::clamp::Mirrors,
}

/// What went wrong with one particle in G2P.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// The material state failed its check.
    Material(Failure),
    /// Velocity NaN or infinite.
    NonFiniteVelocity,
    /// Speed above the runaway limit (m/s).
    Runaway(Real),
    /// Left the domain (grid-unit position).
    LeftDomain,
}

/// Per-block G2P result: fastest speed and the first faulty particle (index in the block).
#[derive(Clone, Copy, Debug, Default)]
pub struct G2pOutcome {
    /// Fastest particle speed (m/s).
    pub max_speed: Real,
    /// Fastest material wave speed over the particles (m/s).
    pub max_wave: Real,
    /// First faulty particle (index) and its fault.
    pub fault: Option<(usize, Fault)>,
}

impl G2pOutcome {
    /// Deterministic merge: max speed, and the fault of the lowest particle index.
    pub(crate) fn merge(self, other: G2pOutcome) -> G2pOutcome {
        let fault = match (self.fault, other.fault) {
            (Some(a), Some(b)) => Some(if a.0 <= b.0 { a } else { b }),
            (a, b) => a.or(b),
        };
        G2pOutcome {
            max_speed: self.max_speed.max(other.max_speed),
            max_wave: self.max_wave.max(other.max_wave),
            fault,
        }
    }
}

/// Particle arrays of a body (read-only, in stored order) and the binning order: the `k`-th
/// particle of a block range is `x[idx[k]]`. The arrays are never permuted by a step: P2G and
/// G2P read (and G2P writes) each particle in its own slot through the order.
pub(crate) struct BlockParticles<'a, const D: usize, S> {
    pub idx: &'a [u32],
    pub x: &'a [Vector<D>],
    pub v: &'a [Vector<D>],
    pub c: &'a [Matrix<D>],
    pub s: &'a [S],
}

impl<const D: usize, S> Clone for BlockParticles<'_, D, S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<const D: usize, S> Copy for BlockParticles<'_, D, S> {}

/// What G2P updates for a range of binned particles: their slots (x, v, C, state, in place)
/// and their move codes (in binned order).
pub(crate) struct BlockParticlesMut<'a, const D: usize, S> {
    pub slots: Slots<'a, D, S>,
    pub code: &'a mut [u8],
}

impl<const D: usize, S> BlockParticlesMut<'_, D, S> {
    /// Split at binned particle `mid`.
    pub fn split_at(self, mid: usize) -> (Self, Self) {
        let (s0, s1) = self.slots.split_at(mid);
        let (k0, k1) = self.code.split_at_mut(mid);
        (
            BlockParticlesMut {
                slots: s0,
                code: k0,
            },
            BlockParticlesMut {
                slots: s1,
                code: k1,
            },
        )
    }
}

/// Product of weights (and, for `GRAD`, weight-gradient factors) of stencil node `n`.
#[inline(always)]
fn node_weight<K: Kernel, const D: usize, const GRAD: bool>(
    st: &Stencil<D>,
    n: usize,
) -> (Real, Vector<D>, Vector<D>) {
    let mut off = Vector::<D>::zeros();
    let mut w = 1.0;
    for a in 0..D {
        let o = node_offset(n, a, K::WIDTH);
        off[a] = o as Real;
        w *= st.w[a][o];
    }
    let mut g = Vector::<D>::zeros();
    if GRAD {
        for a in 0..D {
            let mut ga = 1.0;
            for b in 0..D {
                let o = node_offset(n, b, K::WIDTH);
                ga *= if a == b { st.dw[b][o] } else { st.w[b][o] };
            }
            g[a] = ga;
        }
    }
    (w, off, g)
}

/// What P2G scatters of the `k`-th particle of a block: its stencil, `b = m v - A_bar f`,
/// `A_bar = A dx` and (for `GRAD`) the force matrix; node momentum `w (b + A_bar o_i)`
/// (+ force . g_i). A function, not a closure, so that it inlines into the hot loops.
#[inline(always)]
pub(crate) fn prepare<K: Kernel, M: Constitutive<D>, const D: usize, const GRAD: bool>(
    ctx: &StepCtx<D>,
    material: &M,
    (mass, volume, affine_on): (Real, Real, Real),
    block: &[i32; D],
    p: &BlockParticles<'_, D, M::State>,
    k: usize,
) -> (Stencil<D>, Vector<D>, Matrix<D>, Matrix<D>) {
    let i = p.idx[k] as usize;
    let xg = (p.x[i] - ctx.origin) * ctx.inv_dx;
    let st = stencil::<K, D>(&xg, block);
    let tau = material.kirchhoff(&p.s[i]);
    let (affine, force) = if GRAD {
        // Force matrix with the 1/dx of the physical gradient folded in.
        (
            p.c[i] * (mass * affine_on),
            tau * (-ctx.dt * volume * ctx.inv_dx),
        )
    } else {
        let q = p.c[i] * mass - tau * (ctx.dt * volume * K::DINV * ctx.inv_dx * ctx.inv_dx);
        (q, Matrix::<D>::zeros())
    };
    let abar = affine * ctx.dx;
    let b = p.v[i] * mass - abar * st.fx;
    (st, b, abar, force)
}

/// P2G of one particle block into its tile (`8^D` floats per channel: mass, momentum, and for
/// FLIP the stress force in channels `1 + D ..`).
///
/// MLS-MPM (Hu 2018, eq. 29): `(m v)_i += w_ip (m_p v_p + Q_p (x_i - x_p))` with
/// `Q_p = m_p C_p - dt V_p^0 D^-1 tau_p`, `D^-1 = DINV / dx^2`.
/// APIC / PIC / FLIP (Jiang 2015, eq. 13; Jiang 2016, eq. 190): affine term `m_p C_p` (zero for
/// PIC and FLIP) and the force `-dt V_p^0 tau_p grad w_ip` added to the node momentum.
#[allow(clippy::too_many_arguments)] // one flat call per block; a struct would only rename them
pub(crate) fn p2g_block<K: Kernel, M: Constitutive<D>, const D: usize, const GRAD: bool>(
    ctx: &StepCtx<D>,
    material: &M,
    mass: Real,
    volume: Real,
    block: &[i32; D],
    p: BlockParticles<'_, D, M::State>,
    tile: &mut [f32],
) {
    let nt = nodes_per_tile(D);
    let affine_on: Real = if ctx.transfer.is_affine() { 1.0 } else { 0.0 };
    let consts = (mass, volume, affine_on);
    let prepare = |k: usize| prepare::<K, M, D, GRAD>(ctx, material, consts, block, &p, k);
    let vector = ctx.lanes == Lanes::Vector;
    if !GRAD && vector {
        batch::p2g::<K, M, D>(ctx, material, (mass, volume), block, &p, tile);
        return;
    }
    tile.fill(0.0);
    // Mass is channel 0, then the velocity (momentum) channels: see `Channels`.
    let (mass_ch, mom_ch) = tile.split_at_mut(Channels::VELOCITY * nt);
    if !GRAD && D == 3 {
        if let Some((m3, x3, y3, z3)) = tile_arrays3(mass_ch, mom_ch) {
            for i in 0..p.idx.len() {
                let (st, b, abar, _) = prepare(i);
                let cols = [
                    [abar[(0, 0)], abar[(1, 0)], abar[(2, 0)]],
                    [abar[(0, 1)], abar[(1, 1)], abar[(2, 1)]],
                    [abar[(0, 2)], abar[(1, 2)], abar[(2, 2)]],
                ];
                let b = [b[0], b[1], b[2]];
                fast::scatter3(K::WIDTH, &st.w, st.tile_base, mass, b, cols, m3, x3, y3, z3);
            }
        }
        return;
    }
    if !GRAD && D == 2 {
        if let Some((m2, x2, y2)) = tile_arrays2(mass_ch, mom_ch) {
            for i in 0..p.idx.len() {
                let (st, b, abar, _) = prepare(i);
                let cols = [[abar[(0, 0)], abar[(1, 0)]], [abar[(0, 1)], abar[(1, 1)]]];
                fast::scatter2(
                    K::WIDTH,
                    &st.w,
                    st.tile_base,
                    mass,
                    [b[0], b[1]],
                    cols,
                    m2,
                    x2,
                    y2,
                );
            }
        }
        return;
    }
    let nodes = K::WIDTH.pow(D as u32);
    // FLIP keeps the force in its own channels; the others add it to the momentum. `mom_ch`
    // starts at the first velocity channel.
    let ch = ctx.transfer.channels(D);
    let force_at = if ch.has_flip() {
        (ch.flip(0) - Channels::VELOCITY) * nt
    } else {
        0
    };
    for i in 0..p.idx.len() {
        let (st, b, abar, force) = prepare(i);
        for n in 0..nodes {
            let (w, off, g) = node_weight::<K, D, GRAD>(&st, n);
            let t = st.tile_base + node_tile_offset::<D>(n, K::WIDTH);
            mass_ch[t] += w * mass;
            let mom = (b + abar * off) * w;
            for a in 0..D {
                mom_ch[a * nt + t] += mom[a];
            }
            if GRAD {
                let f = force * g;
                for a in 0..D {
                    mom_ch[force_at + a * nt + t] += f[a];
                }
            }
        }
    }
}

type Arrays3<'a> = (
    &'a mut [f32; T3],
    &'a mut [f32; T3],
    &'a mut [f32; T3],
    &'a mut [f32; T3],
);

fn tile_arrays3<'a>(mass: &'a mut [f32], mom: &'a mut [f32]) -> Option<Arrays3<'a>> {
    let (x, rest) = mom.split_at_mut(T3.min(mom.len()));
    let (y, z) = rest.split_at_mut(T3.min(rest.len()));
    Some((
        mass.try_into().ok()?,
        x.try_into().ok()?,
        y.try_into().ok()?,
        z.get_mut(..T3)?.try_into().ok()?,
    ))
}

type Arrays2<'a> = (&'a mut [f32; T2], &'a mut [f32; T2], &'a mut [f32; T2]);

fn tile_arrays2<'a>(mass: &'a mut [f32], mom: &'a mut [f32]) -> Option<Arrays2<'a>> {
    let (x, y) = mom.split_at_mut(T2.min(mom.len()));
    Some((
        mass.try_into().ok()?,
        x.try_into().ok()?,
        y.get_mut(..T2)?.try_into().ok()?,
    ))
}

/// Whether G2P runs the vector gather ([`Lanes::Vector`] on the MLS fast path), which reads
/// its velocity tile node-major ([`firn_grid::TileOrder::NodeMajor`] with a stride of
/// `lanes::NODE`).
pub(crate) fn vector_gather<const D: usize, const GRAD: bool>(ctx: &StepCtx<D>) -> bool {
    !GRAD && ctx.lanes == Lanes::Vector
}

/// G2P of one particle block from its velocity tile (node-major under [`vector_gather`]): each
/// particle is read and updated in its own slot (v, C, x and the material state), and its block
/// move code is written in binned order. The tile holds `D` channels of `8^D`, then for FLIP `D`
/// channels of the velocity before forces and gravity. Returns the fastest speed and the first
/// fault.
///
/// MLS-MPM / APIC (Jiang 2015, eq. 10): `v_p = sum w v_i`, `C_p = D^-1 sum w v_i (x_i - x_p)^T`;
/// MLS updates F with `C_p` (Hu 2018, eq. 17), the others with `grad v = sum v_i grad w^T`
/// (Jiang 2016, eq. 181). FLIP: `v_p = alpha (v_p + sum w (v_i - v_i^old)) + (1-alpha) sum w v_i`.
pub(crate) fn g2p_block<K: Kernel, M: Constitutive<D>, const D: usize, const GRAD: bool>(
    ctx: &StepCtx<D>,
    material: &M,
    block: &[i32; D],
    mut p: BlockParticlesMut<'_, D, M::State>,
    tile: &[f32],
) -> G2pOutcome {
    let nt = nodes_per_tile(D);
    let nodes = K::WIDTH.pow(D as u32);
    let flip_alpha = match ctx.transfer {
        Transfer::Flip { alpha } => Some(alpha),
        _ => None,
    };
    let affine = ctx.transfer.is_affine();
    // The vector gather's tile is node-major (`vector_gather`), the others channel-major.
    let vector = vector_gather::<D, GRAD>(ctx);
    if vector {
        return batch::g2p::<K, M, D>(ctx, material, block, &mut p, tile);
    }
    let fast3 = if !GRAD && D == 3 {
        velocity_arrays3(tile)
    } else {
        None
    };
    let fast2 = if !GRAD && D == 2 {
        velocity_arrays2(tile)
    } else {
        None
    };
    let mut out = G2pOutcome::default();
    for i in 0..p.slots.len() {
        // Binned particle i, read and written in its own slot.
        let q = p.slots.get(i);
        let x_old = *q.x;
        let xg = (x_old - ctx.origin) * ctx.inv_dx;
        let st = stencil::<K, D>(&xg, block);
        let mut vp = Vector::<D>::zeros();
        let mut s = Matrix::<D>::zeros();
        let mut grad = Matrix::<D>::zeros();
        let mut vold = Vector::<D>::zeros();
        if let Some((x3, y3, z3)) = fast3 {
            let (v, cols) = fast::gather3(K::WIDTH, &st.w, st.tile_base, x3, y3, z3);
            for a in 0..3 {
                vp[a] = v[a];
                for b in 0..3 {
                    s[(a, b)] = cols[b][a];
                }
            }
        } else if let Some((x2, y2)) = fast2 {
            let (v, cols) = fast::gather2(K::WIDTH, &st.w, st.tile_base, x2, y2);
            for a in 0..2 {
                vp[a] = v[a];
                for b in 0..2 {
                    s[(a, b)] = cols[b][a];
                }
            }
        } else {
            for n in 0..nodes {
                let (w, off, g) = node_weight::<K, D, GRAD>(&st, n);
                let t = st.tile_base + node_tile_offset::<D>(n, K::WIDTH);
                let mut vi = Vector::<D>::zeros();
                for a in 0..D {
                    vi[a] = tile[a * nt + t];
                }
                vp += vi * w;
                s += (vi * w) * off.transpose();
                if GRAD {
                    grad += vi * g.transpose();
                    if flip_alpha.is_some() {
                        for a in 0..D {
                            vold[a] += w * tile[(D + a) * nt + t];
                        }
                    }
                }
            }
        }
        // C = D^-1 B with B = dx (S - v f^T) and D^-1 = DINV / dx^2 (Jiang 2015, eq. 10).
        let c_new = (s - vp * st.fx.transpose()) * (K::DINV * ctx.inv_dx);
        let grad_v = if GRAD { grad * ctx.inv_dx } else { c_new };
        let v_new = match flip_alpha {
            Some(alpha) => (*q.v + vp - vold) * alpha + vp * (1.0 - alpha),
            None => vp,
        };
        let x_new = x_old + vp * ctx.dt;
        *q.x = x_new;
        *q.v = v_new;
        *q.c = if affine { c_new } else { Matrix::<D>::zeros() };
        material.advance(q.s, &grad_v, ctx.dt);
        p.code[i] = guard::<K, M, D>(ctx, material, block, (&*q.s, &v_new, &x_new), i, &mut out);
    }
    out
}

/// The divergence guard of binned particle `i` of `block` after its update (its state,
/// velocity and position), recorded in `out` ([`record`]), and its block move code for
/// re-binning.
#[inline(always)]
pub(crate) fn guard<K: Kernel, M: Constitutive<D>, const D: usize>(
    ctx: &StepCtx<D>,
    material: &M,
    block: &[i32; D],
    (state, v_new, x_new): (&M::State, &Vector<D>, &Vector<D>),
    i: usize,
    out: &mut G2pOutcome,
) -> u8 {
    let xg_new = (x_new - ctx.origin) * ctx.inv_dx;
    let wave = material.wave_speed_at(state);
    record(
        ctx,
        material,
        (state, v_new.norm_squared().sqrt(), &xg_new, wave),
        (i, false),
        out,
    );
    delta_code(*block, particle_block::<K, D>(&xg_new))
}

/// What the divergence guard keeps of binned particle `i` after its update (its state, speed,
/// grid-unit position and wave speed): the fastest speed and wave in `out`, and the particle's
/// fault if it is the first. `calm` says the caller has already found the speed finite and at
/// most `ctx.max_speed` and the position inside `[lo, hi]` (the batches test that on lanes),
/// so only the material's own checks remain.
#[inline(always)]
pub(crate) fn record<M: Constitutive<D>, const D: usize>(
    ctx: &StepCtx<D>,
    material: &M,
    (state, speed, xg_new, wave): (&M::State, Real, &Vector<D>, Real),
    (i, calm): (usize, bool),
    out: &mut G2pOutcome,
) {
    out.max_speed = out.max_speed.max(speed);
    out.max_wave = out.max_wave.max(wave);
    if out.fault.is_none() {
        // The floor is checked here, once for every model, after the model's own check
        // (non-finite state, inversion).
        let j = material.volume_ratio(state);
        let fault = if !calm && !speed.is_finite() {
            Some(Fault::NonFiniteVelocity)
        } else if let Err(f) = material.check(state) {
            Some(Fault::Material(f))
        } else if j < ctx.min_volume_ratio {
            Some(Fault::Material(Failure::Collapsed {
                j,
                floor: ctx.min_volume_ratio,
            }))
        } else if calm {
            None
        } else if speed > ctx.max_speed {
            Some(Fault::Runaway(speed))
        } else if (0..D).any(|a| !(xg_new[a] >= ctx.lo && xg_new[a] <= ctx.hi[a])) {
            Some(Fault::LeftDomain)
        } else {
            None
        };
        if let Some(f) = fault {
            out.fault = Some((i, f));
        }
    }
}

type Velocities3<'a> = (&'a [f32; T3], &'a [f32; T3], &'a [f32; T3]);

fn velocity_arrays3(tile: &[f32]) -> Option<Velocities3<'_>> {
    Some((
        tile.get(..T3)?.try_into().ok()?,
        tile.get(T3..2 * T3)?.try_into().ok()?,
        tile.get(2 * T3..3 * T3)?.try_into().ok()?,
    ))
}

type Velocities2<'a> = (&'a [f32; T2], &'a [f32; T2]);

fn velocity_arrays2(tile: &[f32]) -> Option<Velocities2<'_>> {
    Some((
        tile.get(..T2)?.try_into().ok()?,
        tile.get(T2..2 * T2)?.try_into().ok()?,
    ))
}
