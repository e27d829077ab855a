//! SIMD across particles on the MLS-MPM fast path ([`crate::Lanes::Vector`]): a block's
//! particles run through P2G and G2P in batches of [`SIMD_WIDTH`], one particle per lane.
//!
//! Per batch, the stencils (the kernel weights, `f = x / dx - base`, the first node's tile
//! index), P2G's `A_bar` and `b`, and G2P's `C`, `x` and the guard's squared speeds, grid-unit
//! positions and new blocks run on [`SimdReal`] lanes, and so do the material's stress and
//! update ([`Constitutive::kirchhoff_lanes`], [`Constitutive::advance_lanes`]: per lane unless
//! the model overrides them). The scatter and the gather stay per particle on node pairs
//! ([`crate::lanes`]), since the particles of a batch share nodes; the gathers' pair sums
//! become lanes through one 8x8 transpose each. The guard's fault chain runs per lane.
//!
//! Every lane computes what the per-particle vector path computed, in the same operations:
//! the batch weights are [`firn_math::Kernel::weights`] bit for bit (one formula, generic over
//! [`firn_math::Lane`]), `A_bar`, `b`, `C` and `x + v dt` are the same products and sums, and a
//! material's lane hooks give each lane the bits of its scalar methods. A batch's padding
//! lanes (the last particle repeated) are computed and dropped.

use crate::lanes::{self, I2, I3};
use crate::transfer::{BlockParticles, BlockParticlesMut, G2pOutcome, StepCtx, record};
use firn_grid::{BLOCK_SIDE, TILE_SIDE, delta_code};
use firn_material::Constitutive;
use firn_math::{Kernel, LaneMatrix, Real, SIMD_WIDTH, SimdReal, Vector, array_fn, lane_matrix};

const W: usize = SIMD_WIDTH;

/// The stencils of a batch: lane `l` is particle `l` of the batch.
struct Stencils<const D: usize> {
    /// Weights per axis and node, by lane: `w[a][o][l]`.
    w: [[[Real; W]; 4]; D],
    /// Position minus first node, in grid units, per axis.
    fx: [SimdReal; D],
    /// Tile index of each lane's first node.
    tile_base: [usize; W],
}

impl<const D: usize> Stencils<D> {
    /// Stencils of grid-unit positions `xg` binned in `block` (as [`crate::stencil::stencil`]
    /// computes them for one particle).
    #[inline(always)]
    fn new<K: Kernel>(xg: &[SimdReal; D], block: &[i32; D]) -> Self {
        let mut st = Stencils {
            w: [[[0.0; W]; 4]; D],
            fx: [SimdReal::ZERO; D],
            tile_base: [0; W],
        };
        // The first node's tile index, in reals (whole numbers below 2^9, so exact).
        let (mut tile_base, mut scale) = (SimdReal::ZERO, 1.0);
        let last = SimdReal::splat((BLOCK_SIDE - 1) as Real);
        for a in 0..D {
            let lw = K::lane_weights(xg[a]);
            st.fx[a] = xg[a] - lw.base;
            for o in 0..4 {
                st.w[a][o] = lw.w[o].to_array();
            }
            // In 0 .. BLOCK_SIDE for a binned particle; the clamp only keeps indices inside the
            // tile should a bin ever be stale (as the one-particle stencil does; a NaN
            // position gives 0 here).
            let first = SimdReal::splat((block[a] * BLOCK_SIDE as i32) as Real);
            let local = (lw.base - first).max(SimdReal::ZERO).min(last);
            tile_base += local * SimdReal::splat(scale);
            scale *= TILE_SIDE as Real;
        }
        let bases = tile_base.trunc_int().to_array();
        st.tile_base = array_fn(|l| bases[l] as usize);
        st
    }

    /// Per-axis weights of lane `l`.
    #[inline(always)]
    fn weights(&self, l: usize) -> [[Real; 4]; D] {
        array_fn(|a| array_fn(|o| self.w[a][o][l]))
    }
}

/// Positions of a batch of `n` particles (`1 <= n <= W`; the last repeated on the other lanes),
/// in metres and in grid units, per axis.
#[inline(always)]
fn positions<const D: usize>(
    ctx: &StepCtx<D>,
    n: usize,
    x: impl Fn(usize) -> Vector<D>,
) -> ([SimdReal; D], [SimdReal; D]) {
    let mut lanes = [[0.0; W]; D];
    for l in 0..W {
        let p = x(l.min(n - 1));
        for a in 0..D {
            lanes[a][l] = p[a];
        }
    }
    let x: [SimdReal; D] = array_fn(|a| SimdReal::new(lanes[a]));
    let xg = array_fn(|a| (x[a] - SimdReal::splat(ctx.origin[a])) * SimdReal::splat(ctx.inv_dx));
    (x, xg)
}

