//! The P2G tiles a distributed run's halo reads after the fold ([`crate::Halo::post_p2g`],
//! [`crate::Halo::fold_p2g`]): only those of the particle blocks next to the rank's ownership
//! boundary, copied out of each wave as P2G goes, so a rank holds one wave of tiles plus its
//! boundary's instead of every particle block's (26 bytes per particle at fluid-1m).
//!
//! A halo reads the tile of particle block `c` for a ghost block it sends octants of (a target
//! `c + o`, `o` in `{0, 1}^D`, that another rank owns) or for an owned block it re-sums with
//! other ranks' contributions (a target with a source `c + o - o'` that another rank owns).
//! Both need a block of `c + {-1, 0, 1}^D` that the rank does not own, which is what
//! [`next_to_others`] tests.

use firn_grid::{BlockKey, NOT_KEPT, Ownership, Tiles};
use std::ops::Range;

/// Whether some block of `c + {-1, 0, 1}^D` lies outside `own`: the tile of the particle block
/// at `c` may be read by the halo after the fold.
pub(crate) fn next_to_others<const D: usize>(own: &Ownership, c: &[i32; D]) -> bool {
    (0..3usize.pow(D as u32)).any(|n| {
        let mut k = *c;
        let mut rest = n;
        for x in k.iter_mut() {
            *x += (rest % 3) as i32 - 1;
            rest /= 3;
        }
        !own.owns(BlockKey::from_coord(k))
    })
}

/// One body's kept tiles.
#[derive(Clone, Debug, Default)]
pub(crate) struct KeptTiles {
    /// The kept tiles, back to back.
    data: Vec<f32>,
    /// Per particle block, its tile's place in `data`, or [`NOT_KEPT`].
    at: Vec<u32>,
}

impl KeptTiles {
    /// Start a P2G that keeps the tiles of the particle blocks `keep` flags (one flag per
    /// block), each `tile_len` floats; allocates exactly their room.
    pub(crate) fn begin(&mut self, keep: impl Iterator<Item = bool>, tile_len: usize) {
        self.at.clear();
        let mut n = 0u32;
        self.at.extend(keep.map(|k| {
            if k {
                n += 1;
                n - 1
            } else {
                NOT_KEPT
            }
        }));
        crate::body::reserve_for(&mut self.data, n as usize * tile_len);
        self.data.resize(n as usize * tile_len, 0.0);
    }

    /// After the P2G of particle blocks `blocks`, whose tiles `tiles` holds back to back: copy
    /// the flagged ones.
    pub(crate) fn keep(&mut self, blocks: Range<u32>, tiles: &[f32]) {
        if blocks.is_empty() {
            return;
        }
        let tile_len = tiles.len() / blocks.len();
        for (i, b) in blocks.enumerate() {
            let at = self.at[b as usize];
            if at != NOT_KEPT {
                let at = at as usize * tile_len;
                self.data[at..at + tile_len]
                    .copy_from_slice(&tiles[i * tile_len..(i + 1) * tile_len]);
            }
        }
    }

    /// The kept tiles, by particle block.
    pub(crate) fn view(&self) -> Tiles<'_> {
        Tiles::kept(&self.data, &self.at)
    }

    /// Bytes held.
    pub(crate) fn heap_bytes(&self) -> usize {
        (self.data.capacity() + self.at.capacity()) * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_blocks_next_to_another_ranks_blocks_are_kept() {
        // Own the Morton range of keys from that of (0, 0) up to that of (4, 0).
        let own = Ownership::MortonRange {
            lo: BlockKey::from_coord([0, 0]),
            hi: BlockKey::from_coord([4, 0]),
        };
        assert!(!next_to_others(&own, &[1, 1]));
        assert!(
            next_to_others(&own, &[3, 1]),
            "its neighbour (4, 1) is not owned"
        );
        assert!(next_to_others(&own, &[1, 3]), "(1, 4) is not owned");
        assert!(next_to_others(&own, &[0, 0]), "(-1, -1) lies below lo");
        assert!(!next_to_others(&Ownership::All, &[3, 3]));
    }

    #[test]
    fn kept_tiles_come_back_by_block_whatever_the_waves() {
        let mut kept = KeptTiles::default();
        kept.begin([false, true, false, true, true].into_iter(), 2);
        // Waves of blocks 0..2, 2..5.
        kept.keep(0..2, &[0.0, 0.5, 1.0, 1.5]);
        kept.keep(2..2, &[]);
        kept.keep(2..5, &[2.0, 2.5, 3.0, 3.5, 4.0, 4.5]);
        let v = kept.view();
        assert_eq!(v.tile(1, 2), &[1.0, 1.5]);
        assert_eq!(v.tile(3, 2), &[3.0, 3.5]);
        assert_eq!(v.tile(4, 2), &[4.0, 4.5]);
        assert_eq!(kept.heap_bytes(), (6 + 5) * 4);
    }
}
