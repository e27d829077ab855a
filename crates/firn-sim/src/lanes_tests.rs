//! The vector kernels against the 4-lane reference of `fast.rs`, per kernel and dimension.
//!
//! Tolerance: both paths add the same products in the same node order, grouped differently
//! (the vector path forms `w_x w_yz` before multiplying by the value, the reference folds
//! `w_yz` into the row weights first), so every node and every gathered sum agrees to a few
//! units in the last place of the largest term: 1e-5 relative to the largest magnitude.

use super::*;
use crate::fast;
use crate::test_rng::Lcg;
use firn_math::{Cubic, Kernel, Quadratic};

/// Node-major tile from `channels` channel-major channels (the other floats of a node zero).
fn to_nodes(channel_major: &[f32], channels: usize, out: &mut [f32]) {
    let nodes = out.len() / NODE;
    for (n, node) in out.chunks_exact_mut(NODE).enumerate() {
        for c in 0..NODE {
            node[c] = if c < channels {
                channel_major[c * nodes + n]
            } else {
                0.0
            };
        }
    }
}

/// The four floats of a node from a pair sum: lane `c` plus lane `4 + c`.
fn halves(v: f32x8) -> [Real; 4] {
    let a = v.to_array();
    [a[0] + a[4], a[1] + a[5], a[2] + a[6], a[3] + a[7]]
}

/// Per-axis weights and the tile node of the first stencil node of a particle at `xg` (grid
/// units) in the block at the origin.
fn stencil<K: Kernel, const D: usize>(xg: [Real; D]) -> ([[Real; 4]; D], usize) {
    let mut w = [[0.0; 4]; D];
    let (mut tbase, mut scale) = (0, 1);
    for a in 0..D {
        let wt = K::weights(xg[a]);
        assert!((0..4).contains(&wt.base), "binned in block 0");
        w[a] = wt.w;
        tbase += wt.base as usize * scale;
        scale *= 8;
    }
    (w, tbase)
}

/// A particle anywhere in block 0 (first stencil node in 0..4 on every axis).
fn position<K: Kernel, const D: usize>(rng: &mut Lcg) -> [Real; D] {
    let lo = if K::WIDTH == 3 { 0.5 } else { 1.0 };
    let mut x = [0.0; D];
    for a in 0..D {
        x[a] = (lo + 4.0 * rng.next()).min(lo + 3.999);
    }
    x
}

fn assert_close(what: &str, got: &[f32], want: &[f32]) {
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "{what}: the reference is all zero");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-5 * scale,
            "{what}: entry {i} is {g}, the reference {w} (scale {scale})"
        );
    }
}

fn scatter_matches<K: Kernel>() {
    let mut rng = Lcg(7);
    let mut nm = [0.0f32; I3];
    let (mut m, mut x, mut y, mut z) = ([0.0; T3], [0.0; T3], [0.0; T3], [0.0; T3]);
    for _ in 0..300 {
        let (w, tbase) = stencil::<K, 3>(position::<K, 3>(&mut rng));
        let mass = 0.5 + rng.next();
        let b = [rng.signed(), rng.signed(), rng.signed()];
        let mut cols = [[0.0; 3]; 3];
        for col in cols.iter_mut() {
            for v in col.iter_mut() {
                *v = rng.signed();
            }
        }
        scatter3(K::WIDTH, &w, tbase, mass, b, cols, &mut nm);
        fast::scatter3(
            K::WIDTH,
            &w,
            tbase,
            mass,
            b,
            cols,
            &mut m,
            &mut x,
            &mut y,
            &mut z,
        );
    }
    let mut got = vec![0.0; 4 * T3];
    to_channels(&nm, 4, &mut got);
    let want: Vec<f32> = [m, x, y, z].concat();
    assert_close(&format!("scatter3, width {}", K::WIDTH), &got, &want);
}

