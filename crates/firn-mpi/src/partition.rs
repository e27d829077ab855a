//! The partition: each rank owns a contiguous range of block keys along the Morton curve, cut
//! so that every rank gets about the same work (particles weighted by their material's cost).
//!
//! Morton keys never decrease when a block coordinate grows, and a particle block writes only
//! into `B + {0,1}^D`: so every ghost block of rank `r` belongs to a rank above `r`. P2G sums
//! flow up the rank order, velocities flow back down.

use firn_grid::{BlockKey, Ownership};
use firn_sim::AnyBody;

/// Cost of one particle-step of a model, relative to a fluid particle (= 4), from the
/// single-core timings in `docs/benchmarks.md` (fluid-1m 6.62, corotated-1m 5.25, snow and
/// sand about 2.6 M particle-steps/s).
pub fn cost_per_particle(model: &str) -> u64 {
    match model {
        "fluid" | "viscous" => 4,
        "neo-hookean" | "fixed-corotated" => 5,
        _ => 10,
    }
}

/// Which rank owns which block keys.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partition {
    /// `cuts[r]` is the first key of rank `r + 1`; non-decreasing (a rank may own nothing).
    cuts: Vec<BlockKey>,
}

/// A partition that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PartitionError {
    /// Zero ranks.
    #[error("a partition needs at least one rank")]
    NoRanks,
    /// Cut keys that decrease.
    #[error("partition cuts must not decrease (cut {at} is below the one before it)")]
    Decreasing {
        /// Index of the offending cut.
        at: usize,
    },
    /// Block weights to cut that are not sorted by strictly increasing key.
    #[error("block weights must be sorted by strictly increasing key (entry {at} is not)")]
    Unsorted {
        /// Index of the offending entry.
        at: usize,
    },
}

impl Partition {
    /// One rank owning everything.
    pub fn single() -> Self {
        Partition { cuts: Vec::new() }
    }

    /// Ranks `0 ..= cuts.len()`, rank `r + 1` starting at `cuts[r]`.
    pub fn from_cuts(cuts: Vec<BlockKey>) -> Result<Self, PartitionError> {
        if let Some(at) = cuts.windows(2).position(|w| w[1] < w[0]) {
            return Err(PartitionError::Decreasing { at: at + 1 });
        }
        Ok(Partition { cuts })
    }

    /// Cut `blocks` (sorted by strictly increasing key, with their weights; see
    /// [`merge_weights`]) into `ranks` ranges of about equal weight. Deterministic integer
    /// arithmetic: every rank computes the same cuts.
    pub fn balanced(blocks: &[(BlockKey, u64)], ranks: usize) -> Result<Self, PartitionError> {
        if ranks == 0 {
            return Err(PartitionError::NoRanks);
        }
        // Unsorted blocks would give decreasing cuts: ranges and owners that disagree.
        if let Some(at) = blocks.windows(2).position(|w| w[1].0 <= w[0].0) {
            return Err(PartitionError::Unsorted { at: at + 1 });
        }
        let total: u128 = blocks.iter().map(|b| b.1 as u128).sum();
        let mut cuts = Vec::with_capacity(ranks - 1);
        let mut before = 0u128;
        let mut it = blocks.iter().peekable();
        for r in 1..ranks {
            let target = total * r as u128 / ranks as u128;
            // Take the next block while that brings the running weight closer to the target.
            while let Some(&&(_, w)) = it.peek() {
                let after = before + w as u128;
                if before >= target {
                    break;
                }
                if after <= target || after - target < target - before {
                    before = after;
                    it.next();
                } else {
                    break;
                }
            }
            let cut = it.peek().map_or(BlockKey(u64::MAX), |b| b.0);
            cuts.push(cut);
        }
        Ok(Partition { cuts })
    }

    /// The balanced partition of `bodies` (all particles of a scene, binned) for `ranks`.
    pub fn of_bodies<const D: usize>(
        bodies: &[AnyBody<D>],
        ranks: usize,
    ) -> Result<Self, PartitionError> {
        Self::balanced(&block_weights(bodies), ranks)
    }

    /// Number of ranks.
    pub fn ranks(&self) -> usize {
        self.cuts.len() + 1
    }

    /// The cut keys.
    pub fn cuts(&self) -> &[BlockKey] {
        &self.cuts
    }

