//! The batched P2G and G2P against one particle at a time, bit for bit: P2G against the
//! per-particle preparation and scatter it replaced, G2P against batches of one particle
//! (seven padding lanes) and, to rounding, against the one-particle scalar reference. Block
//! sizes 1 to 19 cover full, partial and single batches.

use super::*;
use crate::config::{Lanes, Transfer};
use crate::slots::Slots;
use crate::stencil::stencil;
use crate::test_rng::Lcg;
use crate::transfer::{Fault, prepare};
use firn_material::Fluid;
use firn_math::{Cubic, Matrix, Quadratic};

fn ctx<const D: usize>() -> StepCtx<D> {
    StepCtx {
        origin: Vector::<D>::from_element(-0.25),
        dx: 0.125,
        inv_dx: 8.0,
        dt: 1e-3,
        transfer: Transfer::Mls,
        lo: 1.0,
        hi: Vector::<D>::from_element(60.0),
        max_speed: 1e3,
        min_volume_ratio: 0.0,
        lanes: Lanes::Vector,
        mirrors: Default::default(),
    }
}

/// `n` particles binned in `block` (their first stencil node in the block), moving, sheared
/// and compressed; the order visits them in reverse, as a re-binned body does.
#[allow(clippy::type_complexity)] // the four particle arrays and the order
fn particles<K: Kernel, const D: usize>(
    n: usize,
    block: &[i32; D],
    seed: u64,
) -> (
    Vec<u32>,
    Vec<Vector<D>>,
    Vec<Vector<D>>,
    Vec<Matrix<D>>,
    Vec<Real>,
) {
    let c = ctx::<D>();
    let mut rng = Lcg(seed);
    let lo = if K::WIDTH == 3 { 0.5 } else { 1.0 };
    let x = (0..n)
        .map(|_| {
            Vector::<D>::from_fn(|a, _| {
                let xg = (block[a] * 4) as Real + (lo + 4.0 * rng.next()).min(lo + 3.999);
                xg * c.dx + c.origin[a]
            })
        })
        .collect();
    let v = (0..n)
        .map(|_| Vector::<D>::from_fn(|_, _| rng.signed()))
        .collect();
    let cm = (0..n)
        .map(|_| Matrix::<D>::from_fn(|_, _| 4.0 * rng.signed()))
        .collect();
    let j = (0..n).map(|_| 0.8 + 0.4 * rng.next()).collect();
    (((0..n as u32).rev()).collect(), x, v, cm, j)
}

fn water() -> Fluid {
    Fluid::new(1e4, 7.0, 1000.0).expect("valid water")
}

/// Batched P2G against `prepare` and the node-pair scatter per particle.
fn p2g_matches<K: Kernel, const D: usize>()
where
    Fluid: Constitutive<D, State = Real>,
{
    let (c, material, block) = (ctx::<D>(), water(), [1i32; D]);
    let len = if D == 3 { I3 } else { I2 };
    for n in 1..20 {
        let (idx, x, v, cm, s) = particles::<K, D>(n, &block, n as u64);
        let p = BlockParticles {
            idx: &idx,
            x: &x,
            v: &v,
            c: &cm,
            s: &s,
        };
        let mut got = vec![0.0; (1 + D) * len / lanes::NODE];
        p2g::<K, Fluid, D>(&c, &material, (2.0, 0.5), &block, &p, &mut got);
        let mut nm = [0.0f32; I3];
        for k in 0..n {
            let (st, b, abar, _) =
                prepare::<K, Fluid, D, false>(&c, &material, (2.0, 0.5, 1.0), &block, &p, k);
            if let (3, Ok(t)) = (D, <&mut [f32; I3]>::try_from(&mut nm[..])) {
                let col = |j: usize| [abar[(0, j)], abar[(1, j)], abar[(2, j)]];
                let (b, cols) = ([b[0], b[1], b[2]], [col(0), col(1), col(2)]);
                lanes::scatter3(K::WIDTH, &st.w, st.tile_base, 2.0, b, cols, t);
            }
            if let (2, Ok(t)) = (D, <&mut [f32; I2]>::try_from(&mut nm[..I2])) {
                let cols = [[abar[(0, 0)], abar[(1, 0)]], [abar[(0, 1)], abar[(1, 1)]]];
                lanes::scatter2(K::WIDTH, &st.w, st.tile_base, 2.0, [b[0], b[1]], cols, t);
            }
        }
        let mut want = vec![0.0; got.len()];
        lanes::to_channels(&nm[..len], 1 + D, &mut want);
        assert!(want.iter().any(|&w| w != 0.0));
        let same = got
            .iter()
            .zip(&want)
            .all(|(g, w)| g.to_bits() == w.to_bits());
        assert!(same, "{D}D width {}: {n} particles differ", K::WIDTH);
    }
}

