//! Block coordinates and their Morton-ordered keys.

/// log2 of the block side in nodes.
pub const BLOCK_BITS: u32 = 2;
/// Nodes per block along one axis (4, as in SPGrid and claymore).
pub const BLOCK_SIDE: usize = 1 << BLOCK_BITS;
/// Nodes per scratch tile along one axis: a particle block writes into `2^D` blocks.
pub const TILE_SIDE: usize = 2 * BLOCK_SIDE;

/// Number of nodes in one block of dimension `d` (`4^d`).
pub const fn nodes_per_block(d: usize) -> usize {
    BLOCK_SIDE.pow(d as u32)
}

/// Number of nodes in one particle-block scratch tile of dimension `d` (`8^d`).
pub const fn nodes_per_tile(d: usize) -> usize {
    TILE_SIDE.pow(d as u32)
}

/// Offset added to block coordinates so that negative coordinates get valid keys.
const COORD_OFFSET: i64 = 1 << 20;
/// Bits per axis in a key (3D: 21 x 3 = 63 bits).
const KEY_BITS: u32 = 21;

/// Morton (Z-order) key of a block: interleaved bits of its offset coordinates.
///
/// Sorting blocks by key keeps neighbours close in memory and gives the space-filling-curve
/// order that the MPI decomposition cuts into contiguous rank ranges.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct BlockKey(pub u64);

/// `v`'s low [`KEY_BITS`] bits spread to every `d`-th bit (`d` = 2 or 3), by the usual
/// shift-and-mask steps instead of a loop over the bits.
#[inline(always)]
fn spread(v: u64, d: usize) -> u64 {
    let mut x = v & ((1 << KEY_BITS) - 1);
    if d == 3 {
        x = (x | x << 32) & 0x001f_0000_0000_ffff;
        x = (x | x << 16) & 0x001f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        x = (x | x << 2) & 0x1249_2492_4924_9249;
    } else {
        x = (x | x << 16) & 0x0000_ffff_0000_ffff;
        x = (x | x << 8) & 0x00ff_00ff_00ff_00ff;
        x = (x | x << 4) & 0x0f0f_0f0f_0f0f_0f0f;
        x = (x | x << 2) & 0x3333_3333_3333_3333;
        x = (x | x << 1) & 0x5555_5555_5555_5555;
    }
    x
}

/// The inverse of [`spread`]: every `d`-th bit of `k`, packed.
#[inline(always)]
fn compact(k: u64, d: usize) -> u64 {
    let mut x = k;
    if d == 3 {
        x &= 0x1249_2492_4924_9249;
        x = (x ^ (x >> 2)) & 0x10c3_0c30_c30c_30c3;
        x = (x ^ (x >> 4)) & 0x100f_00f0_0f00_f00f;
        x = (x ^ (x >> 8)) & 0x001f_0000_ff00_00ff;
        x = (x ^ (x >> 16)) & 0x001f_0000_0000_ffff;
        x = (x ^ (x >> 32)) & 0x001f_ffff;
    } else {
        x &= 0x5555_5555_5555_5555;
        x = (x | x >> 1) & 0x3333_3333_3333_3333;
        x = (x | x >> 2) & 0x0f0f_0f0f_0f0f_0f0f;
        x = (x | x >> 4) & 0x00ff_00ff_00ff_00ff;
        x = (x | x >> 8) & 0x0000_ffff_0000_ffff;
        x = (x | x >> 16) & 0x0000_0000_ffff_ffff;
    }
    x & ((1 << KEY_BITS) - 1)
}

impl BlockKey {
    /// Smallest block coordinate a key can hold, per axis.
    pub const MIN_COORD: i32 = -(COORD_OFFSET as i32);
    /// Largest block coordinate a key can hold, per axis.
    pub const MAX_COORD: i32 = ((1i64 << KEY_BITS) - 1 - COORD_OFFSET) as i32;

    /// Key of the block with integer block coordinates `c` (node index >> 2 per axis).
    #[inline]
    pub fn from_coord<const D: usize>(c: [i32; D]) -> Self {
        let mut k = 0u64;
        for (a, &ca) in c.iter().enumerate() {
            let v = (ca as i64 + COORD_OFFSET) as u64 & ((1 << KEY_BITS) - 1);
            k |= spread(v, D) << a;
        }
        BlockKey(k)
    }

    /// Block coordinates of this key.
    #[inline]
    pub fn coord<const D: usize>(self) -> [i32; D] {
        let mut c = [0i32; D];
        for (a, ca) in c.iter_mut().enumerate() {
            *ca = (compact(self.0 >> a, D) as i64 - COORD_OFFSET) as i32;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bit_spreading_matches_the_bit_by_bit_definition() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..10_000 {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let v = seed & ((1 << KEY_BITS) - 1);
            for d in [2usize, 3] {
                let mut slow = 0u64;
                for bit in 0..KEY_BITS as u64 {
                    slow |= ((v >> bit) & 1) << (bit * d as u64);
                }
                assert_eq!(spread(v, d), slow, "spread {v:#x}, d = {d}");
                assert_eq!(compact(slow, d), v, "compact {slow:#x}, d = {d}");
            }
        }
    }
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn key_round_trips_3d(x in -1000i32..100_000, y in -1000i32..100_000, z in -1000i32..100_000) {
            prop_assert_eq!(BlockKey::from_coord([x, y, z]).coord::<3>(), [x, y, z]);
        }

        #[test]
        fn key_round_trips_2d(x in -100_000i32..1_000_000, y in -100_000i32..1_000_000) {
            prop_assert_eq!(BlockKey::from_coord([x, y]).coord::<2>(), [x, y]);
        }
    }

    #[test]
    fn morton_order_visits_a_quad_before_its_neighbour() {
        let k = |x, y| BlockKey::from_coord([x, y]);
        assert!(k(0, 0) < k(1, 0));
        assert!(k(1, 0) < k(0, 1));
        assert!(k(1, 1) < k(2, 0));
    }
}