/// P2G of one particle block (MLS-MPM, `Lanes::Vector`) into its channel-major tile: mass and
/// momentum `w (m v - A_bar f + A_bar o_i)`, `A_bar = (m C - dt V D^-1 tau) dx` (Hu 2018,
/// eq. 29), scattered per particle into a node-major scratch tile.
pub(crate) fn p2g<K: Kernel, M: Constitutive<D>, const D: usize>(
    ctx: &StepCtx<D>,
    material: &M,
    (mass, volume): (Real, Real),
    block: &[i32; D],
    p: &BlockParticles<'_, D, M::State>,
    tile: &mut [f32],
) {
    let mut scratch = [0.0f32; I3];
    let stress = ctx.dt * volume * K::DINV * ctx.inv_dx * ctx.inv_dx;
    for first in (0..p.idx.len()).step_by(W) {
        let idx = &p.idx[first..p.idx.len().min(first + W)];
        let (_, xg) = positions(ctx, idx.len(), |l| p.x[idx[l] as usize]);
        let st = Stencils::<D>::new::<K>(&xg, block);
        // A_bar = (m C - stress tau) dx and b = m v - A_bar f on lanes.
        let at = |l: usize| idx[l.min(idx.len() - 1)] as usize;
        let states: [M::State; W] = array_fn(|l| p.s[at(l)]);
        let tau = material.kirchhoff_lanes(&states, idx.len());
        let mut cl = [[[0.0; W]; D]; D];
        let mut vl = [[0.0; W]; D];
        for l in 0..W {
            let i = at(l);
            for a in 0..D {
                vl[a][l] = p.v[i][a];
                for c in 0..D {
                    cl[a][c][l] = p.c[i][(a, c)];
                }
            }
        }
        let (m, stress, dx) = (
            SimdReal::splat(mass),
            SimdReal::splat(stress),
            SimdReal::splat(ctx.dx),
        );
        let abar: LaneMatrix<D> =
            array_fn(|a| array_fn(|c| (SimdReal::new(cl[a][c]) * m - tau[a][c] * stress) * dx));
        let b: [[Real; W]; D] = array_fn(|a| {
            let mut af = abar[a][0] * st.fx[0];
            for c in 1..D {
                af += abar[a][c] * st.fx[c];
            }
            (SimdReal::new(vl[a]) * m - af).to_array()
        });
        let abar: [[[Real; W]; D]; D] = array_fn(|a| array_fn(|c| abar[a][c].to_array()));
        for l in 0..idx.len() {
            let w = st.weights(l);
            let tbase = st.tile_base[l];
            if D == 3 {
                if let Ok(nm) = <&mut [f32; I3]>::try_from(&mut scratch[..]) {
                    let col = |c: usize| [abar[0][c][l], abar[1][c][l], abar[2][c][l]];
                    let cols = [col(0), col(1), col(2)];
                    let b = [b[0][l], b[1][l], b[2][l]];
                    lanes::scatter3(K::WIDTH, &w, tbase, mass, b, cols, nm);
                }
            } else if let Ok(nm) = <&mut [f32; I2]>::try_from(&mut scratch[..I2]) {
                let cols = [
                    [abar[0][0][l], abar[1][0][l]],
                    [abar[0][1][l], abar[1][1][l]],
                ];
                lanes::scatter2(K::WIDTH, &w, tbase, mass, [b[0][l], b[1][l]], cols, nm);
            }
        }
    }
    let len = if D == 3 { I3 } else { I2 };
    lanes::to_channels(&scratch[..len], 1 + D, tile);
}