/// What G2P leaves of a particle: x, v, C, J, move code.
type After<const D: usize> = (Vector<D>, Vector<D>, Matrix<D>, Real, u8);

/// G2P of the particles `keep` of a block of `n` (in binned order), one batch run over them,
/// under the speed cap `max_speed`; with `reference`, the one-particle scalar path
/// (`Lanes::Scalar`) on the channel-major tile.
fn run_g2p<K: Kernel, const D: usize>(
    n: usize,
    keep: &[usize],
    tile: &[f32],
    (reference, max_speed): (bool, Real),
) -> (Vec<After<D>>, G2pOutcome)
where
    Fluid: Constitutive<D, State = Real>,
{
    let (mut c, material, block) = (ctx::<D>(), water(), [1i32; D]);
    c.max_speed = max_speed;
    let (order, x, v, cm, s) = particles::<K, D>(n, &block, 99);
    let pick = |k: usize| order[k] as usize;
    let mut x: Vec<_> = keep.iter().map(|&k| x[pick(k)]).collect();
    let mut v: Vec<_> = keep.iter().map(|&k| v[pick(k)]).collect();
    let mut cm: Vec<_> = keep.iter().map(|&k| cm[pick(k)]).collect();
    let mut s: Vec<_> = keep.iter().map(|&k| s[pick(k)]).collect();
    let idx: Vec<u32> = (0..keep.len() as u32).collect();
    let mut code = vec![0u8; keep.len()];
    let slots = Slots::new(&idx, &mut x, &mut v, &mut cm, &mut s).expect("identity order");
    let mut p = BlockParticlesMut {
        slots,
        code: &mut code,
    };
    let out = if reference {
        c.lanes = Lanes::Scalar;
        let mut channels = vec![0.0; tile.len()];
        lanes::to_channels(tile, D, &mut channels);
        crate::transfer::g2p_block::<K, Fluid, D, false>(&c, &material, &block, p, &channels)
    } else {
        g2p::<K, Fluid, D>(&c, &material, &block, &mut p, tile)
    };
    let after = (0..keep.len())
        .map(|i| (x[i], v[i], cm[i], s[i], code[i]))
        .collect();
    (after, out)
}

/// A tile of random velocities in `[-1, 1]` per component (node-major, zero padding floats).
fn random_tile<const D: usize>() -> Vec<f32> {
    let mut rng = Lcg(3);
    let len = if D == 3 { I3 } else { I2 };
    (0..len)
        .map(|t| {
            if t % lanes::NODE < D {
                rng.signed()
            } else {
                0.0
            }
        })
        .collect()
}

fn g2p_matches<K: Kernel, const D: usize>()
where
    Fluid: Constitutive<D, State = Real>,
{
    let tile = random_tile::<D>();
    let cap = ctx::<D>().max_speed;
    for n in 1..20 {
        let all: Vec<usize> = (0..n).collect();
        let (batched, out) = run_g2p::<K, D>(n, &all, &tile, (false, cap));
        assert!(out.fault.is_none(), "{:?}", out.fault);
        let fastest = out.max_speed;
        let (reference, _) = run_g2p::<K, D>(n, &all, &tile, (true, cap));
        for (k, (a, r)) in batched.iter().zip(&reference).enumerate() {
            // The gathers agree to 1e-5 of their largest term (lanes_tests.rs); C scales them
            // by D^-1 / dx, so each entry is held to 1e-5 of its largest entry (at least 1).
            let close = |g: &[Real], w: &[Real], what: &str| {
                let scale = w.iter().fold(1.0 as Real, |m, v| m.max(v.abs()));
                for (g, w) in g.iter().zip(w) {
                    assert!(
                        (g - w).abs() <= 1e-5 * scale,
                        "{what} of {k} of {n}: {g} against {w}"
                    );
                }
            };
            close(a.0.as_slice(), r.0.as_slice(), "x");
            close(a.1.as_slice(), r.1.as_slice(), "v");
            close(a.2.as_slice(), r.2.as_slice(), "C");
            close(&[a.3], &[r.3], "J");
            assert_eq!(a.4, r.4, "move code of {k} of {n}");
        }
        let mut max = 0.0 as Real;
        for k in 0..n {
            let (one, out) = run_g2p::<K, D>(n, &[k], &tile, (false, cap));
            max = max.max(out.max_speed);
            let (a, b) = (batched[k], one[0]);
            let bits = |m: &[Real]| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(a.0.as_slice()),
                bits(b.0.as_slice()),
                "x of {k} of {n}"
            );
            assert_eq!(
                bits(a.1.as_slice()),
                bits(b.1.as_slice()),
                "v of {k} of {n}"
            );
            assert_eq!(
                bits(a.2.as_slice()),
                bits(b.2.as_slice()),
                "C of {k} of {n}"
            );
            assert_eq!(a.3.to_bits(), b.3.to_bits(), "J of {k} of {n}");
            assert_eq!(a.4, b.4, "move code of {k} of {n}");
        }
        assert_eq!(fastest.to_bits(), max.to_bits(), "fastest of {n}");
    }
}

