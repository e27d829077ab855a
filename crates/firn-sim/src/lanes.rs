//! The vector (8-lane `f32x8`) scatter and gather of the MLS-MPM fast path, for D = 2 and 3.
//!
//! These run on a block's tile stored **node-major**: node `t` holds its four floats at
//! `4 t .. 4 t + 4` (P2G: mass and momentum, a zero fourth float in 2D; G2P: velocity and
//! zeros). One `f32x8` is then two neighbouring nodes of a row with all their channels, and a
//! stencil row of three (quadratic, a zero fourth weight) or four (cubic) nodes is two such
//! **pairs**, starting at the stencil's first node `b_x` (`b_x <= 3`, so both stay in the
//! tile row).
//!
//! The gain over the reference is in the instruction count: a pair carries both nodes' mass
//! and momentum, so a row is two load / multiply / fused multiply-add / store groups,
//! where the reference builds each 4-lane row of each channel lane by lane (measured in
//! docs/algorithms.md sec. 5).
//!
//! The arithmetic is that of [`crate::fast`] (the 4-lane scalar-per-lane reference the tests
//! compare against) regrouped: P2G adds `w_i (b + A_bar o_i)` for every node of a pair in one
//! fused multiply-add, G2P accumulates per-pair partial sums over rows and returns them; the
//! caller adds the two halves (`batch.rs`, after transposing a batch of eight particles). The
//! two paths agree to rounding, not bit for bit.

use crate::fast::{T2, T3};
use firn_math::Real;
use wide::f32x8;

/// Floats per node of a node-major tile.
pub(crate) const NODE: usize = 4;
/// Node-major 3D tile length (`8^3` nodes x [`NODE`]).
pub(crate) const I3: usize = NODE * T3;
/// Node-major 2D tile length (`8^2` nodes x [`NODE`]).
pub(crate) const I2: usize = NODE * T2;
/// Pairs per stencil row: four nodes, the quadratic kernel's fourth with weight zero.
const PAIRS: usize = 2;

/// Per pair: its two nodes' offsets from the stencil's first node, each in four lanes.
const OFFSETS: [f32x8; PAIRS] = [
    f32x8::new([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]),
    f32x8::new([2.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0]),
];

#[inline(always)]
fn load(t: &[f32], at: usize) -> f32x8 {
    let mut a = [0.0f32; 8];
    a.copy_from_slice(&t[at..at + 8]);
    f32x8::new(a)
}

#[inline(always)]
fn store(t: &mut [f32], at: usize, v: f32x8) {
    t[at..at + 8].copy_from_slice(&v.to_array());
}

/// Per pair: `[w_a x4, w_b x4]`, the x weights of its two nodes.
#[inline(always)]
fn pair_weights(wx: &[Real; 4]) -> [f32x8; PAIRS] {
    let pair = |a: Real, b: Real| f32x8::new([a, a, a, a, b, b, b, b]);
    [pair(wx[0], wx[1]), pair(wx[2], wx[3])]
}

/// `[m, v0, v1, v2]` twice: a node's four floats for both nodes of a pair.
#[inline(always)]
fn twice(a: [Real; 4]) -> f32x8 {
    f32x8::new([a[0], a[1], a[2], a[3], a[0], a[1], a[2], a[3]])
}

/// Momentum lanes only (the mass lanes zero): `[0, c0, c1, c2]` twice.
#[inline(always)]
fn mom3(c: [Real; 3]) -> f32x8 {
    twice([0.0, c[0], c[1], c[2]])
}

/// Scatter one particle in 3D into a node-major tile: `mass += w m`,
/// `mom += w (b + cols o)`; `tbase` is the tile node of the stencil's first node.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the hot loop's operands, flat on purpose
pub(crate) fn scatter3(
    width: usize,
    w: &[[Real; 4]],
    tbase: usize,
    m: Real,
    b: [Real; 3],
    cols: [[Real; 3]; 3],
    tile: &mut [f32; I3],
) {
    let wx = pair_weights(&w[0]);
    // Per pair: the x ramp `cols[0] o` added to the value at offset 0.
    let cx = mom3(cols[0]);
    let ramp = [cx * OFFSETS[0], cx * OFFSETS[1]];
    let (cy, cz) = (mom3(cols[1]), mom3(cols[2]));
    let mut pk = twice([m, b[0], b[1], b[2]]);
    for k in 0..width {
        let mut pj = pk;
        for j in 0..width {
            let wjk = f32x8::splat(w[1][j] * w[2][k]);
            let at = NODE * ((tbase + 8 * j + 64 * k) & (T3 - 1));
            for p in 0..PAIRS {
                let f = at + 8 * p;
                let d = load(tile, f);
                store(tile, f, (wx[p] * wjk).mul_add(pj + ramp[p], d));
            }
            pj += cy;
        }
        pk += cz;
    }
}

