//! P2G in waves: the particle blocks of all bodies cut into consecutive ranges of the Morton
//! curve, so that only one wave's tiles exist at a time.
//!
//! Each particle block scatters into its own `8^D`-node tile, and the grid folds every block's
//! sources in key order ([`firn_grid::SparseGrid::fold_wave`]). Holding every tile at once
//! costs 26 bytes per particle (fluid-1m); a wave of a few hundred blocks holds about 1 MiB,
//! stays in cache between the scatter and the fold, and gives the same bits as one wave of
//! everything (the fold order does not depend on the waves).

use firn_grid::BlockKey;
use std::ops::Range;

/// Particle blocks per wave and thread: enough that the threads' shares of a wave even out
/// (blocks differ in particle count) and the two passes per wave cost little to start.
pub const WAVE_BLOCKS_PER_THREAD: usize = 64;

/// Particle blocks whose tiles a P2G on `threads` threads holds at once, out of
/// `particle_blocks` (for memory plans). A rank of a distributed run also holds the tiles of its
/// particle blocks next to other ranks' blocks, which its halo reads after the fold
/// (`kept.rs`).
pub fn tiles_held(particle_blocks: usize, threads: usize) -> usize {
    particle_blocks.min(WAVE_BLOCKS_PER_THREAD * threads.max(1))
}

/// Cut the particle blocks of every set (`keys[set]`, their keys in Morton order, as
/// [`crate::BodyDyn::block_keys`] gives them) into waves of about `per_wave` blocks in all: wave
/// `w` is, per set, the range of its blocks whose keys lie in the wave's key range. Blocks of
/// equal keys in different sets fall in the same wave. `None` for `per_wave` makes one wave
/// of everything.
pub(crate) fn plan(keys: &[&[BlockKey]], per_wave: Option<usize>) -> Vec<Vec<Range<u32>>> {
    let whole = || keys.iter().map(|k| 0..k.len() as u32).collect();
    let total: usize = keys.iter().map(|k| k.len()).sum();
    let per_wave = match per_wave {
        Some(n) if n > 0 && total > n => n,
        _ => return vec![whole()],
    };
    let mut all: Vec<BlockKey> = keys.iter().copied().flatten().copied().collect();
    all.sort_unstable();
    // Wave ends: the key of every `per_wave`-th block, skipping repeats, then past the last.
    let mut ends: Vec<BlockKey> = all
        .iter()
        .skip(per_wave)
        .step_by(per_wave)
        .copied()
        .collect();
    ends.dedup();
    let mut waves = Vec::with_capacity(ends.len() + 1);
    let mut start = vec![0u32; keys.len()];
    for end in ends {
        let wave: Vec<Range<u32>> = keys
            .iter()
            .zip(&mut start)
            .map(|(k, s)| {
                let e = k.partition_point(|x| *x < end) as u32;
                let r = *s..e;
                *s = e;
                r
            })
            .collect();
        waves.push(wave);
    }
    waves.push(
        keys.iter()
            .zip(&start)
            .map(|(k, &s)| s..k.len() as u32)
            .collect(),
    );
    waves
}

/// The last [`plan`] and what it was cut from, kept while the particle blocks and the wave
/// size stay the same, as they do in most steps: cutting the waves sorts every particle
/// block's key.
#[derive(Clone, Debug, Default)]
pub(crate) struct KeptPlan {
    keys: Vec<Vec<BlockKey>>,
    per_wave: Option<usize>,
    waves: Vec<Vec<Range<u32>>>,
}

impl KeptPlan {
    /// The waves [`plan`] cuts from `keys` and `per_wave`, cut again only when either changed.
    pub(crate) fn plan(
        &mut self,
        keys: &[&[BlockKey]],
        per_wave: Option<usize>,
    ) -> &[Vec<Range<u32>>] {
        let same = self.per_wave == per_wave
            && self.keys.len() == keys.len()
            && self.keys.iter().zip(keys).all(|(a, b)| a.as_slice() == *b);
        if !same {
            self.waves = plan(keys, per_wave);
            self.keys = keys.iter().map(|k| k.to_vec()).collect();
            self.per_wave = per_wave;
        }
        &self.waves
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AnyBody, Body, SimConfig, Simulation, Transfer};
    use firn_material::{FixedCorotated, Fluid, Snapshot};
    use firn_math::{KernelKind, Real, Vector};
    use std::sync::Arc;

