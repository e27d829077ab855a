//! One tile set's P2G tiles as a reader after the fold finds them ([`SparseGrid::source_octant`],
//! [`SparseGrid::refold`]): every particle block's tile back to back, or only some of them
//! with an index (a rank of a distributed run keeps the tiles of the particle blocks next to
//! its ownership boundary, the only ones its halo reads).
//!
//! [`SparseGrid::source_octant`]: crate::SparseGrid::source_octant
//! [`SparseGrid::refold`]: crate::SparseGrid::refold

/// Marks a particle block whose tile is not kept, in [`Tiles::kept`]'s index.
pub const NOT_KEPT: u32 = u32::MAX;

/// One tile set's tiles, each `tile_len` floats.
#[derive(Clone, Copy, Debug)]
pub struct Tiles<'a> {
    data: &'a [f32],
    /// Per particle block, the place of its tile in `data` ([`NOT_KEPT`] where it has none);
    /// `None`: block `b`'s tile is the `b`-th.
    index: Option<&'a [u32]>,
}

impl<'a> Tiles<'a> {
    /// Every particle block's tile, in block order.
    pub fn all(data: &'a [f32]) -> Self {
        Tiles { data, index: None }
    }

    /// Some particle blocks' tiles: block `b`'s is the `index[b]`-th of `data`, none where
    /// `index[b]` is [`NOT_KEPT`].
    pub fn kept(data: &'a [f32], index: &'a [u32]) -> Self {
        Tiles {
            data,
            index: Some(index),
        }
    }

    /// The tile of particle block `block`, `tile_len` floats.
    ///
    /// # Panics
    /// If the block's tile is not kept: the caller kept too few (a bug, not bad input).
    #[inline]
    pub fn tile(&self, block: usize, tile_len: usize) -> &'a [f32] {
        let at = match self.index {
            None => block,
            Some(index) => match index.get(block) {
                Some(&at) if at != NOT_KEPT => at as usize,
                _ => panic!("the tile of particle block {block} was not kept"),
            },
        };
        &self.data[at * tile_len..(at + 1) * tile_len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_tiles_are_found_through_their_index() {
        let data: Vec<f32> = (0..6).map(|i| i as f32).collect();
        let all = Tiles::all(&data);
        assert_eq!(all.tile(1, 2), &[2.0, 3.0]);
        let index = [NOT_KEPT, 2, NOT_KEPT, 0];
        let kept = Tiles::kept(&data, &index);
        assert_eq!(kept.tile(1, 2), &[4.0, 5.0]);
        assert_eq!(kept.tile(3, 2), &[0.0, 1.0]);
        let missing = std::panic::catch_unwind(|| kept.tile(2, 2));
        assert!(missing.is_err());
    }
}