/// G2P of one particle block (MLS-MPM, `Lanes::Vector`) from its node-major velocity tile:
/// `v = sum w v_i`, `C = D^-1 dx (S - v f^T)` with `S = sum w v_i o_i^T` (Jiang 2015, eq. 10),
/// `x += v dt`, then the material's `advance` under `C` (Hu 2018, eq. 17) and the guard.
pub(crate) fn g2p<K: Kernel, M: Constitutive<D>, const D: usize>(
    ctx: &StepCtx<D>,
    material: &M,
    block: &[i32; D],
    p: &mut BlockParticlesMut<'_, D, M::State>,
    tile: &[f32],
) -> G2pOutcome {
    let mut out = G2pOutcome::default();
    let tile3 = tile.get(..I3).and_then(|t| <&[f32; I3]>::try_from(t).ok());
    let tile2 = tile.get(..I2).and_then(|t| <&[f32; I2]>::try_from(t).ok());
    let scale = SimdReal::splat(K::DINV * ctx.inv_dx);
    let dt = SimdReal::splat(ctx.dt);
    let inv_dx = SimdReal::splat(ctx.inv_dx);
    let n = p.slots.len();
    for first in (0..n).step_by(W) {
        let m = (n - first).min(W);
        // Each particle's position and state, read once (padding lanes repeat the last).
        let mut x_old = [Vector::<D>::zeros(); W];
        let mut states: [M::State; W] = [*p.slots.get(first + m - 1).s; W];
        for l in 0..m {
            let q = p.slots.get(first + l);
            (x_old[l], states[l]) = (*q.x, *q.s);
        }
        let (x, xg) = positions(ctx, m, |l| x_old[l]);
        let st = Stencils::<D>::new::<K>(&xg, block);
        // The gathers' pair sums by lane, transposed: `t[j][c]` lane `l` is float `c` of
        // particle `l`'s sum `j` (`[v, S e_0, S e_1 ..]`), the node halves at `c` and `4 + c`.
        let mut raw = [[SimdReal::ZERO; W]; 4];
        for l in 0..m {
            let (w, tbase) = (st.weights(l), st.tile_base[l]);
            let sums = match (D, tile3, tile2) {
                (3, Some(t), _) => lanes::gather3(K::WIDTH, &w, tbase, t),
                (2, _, Some(t)) => {
                    let [v, sx, sy] = lanes::gather2(K::WIDTH, &w, tbase, t);
                    [v, sx, sy, SimdReal::ZERO]
                }
                _ => [SimdReal::ZERO; 4],
            };
            for (r, s) in raw.iter_mut().zip(sums) {
                r[l] = s;
            }
        }
        let t: [[SimdReal; W]; 4] = array_fn(|j| SimdReal::transpose(raw[j]));
        let sum = |j: usize, c: usize| t[j][c] + t[j][lanes::NODE + c];
        let v: [SimdReal; D] = array_fn(|a| sum(0, a));
        let c: LaneMatrix<D> =
            array_fn(|a| array_fn(|b| (sum(1 + b, a) - v[a] * st.fx[b]) * scale));
        let x_new: [SimdReal; D] = array_fn(|a| x[a] + v[a] * dt);
        // The guard's speeds, grid-unit positions and new particle blocks on lanes, and
        // whether every lane's speed and position pass its tests (then `record` checks only
        // the material's state).
        let mut speed2 = v[0] * v[0];
        for va in &v[1..] {
            speed2 += *va * *va;
        }
        let speed = speed2.sqrt();
        let xg_new: [SimdReal; D] =
            array_fn(|a| (x_new[a] - SimdReal::splat(ctx.origin[a])) * inv_dx);
        let calm = calm(ctx, speed, &xg_new);
        let speed = speed.to_array();
        // Each lane's new particle block along each axis: on lanes where every lane is calm
        // (whole numbers well inside `i32`, which `trunc_int` converts exactly), per lane with
        // `as`'s saturation otherwise.
        let moved: [[i32; W]; D] = array_fn(|a| {
            let b = K::lane_weights(xg_new[a]).base;
            if calm {
                (b.trunc_int() >> firn_grid::BLOCK_BITS).to_array()
            } else {
                let b = b.to_array();
                array_fn(|l| b[l] as i32 >> firn_grid::BLOCK_BITS)
            }
        });
        let x_new: [[Real; W]; D] = array_fn(|a| x_new[a].to_array());
        let xg_new: [[Real; W]; D] = array_fn(|a| xg_new[a].to_array());
        let v: [[Real; W]; D] = array_fn(|a| v[a].to_array());
        material.advance_lanes(&mut states, &c, ctx.dt, m);
        let waves = material.wave_speed_lanes(&states, m);
        for (l, state) in states.iter().enumerate().take(m) {
            let i = first + l;
            let q = p.slots.get(i);
            *q.x = Vector::<D>::from_fn(|a, _| x_new[a][l]);
            *q.v = Vector::<D>::from_fn(|a, _| v[a][l]);
            *q.c = lane_matrix(&c, l);
            *q.s = *state;
            let xg = Vector::<D>::from_fn(|a, _| xg_new[a][l]);
            record(
                ctx,
                material,
                (state, speed[l], &xg, waves[l]),
                (i, calm),
                &mut out,
            );
            p.code[i] = delta_code(*block, array_fn(|a| moved[a][l]));
        }
    }
    out
}

/// Whether every lane's speed is finite and at most `ctx.max_speed` and its grid-unit
/// position inside `[lo, hi]` on every axis (a NaN fails each test).
#[inline(always)]
fn calm<const D: usize>(ctx: &StepCtx<D>, speed: SimdReal, xg: &[SimdReal; D]) -> bool {
    let mut ok = speed.simd_le(SimdReal::splat(ctx.max_speed.min(Real::MAX)));
    for (a, x) in xg.iter().enumerate() {
        ok = ok & x.simd_ge(SimdReal::splat(ctx.lo)) & x.simd_le(SimdReal::splat(ctx.hi[a]));
    }
    ok.all()
}

#[cfg(test)]
#[path = "batch_tests.rs"]
mod tests;