    /// A fluid ball and an elastic ball overlapping it, of `n^D` particles each on a jittered
    /// lattice, in a simulation with `transfer` and `kernel`.
    fn two_bodies<const D: usize>(n: usize, transfer: Transfer, kernel: KernelKind) -> Simulation<D>
    where
        Fluid: Snapshot<D>,
        FixedCorotated: Snapshot<D>,
    {
        let dx = 1.0 / 48.0;
        let mut cfg = SimConfig::<D>::unit_box(dx);
        cfg.transfer = transfer;
        cfg.kernel = kernel;
        let ball = |centre: Real, seed: u32| {
            let mut x = Vec::new();
            let mut h = seed;
            for i in 0..n.pow(D as u32) {
                let mut p = Vector::<D>::zeros();
                let mut rest = i;
                for a in 0..D {
                    h = h.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                    let jitter = (h >> 8) as Real / (1u32 << 24) as Real - 0.5;
                    p[a] = centre + ((rest % n) as Real + 0.5 * jitter) * dx * 0.5;
                    rest /= n;
                }
                x.push(p);
            }
            let v = x.iter().map(|p| p.map(|c| (c * 37.0).sin())).collect();
            (x, v)
        };
        let (xa, va) = ball(0.2, 1);
        let (xb, vb) = ball(0.3, 2);
        let vol = (dx * 0.5).powi(D as i32);
        let fluid = Fluid::new(1e4, 7.0, 1000.0).expect("valid constants");
        let jelly = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
        let bodies: Vec<AnyBody<D>> = vec![
            Box::new(Body::new("water", fluid, xa, va, vol)),
            Box::new(Body::new("jelly", jelly, xb, vb, vol)),
        ];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool");
        Simulation::new(cfg, bodies, Arc::new(pool)).expect("a valid scene")
    }