fn scatter2_matches<K: Kernel>() {
    let mut rng = Lcg(11);
    let mut nm = [0.0f32; I2];
    let (mut m, mut x, mut y) = ([0.0; T2], [0.0; T2], [0.0; T2]);
    for _ in 0..100 {
        let (w, tbase) = stencil::<K, 2>(position::<K, 2>(&mut rng));
        let mass = 0.5 + rng.next();
        let b = [rng.signed(), rng.signed()];
        let cols = [[rng.signed(), rng.signed()], [rng.signed(), rng.signed()]];
        scatter2(K::WIDTH, &w, tbase, mass, b, cols, &mut nm);
        fast::scatter2(K::WIDTH, &w, tbase, mass, b, cols, &mut m, &mut x, &mut y);
    }
    let mut got = vec![0.0; 3 * T2];
    to_channels(&nm, 3, &mut got);
    let want: Vec<f32> = [m, x, y].concat();
    assert_close(&format!("scatter2, width {}", K::WIDTH), &got, &want);
}

fn gather_matches<K: Kernel>() {
    let mut rng = Lcg(3);
    let chans: Vec<f32> = (0..3 * T3).map(|_| rng.signed()).collect();
    let mut nm = [0.0f32; I3];
    to_nodes(&chans, 3, &mut nm);
    let (vx, rest) = chans.split_at(T3);
    let (vy, vz) = rest.split_at(T3);
    let (vx, vy, vz) = (
        vx.try_into().unwrap(),
        vy.try_into().unwrap(),
        vz.try_into().unwrap(),
    );
    for _ in 0..200 {
        let (w, tbase) = stencil::<K, 3>(position::<K, 3>(&mut rng));
        let [v, s @ ..] = gather3(K::WIDTH, &w, tbase, &nm).map(halves);
        let (v, s) = (&v[..3], s.map(|c| [c[0], c[1], c[2]]));
        let (rv, rs) = fast::gather3(K::WIDTH, &w, tbase, vx, vy, vz);
        let what = format!("gather3, width {}", K::WIDTH);
        assert_close(&what, v, &rv);
        assert_close(&what, &s.concat(), &rs.concat());
    }
}

fn gather2_matches<K: Kernel>() {
    let mut rng = Lcg(5);
    let chans: Vec<f32> = (0..2 * T2).map(|_| rng.signed()).collect();
    let mut nm = [0.0f32; I2];
    to_nodes(&chans, 2, &mut nm);
    let (vx, vy) = chans.split_at(T2);
    let (vx, vy) = (vx.try_into().unwrap(), vy.try_into().unwrap());
    for _ in 0..100 {
        let (w, tbase) = stencil::<K, 2>(position::<K, 2>(&mut rng));
        let [v, s @ ..] = gather2(K::WIDTH, &w, tbase, &nm).map(halves);
        let (v, s) = (&v[..2], s.map(|c| [c[0], c[1]]));
        let (rv, rs) = fast::gather2(K::WIDTH, &w, tbase, vx, vy);
        let what = format!("gather2, width {}", K::WIDTH);
        assert_close(&what, v, &rv);
        assert_close(&what, &s.concat(), &rs.concat());
    }
}

#[test]
fn scatter3_matches_the_four_lane_reference() {
    scatter_matches::<Quadratic>();
    scatter_matches::<Cubic>();
}

#[test]
fn scatter2_matches_the_four_lane_reference() {
    scatter2_matches::<Quadratic>();
    scatter2_matches::<Cubic>();
}

#[test]
fn gather3_matches_the_four_lane_reference() {
    gather_matches::<Quadratic>();
    gather_matches::<Cubic>();
}

#[test]
fn gather2_matches_the_four_lane_reference() {
    gather2_matches::<Quadratic>();
    gather2_matches::<Cubic>();
}

#[test]
fn the_node_major_layout_round_trips() {
    let chans: Vec<f32> = (0..3 * T3).map(|i| i as f32).collect();
    let mut nm = [1.0f32; I3];
    to_nodes(&chans, 3, &mut nm);
    assert_eq!(
        &nm[..8],
        &[0.0, 512.0, 1024.0, 0.0, 1.0, 513.0, 1025.0, 0.0]
    );
    let mut back = vec![0.0; 3 * T3];
    to_channels(&nm, 3, &mut back);
    assert_eq!(back, chans);
}
