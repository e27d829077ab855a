//! The vector (8-lane `f32x8`) scatter and gather of the MLS-MPM fast path, for D = 2 and 3.
//!
//! These run on a block's tile stored **node-major**: node `t` holds its four floats at
//! `4 t .. 4 t + 4` (P2G: mass and momentum, a zero fourth float in 2D; G2P: velocity and
//! zeros). One `f32x8` is then two neighbouring nodes of a row with all their channels, and a
//! stencil row of three (quadratic) or four (cubic) nodes is two or three such **pairs**,
//! always starting at an even node: the stencil's first node `b_x` is rounded down to even and
//! the weights are shifted by `s = b_x & 1` into the pair lanes (the lanes outside the stencil
//! get weight zero).
//!
//! The even start is what makes the scatter fast, not only the width: a particle's 32-byte
//! read-modify-write of a pair then always covers exactly the bytes an earlier particle's
//! store to that pair covered, so the store forwards to the load. With rows starting at `b_x`
//! itself (odd half the time) the accesses of successive particles overlap partially and the
//! load waits for the store to reach the cache: measured 5 to 6 times slower per particle on
//! the development machine (docs/benchmarks.md).
//!
//! The arithmetic is that of [`crate::fast`] (the 4-lane scalar-per-lane reference the tests
//! compare against) regrouped: P2G adds `w_i (b + A_bar o_i)` for every node of a pair in one
//! fused multiply-add, G2P accumulates per-pair partial sums over rows and reduces the two
//! halves at the end. The two paths agree to rounding, not bit for bit.

use crate::fast::{T2, T3};
use firn_math::Real;
use wide::f32x8;

/// Floats per node of a node-major tile.
pub(crate) const NODE: usize = 4;
/// Node-major 3D tile length (`8^3` nodes x [`NODE`]).
pub(crate) const I3: usize = NODE * T3;
/// Node-major 2D tile length (`8^2` nodes x [`NODE`]).
pub(crate) const I2: usize = NODE * T2;
/// Most pairs a stencil row covers (cubic with an odd first node: 4 + 1 nodes).
const MAX_PAIRS: usize = 3;

/// Pairs per stencil row for kernel width `width`: 2 for the quadratic (3 nodes, shifted by at
/// most one), 3 for the cubic.
#[inline(always)]
const fn pairs(width: usize) -> usize {
    width / 2 + 1
}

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

/// A row's x weights and node offsets per pair, for a stencil whose first node is `bx` within
/// its tile row.
struct Row {
    /// Tile node of the row's first pair (`bx` rounded down to even), without the y, z part.
    shift: usize,
    /// Per pair: `[w_a x4, w_b x4]` of its two nodes (zero outside the stencil).
    w: [f32x8; MAX_PAIRS],
    /// Per pair: its two nodes' offsets from the stencil's first node, `[o_a x4, o_b x4]`.
    o: [f32x8; MAX_PAIRS],
}

/// Per shift `s` and pair `p`: the pair's node offsets from the stencil's first node,
/// `2 p - s` and `2 p + 1 - s`, each in four lanes.
const OFFSETS: [[f32x8; MAX_PAIRS]; 2] = {
    let mut t = [[f32x8::ZERO; MAX_PAIRS]; 2];
    let mut s = 0;
    while s < 2 {
        let mut p = 0;
        while p < MAX_PAIRS {
            let (a, b) = ((2 * p) as Real - s as Real, (2 * p + 1) as Real - s as Real);
            t[s][p] = f32x8::new([a, a, a, a, b, b, b, b]);
            p += 1;
        }
        s += 1;
    }
    t
};