    /// The grid after P2G in waves of `per_wave` blocks, as bits.
    fn p2g_bits<const D: usize>(sim: &mut Simulation<D>, per_wave: Option<usize>) -> Vec<u32> {
        sim.p2g_in_waves(1e-4, per_wave, None);
        sim.grid().data().iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn p2g_in_small_waves_gives_the_grid_of_one_wave_bit_for_bit() {
        let mut sim = two_bodies::<3>(24, Transfer::Mls, KernelKind::Quadratic);
        sim.bin();
        let blocks: usize = sim.bodies().iter().map(|b| b.particle_blocks().len()).sum();
        assert!(blocks > 20, "only {blocks} particle blocks");
        let whole = p2g_bits(&mut sim, None);
        assert!(whole.iter().any(|&b| b != 0));
        for per_wave in [1, 3, 7] {
            assert_eq!(
                p2g_bits(&mut sim, Some(per_wave)),
                whole,
                "waves of {per_wave}"
            );
        }
        let mut sim = two_bodies::<2>(40, Transfer::Flip { alpha: 0.95 }, KernelKind::Cubic);
        let whole = p2g_bits(&mut sim, None);
        for per_wave in [1, 4] {
            assert_eq!(
                p2g_bits(&mut sim, Some(per_wave)),
                whole,
                "2D, waves of {per_wave}"
            );
        }
    }

    /// Positions and velocities of every body, as bits.
    fn state_bits<const D: usize>(sim: &Simulation<D>) -> Vec<u32> {
        sim.bodies()
            .iter()
            .flat_map(|b| b.positions().iter().chain(b.velocities()))
            .flat_map(|p| p.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect()
    }

    #[test]
    fn switching_pools_between_steps_changes_no_bit() {
        // Waves are sized by the pool's threads, so each switch changes the waves too.
        let pools: Vec<Arc<rayon::ThreadPool>> = [1, 3, 2]
            .map(|t| {
                Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(t)
                        .build()
                        .expect("a thread pool"),
                )
            })
            .into();
        let mut steady = two_bodies::<3>(16, Transfer::Mls, KernelKind::Quadratic);
        let mut switched = two_bodies::<3>(16, Transfer::Mls, KernelKind::Quadratic);
        for k in 0..6 {
            switched.set_pool(Arc::clone(&pools[k % 3]));
            let dt = steady.stable_dt();
            assert_eq!(dt, switched.stable_dt(), "step {k}");
            steady.step(dt).expect("a stable step");
            switched.step(dt).expect("a stable step");
        }
        assert_eq!(state_bits(&steady), state_bits(&switched));
    }

    #[test]
    fn a_kept_plan_is_cut_again_when_the_blocks_or_the_wave_size_change() {
        let a = morton_keys((0..64).map(|i| [i % 4, (i / 4) % 4, i / 16]));
        let b = morton_keys((0..27).map(|i| [2 + i % 3, 1 + (i / 3) % 3, i / 9]));
        let mut kept = KeptPlan::default();
        for (sets, per_wave) in [
            (vec![&a[..], &b[..]], Some(7)),
            (vec![&a[..], &b[..]], Some(7)),
            (vec![&a[..], &b[..]], Some(5)),
            (vec![&a[..40], &b[..]], Some(5)),
            (vec![&a[..40]], Some(5)),
            (vec![&a[..40]], None),
        ] {
            assert_eq!(kept.plan(&sets, per_wave), plan(&sets, per_wave).as_slice());
        }
    }

    fn cover(blocks: &[&[BlockKey]], waves: &[Vec<Range<u32>>]) {
        for (set, b) in blocks.iter().enumerate() {
            let mut next = 0;
            for w in waves {
                assert_eq!(w[set].start, next, "set {set}: waves must be consecutive");
                next = w[set].end;
            }
            assert_eq!(
                next as usize,
                b.len(),
                "set {set}: waves must cover every block"
            );
        }
        // Every key of a wave lies below every key of the next wave.
        for pair in waves.windows(2) {
            let top = |w: &Vec<Range<u32>>| {
                w.iter()
                    .zip(blocks)
                    .filter(|(r, _)| !r.is_empty())
                    .map(|(r, b)| b[r.end as usize - 1])
                    .max()
            };
            let bottom = |w: &Vec<Range<u32>>| {
                w.iter()
                    .zip(blocks)
                    .filter(|(r, _)| !r.is_empty())
                    .map(|(r, b)| b[r.start as usize])
                    .min()
            };
            if let (Some(t), Some(b)) = (top(&pair[0]), bottom(&pair[1])) {
                assert!(t < b, "wave keys overlap: {t:?} >= {b:?}");
            }
        }
    }

    fn morton_keys(coords: impl Iterator<Item = [i32; 3]>) -> Vec<BlockKey> {
        let mut v: Vec<BlockKey> = coords.map(BlockKey::from_coord).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn waves_cut_two_overlapping_sets_by_key_and_cover_them() {
        let a = morton_keys((0..64).map(|i| [i % 4, (i / 4) % 4, i / 16]));
        let b = morton_keys((0..27).map(|i| [2 + i % 3, 1 + (i / 3) % 3, i / 9]));
        let blocks: [&[BlockKey]; 2] = [&a, &b];
        let waves = plan(&blocks, Some(10));
        assert!(
            waves.len() >= 8,
            "91 blocks in waves of 10: {} waves",
            waves.len()
        );
        cover(&blocks, &waves);
        let biggest = waves
            .iter()
            .map(|w| w.iter().map(|r| r.len()).sum::<usize>())
            .max()
            .unwrap();
        // Blocks of one key in both sets go together, so a wave may grow by the repeats.
        assert!(biggest <= 20, "a wave of {biggest} blocks");
    }

    #[test]
    fn no_wave_size_or_a_large_one_gives_one_wave() {
        let a = morton_keys((0..8).map(|i| [i % 2, (i / 2) % 2, i / 4]));
        let blocks: [&[BlockKey]; 1] = [&a];
        assert_eq!(plan(&blocks, None), vec![vec![0..8]]);
        assert_eq!(plan(&blocks, Some(8)), vec![vec![0..8]]);
        let waves = plan(&blocks, Some(3));
        assert_eq!(waves.len(), 3);
        cover(&blocks, &waves);
    }
}