/// Scatter one particle in 2D into a node-major tile (`[m, px, py, 0]` per node).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the hot loop's operands, flat on purpose
pub(crate) fn scatter2(
    width: usize,
    w: &[[Real; 4]],
    tbase: usize,
    m: Real,
    b: [Real; 2],
    cols: [[Real; 2]; 2],
    tile: &mut [f32; I2],
) {
    let wx = pair_weights(&w[0]);
    let cx = mom3([cols[0][0], cols[0][1], 0.0]);
    let ramp = [cx * OFFSETS[0], cx * OFFSETS[1]];
    let cy = mom3([cols[1][0], cols[1][1], 0.0]);
    let mut pj = twice([m, b[0], b[1], 0.0]);
    for j in 0..width {
        let wj = f32x8::splat(w[1][j]);
        let at = NODE * ((tbase + 8 * j) & (T2 - 1));
        for p in 0..PAIRS {
            let f = at + 8 * p;
            let d = load(tile, f);
            store(tile, f, (wx[p] * wj).mul_add(pj + ramp[p], d));
        }
        pj += cy;
    }
}

/// Gather one particle in 3D from a node-major velocity tile: returns the **pair sums** of
/// `v = sum w v_i` and of the columns of `S = sum w v_i o_i^T` (`[v, S e_x, S e_y, S e_z]`):
/// each is a node's four floats twice, and float `c` of the sum is lane `c` plus lane `4 + c`
/// (the batch adds the halves after transposing eight particles, `batch.rs`).
#[inline(always)]
pub(crate) fn gather3(width: usize, w: &[[Real; 4]], tbase: usize, tile: &[f32; I3]) -> [f32x8; 4] {
    let wx = pair_weights(&w[0]);
    // Per pair: sums over rows of w_y w_z v, of w_y w_z j v and of w_y w_z k v, built per
    // z-slab (sums over j), then over k.
    let mut a = [f32x8::ZERO; PAIRS];
    let mut aj = [f32x8::ZERO; PAIRS];
    let mut ak = [f32x8::ZERO; PAIRS];
    for k in 0..width {
        let mut sa = [f32x8::ZERO; PAIRS];
        let mut sj = [f32x8::ZERO; PAIRS];
        for j in 0..width {
            let wj = f32x8::splat(w[1][j]);
            let wjo = f32x8::splat(w[1][j] * j as Real);
            let at = NODE * ((tbase + 8 * j + 64 * k) & (T3 - 1));
            for p in 0..PAIRS {
                let v = load(tile, at + 8 * p);
                sa[p] = wj.mul_add(v, sa[p]);
                sj[p] = wjo.mul_add(v, sj[p]);
            }
        }
        let wk = f32x8::splat(w[2][k]);
        let wko = f32x8::splat(w[2][k] * k as Real);
        for p in 0..PAIRS {
            a[p] = wk.mul_add(sa[p], a[p]);
            aj[p] = wk.mul_add(sj[p], aj[p]);
            ak[p] = wko.mul_add(sa[p], ak[p]);
        }
    }
    let (mut v, mut sx, mut sy, mut sz) = (f32x8::ZERO, f32x8::ZERO, f32x8::ZERO, f32x8::ZERO);
    for p in 0..PAIRS {
        v = wx[p].mul_add(a[p], v);
        sx = (wx[p] * OFFSETS[p]).mul_add(a[p], sx);
        sy = wx[p].mul_add(aj[p], sy);
        sz = wx[p].mul_add(ak[p], sz);
    }
    [v, sx, sy, sz]
}

/// Gather one particle in 2D from a node-major velocity tile (`[vx, vy, 0, 0]` per node): the
/// pair sums `[v, S e_x, S e_y]`, as [`gather3`].
#[inline(always)]
pub(crate) fn gather2(width: usize, w: &[[Real; 4]], tbase: usize, tile: &[f32; I2]) -> [f32x8; 3] {
    let wx = pair_weights(&w[0]);
    let mut a = [f32x8::ZERO; PAIRS];
    let mut aj = [f32x8::ZERO; PAIRS];
    for j in 0..width {
        let wj = f32x8::splat(w[1][j]);
        let wjo = f32x8::splat(w[1][j] * j as Real);
        let at = NODE * ((tbase + 8 * j) & (T2 - 1));
        for p in 0..PAIRS {
            let v = load(tile, at + 8 * p);
            a[p] = wj.mul_add(v, a[p]);
            aj[p] = wjo.mul_add(v, aj[p]);
        }
    }
    let (mut v, mut sx, mut sy) = (f32x8::ZERO, f32x8::ZERO, f32x8::ZERO);
    for p in 0..PAIRS {
        v = wx[p].mul_add(a[p], v);
        sx = (wx[p] * OFFSETS[p]).mul_add(a[p], sx);
        sy = wx[p].mul_add(aj[p], sy);
    }
    [v, sx, sy]
}

/// Channel-major tile (`channels` channels of `nodes` floats) from a node-major one.
pub(crate) fn to_channels(node_major: &[f32], channels: usize, out: &mut [f32]) {
    let nodes = node_major.len() / NODE;
    for (n, node) in node_major.chunks_exact(NODE).enumerate() {
        for c in 0..channels {
            out[c * nodes + n] = node[c];
        }
    }
}

#[cfg(test)]
#[path = "lanes_tests.rs"]
mod tests;