    /// The rank that owns block `k`.
    pub fn owner(&self, k: BlockKey) -> usize {
        self.cuts.partition_point(|c| *c <= k)
    }

    /// The keys rank `r` owns.
    pub fn range(&self, r: usize) -> Ownership {
        let lo = if r == 0 {
            BlockKey(0)
        } else {
            self.cuts[r - 1]
        };
        let hi = self.cuts.get(r).copied().unwrap_or(BlockKey(u64::MAX));
        Ownership::MortonRange { lo, hi }
    }

    /// Work of each rank under this partition, for `blocks` as in [`Partition::balanced`].
    pub fn loads(&self, blocks: &[(BlockKey, u64)]) -> Vec<u64> {
        let mut out = vec![0u64; self.ranks()];
        for &(k, w) in blocks {
            out[self.owner(k)] += w;
        }
        out
    }
}

/// Max over mean of `loads` (1 = perfect balance; 1 for no load at all).
pub fn imbalance(loads: &[u64]) -> f64 {
    let total: u128 = loads.iter().map(|&l| l as u128).sum();
    let max = loads.iter().copied().max().unwrap_or(0);
    if total == 0 {
        1.0
    } else {
        max as f64 * loads.len() as f64 / total as f64
    }
}

/// Weight of every particle block of `bodies` (particles times their model's cost), merged
/// over bodies and sorted by key.
pub fn block_weights<const D: usize>(bodies: &[AnyBody<D>]) -> Vec<(BlockKey, u64)> {
    let mut all: Vec<(BlockKey, u64)> = Vec::new();
    for b in bodies {
        let cost = cost_per_particle(b.model_name());
        for (k, w) in b.block_keys().iter().zip(b.block_starts().windows(2)) {
            all.push((*k, (w[1] - w[0]) as u64 * cost));
        }
    }
    merge_weights(all)
}

/// Block weights sorted by key, the weights of one key summed (integers: the same on every
/// rank whatever the input order).
pub fn merge_weights(mut all: Vec<(BlockKey, u64)>) -> Vec<(BlockKey, u64)> {
    all.sort_unstable_by_key(|b| b.0);
    let mut merged: Vec<(BlockKey, u64)> = Vec::with_capacity(all.len());
    for (k, w) in all {
        match merged.last_mut() {
            Some(last) if last.0 == k => last.1 += w,
            _ => merged.push((k, w)),
        }
    }
    merged
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balanced_cuts_split_the_weight_evenly_and_owners_follow_them() {
        let blocks: Vec<(BlockKey, u64)> = (0..100).map(|k| (BlockKey(k * 3), 10)).collect();
        let p = Partition::balanced(&blocks, 4).unwrap();
        assert_eq!(p.loads(&blocks), vec![250, 250, 250, 250]);
        assert_eq!(p.owner(BlockKey(0)), 0);
        assert_eq!(p.owner(BlockKey(299)), 3);
        for r in 0..4 {
            let Ownership::MortonRange { lo, hi } = p.range(r) else {
                unreachable!()
            };
            assert!(
                blocks
                    .iter()
                    .all(|b| (lo <= b.0 && b.0 < hi) == (p.owner(b.0) == r))
            );
        }
        assert!((imbalance(&p.loads(&blocks)) - 1.0).abs() < 1e-12);
        // More ranks than blocks: some own nothing, every block still has one owner.
        let p = Partition::balanced(&blocks[..3], 7).unwrap();
        assert_eq!(p.loads(&blocks[..3]).iter().sum::<u64>(), 30);
        assert!(Partition::from_cuts(vec![BlockKey(5), BlockKey(2)]).is_err());
        // Unsorted weights (two ranks' lists joined before migration) are refused.
        let joined = [(BlockKey(9), 1), (BlockKey(3), 1), (BlockKey(9), 1)];
        assert_eq!(
            Partition::balanced(&joined, 2),
            Err(PartitionError::Unsorted { at: 1 })
        );
        let merged = merge_weights(joined.to_vec());
        assert_eq!(merged, [(BlockKey(3), 1), (BlockKey(9), 2)]);
        assert!(Partition::balanced(&merged, 2).is_ok());
        assert_eq!(
            Partition::balanced(&blocks, 0),
            Err(PartitionError::NoRanks)
        );
    }
}