#[inline(always)]
fn row(width: usize, wx: &[Real; 4], bx: usize) -> Row {
    let s = bx & 1;
    let mut ws = [0.0; 2 * MAX_PAIRS];
    ws[s..s + width].copy_from_slice(&wx[..width]);
    let mut w = [f32x8::ZERO; MAX_PAIRS];
    for p in 0..pairs(width) {
        let (a, b) = (ws[2 * p], ws[2 * p + 1]);
        w[p] = f32x8::new([a, a, a, a, b, b, b, b]);
    }
    Row {
        shift: s,
        w,
        o: OFFSETS[s],
    }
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
    let r = row(width, &w[0], tbase & 7);
    let first = tbase - r.shift;
    // Per pair: the value at offset 0 plus the x ramp `cols[0] o`.
    let cx = mom3(cols[0]);
    let mut ramp = [f32x8::ZERO; MAX_PAIRS];
    for p in 0..pairs(width) {
        ramp[p] = cx * r.o[p];
    }
    let (cy, cz) = (mom3(cols[1]), mom3(cols[2]));
    let mut pk = twice([m, b[0], b[1], b[2]]);
    for k in 0..width {
        let mut pj = pk;
        for j in 0..width {
            let wjk = f32x8::splat(w[1][j] * w[2][k]);
            let at = NODE * ((first + 8 * j + 64 * k) & (T3 - 1));
            for p in 0..pairs(width) {
                let f = at + 8 * p;
                let d = load(tile, f);
                store(tile, f, (r.w[p] * wjk).mul_add(pj + ramp[p], d));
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
    let r = row(width, &w[0], tbase & 7);
    let first = tbase - r.shift;
    let cx = mom3([cols[0][0], cols[0][1], 0.0]);
    let mut ramp = [f32x8::ZERO; MAX_PAIRS];
    for p in 0..pairs(width) {
        ramp[p] = cx * r.o[p];
    }
    let cy = mom3([cols[1][0], cols[1][1], 0.0]);
    let mut pj = twice([m, b[0], b[1], 0.0]);
    for j in 0..width {
        let wj = f32x8::splat(w[1][j]);
        let at = NODE * ((first + 8 * j) & (T2 - 1));
        for p in 0..pairs(width) {
            let f = at + 8 * p;
            let d = load(tile, f);
            store(tile, f, (r.w[p] * wj).mul_add(pj + ramp[p], d));
        }
        pj += cy;
    }
}

/// The four floats of a node from the two halves of a pair sum.
#[inline(always)]
fn halves(v: f32x8) -> [Real; 4] {
    let a = v.to_array();
    [a[0] + a[4], a[1] + a[5], a[2] + a[6], a[3] + a[7]]
}

/// Gather one particle in 3D from a node-major velocity tile: returns `v = sum w v_i` and the
/// columns of `S = sum w v_i o_i^T`.
#[inline(always)]
pub(crate) fn gather3(
    width: usize,
    w: &[[Real; 4]],
    tbase: usize,
    tile: &[f32; I3],
) -> ([Real; 3], [[Real; 3]; 3]) {
    let r = row(width, &w[0], tbase & 7);
    let first = tbase - r.shift;
    // Per pair: sums over rows of w_y w_z v, of w_y w_z j v and of w_y w_z k v, built per
    // z-slab (sums over j), then over k.
    let mut a = [f32x8::ZERO; MAX_PAIRS];
    let mut aj = [f32x8::ZERO; MAX_PAIRS];
    let mut ak = [f32x8::ZERO; MAX_PAIRS];
    for k in 0..width {
        let mut sa = [f32x8::ZERO; MAX_PAIRS];
        let mut sj = [f32x8::ZERO; MAX_PAIRS];
        for j in 0..width {
            let wj = f32x8::splat(w[1][j]);
            let wjo = f32x8::splat(w[1][j] * j as Real);
            let at = NODE * ((first + 8 * j + 64 * k) & (T3 - 1));
            for p in 0..pairs(width) {
                let v = load(tile, at + 8 * p);
                sa[p] = wj.mul_add(v, sa[p]);
                sj[p] = wjo.mul_add(v, sj[p]);
            }
        }
        let wk = f32x8::splat(w[2][k]);
        let wko = f32x8::splat(w[2][k] * k as Real);
        for p in 0..pairs(width) {
            a[p] = wk.mul_add(sa[p], a[p]);
            aj[p] = wk.mul_add(sj[p], aj[p]);
            ak[p] = wko.mul_add(sa[p], ak[p]);
        }
    }
    let (mut v, mut sx, mut sy, mut sz) = (f32x8::ZERO, f32x8::ZERO, f32x8::ZERO, f32x8::ZERO);
    for p in 0..pairs(width) {
        v = r.w[p].mul_add(a[p], v);
        sx = (r.w[p] * r.o[p]).mul_add(a[p], sx);
        sy = r.w[p].mul_add(aj[p], sy);
        sz = r.w[p].mul_add(ak[p], sz);
    }
    let (v, sx, sy, sz) = (halves(v), halves(sx), halves(sy), halves(sz));
    (
        [v[0], v[1], v[2]],
        [
            [sx[0], sx[1], sx[2]],
            [sy[0], sy[1], sy[2]],
            [sz[0], sz[1], sz[2]],
        ],
    )
}

/// Gather one particle in 2D from a node-major velocity tile (`[vx, vy, 0, 0]` per node).
#[inline(always)]
pub(crate) fn gather2(
    width: usize,
    w: &[[Real; 4]],
    tbase: usize,
    tile: &[f32; I2],
) -> ([Real; 2], [[Real; 2]; 2]) {
    let r = row(width, &w[0], tbase & 7);
    let first = tbase - r.shift;
    let mut a = [f32x8::ZERO; MAX_PAIRS];
    let mut aj = [f32x8::ZERO; MAX_PAIRS];
    for j in 0..width {
        let wj = f32x8::splat(w[1][j]);
        let wjo = f32x8::splat(w[1][j] * j as Real);
        let at = NODE * ((first + 8 * j) & (T2 - 1));
        for p in 0..pairs(width) {
            let v = load(tile, at + 8 * p);
            a[p] = wj.mul_add(v, a[p]);
            aj[p] = wjo.mul_add(v, aj[p]);
        }
    }
    let (mut v, mut sx, mut sy) = (f32x8::ZERO, f32x8::ZERO, f32x8::ZERO);
    for p in 0..pairs(width) {
        v = r.w[p].mul_add(a[p], v);
        sx = (r.w[p] * r.o[p]).mul_add(a[p], sx);
        sy = r.w[p].mul_add(aj[p], sy);
    }
    let (v, sx, sy) = (halves(v), halves(sx), halves(sy));
    ([v[0], v[1]], [[sx[0], sx[1]], [sy[0], sy[1]]])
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