#[test]
fn batched_p2g_gives_the_bits_of_one_particle_at_a_time() {
    p2g_matches::<Quadratic, 3>();
    p2g_matches::<Cubic, 3>();
    p2g_matches::<Quadratic, 2>();
    p2g_matches::<Cubic, 2>();
}

#[test]
fn every_lane_of_a_g2p_batch_gives_the_bits_of_a_batch_of_one() {
    g2p_matches::<Quadratic, 3>();
    g2p_matches::<Cubic, 3>();
    g2p_matches::<Quadratic, 2>();
    g2p_matches::<Cubic, 2>();
}

#[test]
fn the_batch_stencil_is_the_particle_stencil() {
    let block = [2i32, 1, 3];
    let (_, x, ..) = particles::<Quadratic, 3>(8, &block, 5);
    let c = ctx::<3>();
    let (_, xg) = positions(&c, 8, |l| x[l]);
    let st = Stencils::<3>::new::<Quadratic>(&xg, &block);
    for (l, p) in x.iter().enumerate() {
        let one = stencil::<Quadratic, 3>(&((p - c.origin) * c.inv_dx), &block);
        assert_eq!(st.tile_base[l], one.tile_base);
        assert_eq!(st.weights(l), one.w);
        for a in 0..3 {
            assert_eq!(st.fx[a].to_array()[l].to_bits(), one.fx[a].to_bits());
        }
    }
}

/// A batch with lanes over the speed cap next to calm ones (the guard's lane test fails, so
/// each lane runs the whole fault chain) reports the first binned particle over the cap, as
/// the scalar path does, and moves every particle to the same block; under a cap no lane
/// reaches, neither path reports a fault.
fn a_runaway_lane_is_found<K: Kernel, const D: usize>()
where
    Fluid: Constitutive<D, State = Real>,
{
    let tile = random_tile::<D>();
    for n in [5usize, 8, 13, 19] {
        let all: Vec<usize> = (0..n).collect();
        let (free, out) = run_g2p::<K, D>(n, &all, &tile, (false, 1e3));
        assert!(out.fault.is_none());
        // A cap between the slowest and the fastest particle of the block.
        let mut speeds: Vec<Real> = free.iter().map(|a| a.1.norm()).collect();
        speeds.sort_by(Real::total_cmp);
        let cap = 0.5 * (speeds[0] + speeds[n - 1]);
        let (batched, got) = run_g2p::<K, D>(n, &all, &tile, (false, cap));
        let (reference, want) = run_g2p::<K, D>(n, &all, &tile, (true, cap));
        let first = free.iter().position(|a| a.1.norm() > cap);
        assert_eq!(got.fault.map(|f| f.0), first, "faulty particle of {n}");
        assert_eq!(
            got.fault.map(|f| f.0),
            want.fault.map(|f| f.0),
            "scalar path, {n}"
        );
        assert!(
            matches!(got.fault, Some((_, Fault::Runaway(_)))),
            "{:?}",
            got.fault
        );
        for (k, (a, r)) in batched.iter().zip(&reference).enumerate() {
            assert_eq!(a.4, r.4, "move code of {k} of {n}");
        }
    }
}

#[test]
fn a_runaway_lane_among_calm_ones_is_the_fault_the_scalar_path_reports() {
    a_runaway_lane_is_found::<Quadratic, 3>();
    a_runaway_lane_is_found::<Cubic, 3>();
    a_runaway_lane_is_found::<Quadratic, 2>();
    a_runaway_lane_is_found::<Cubic, 2>();
}
