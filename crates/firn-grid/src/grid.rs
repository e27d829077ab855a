//! The block-sparse grid: a map from block key to a slot in a dense, reused SoA arena.

use crate::channels::TileOrder;
use crate::key::{BLOCK_SIDE, BlockKey, TILE_SIDE, nodes_per_block, nodes_per_tile};
use crate::tiles::Tiles;
use hashbrown::HashMap;
use rayon::prelude::*;
use std::ops::Range;

/// Which blocks this grid owns (updates); the rest of the active set are ghosts.
///
/// A single-process run owns everything. A distributed run owns a contiguous range of the Morton
/// curve and keeps ghost blocks around it, whose P2G sums go to their owners and whose velocities
/// come back from them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Ownership {
    /// Every active block is owned.
    #[default]
    All,
    /// Blocks with `lo <= key < hi` are owned.
    MortonRange {
        /// First owned key.
        lo: BlockKey,
        /// One past the last owned key.
        hi: BlockKey,
    },
}

impl Ownership {
    /// Whether the block with key `k` is owned.
    #[inline]
    pub fn owns(&self, k: BlockKey) -> bool {
        match *self {
            Ownership::All => true,
            Ownership::MortonRange { lo, hi } => lo <= k && k < hi,
        }
    }
}

/// One P2G contribution to a grid block: octant `octant` of tile `tile` of tile set `set`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileSource {
    /// Tile set (one per body).
    pub set: u32,
    /// Tile (particle block) inside the set.
    pub tile: u32,
    /// Octant of the tile, bit `a` set for the upper half along axis `a`.
    pub octant: u8,
}

/// The active blocks of the grid and their channel data.
///
/// Block slot `s` holds `channels` channels of `4^D` nodes each, channel-major:
/// `data[s * stride + c * 4^D + node]`, `node = x + 4 y + 16 z` inside the block.
#[derive(Clone, Debug)]
pub struct SparseGrid<const D: usize> {
    channels: usize,
    ownership: Ownership,
    keys: Vec<BlockKey>,
    coords: Vec<[i32; D]>,
    owned: Vec<bool>,
    map: HashMap<BlockKey, u32>,
    data: Vec<f32>,
    src_start: Vec<u32>,
    srcs: Vec<TileSource>,
    targets: Vec<Vec<u32>>,
    /// Per octant, the tile node of the first node of each of a block's rows along x
    /// (`BLOCK_SIDE` nodes, consecutive in block and tile alike).
    octant_rows: Vec<u32>,
    cursor: Vec<u32>,
    touched: WaveTouched,
    /// What the index above was built from, to skip a rebuild that would change nothing.
    built: Built<D>,
}

/// The blocks each wave of a fold touches ([`SparseGrid::fold_wave`]), kept from one fold to
/// the next: they depend only on the index and the wave's ranges, and most steps keep both,
/// so a step need not collect and sort them again for every wave.
#[derive(Clone, Debug, Default)]
struct WaveTouched {
    /// Per wave of a fold, in order: its ranges and the slots it touches, sorted, distinct.
    waves: Vec<(Vec<Range<u32>>, Vec<u32>)>,
    /// The number of the next wave ([`SparseGrid::begin_fold`] resets it).
    next: usize,
}

/// The input of the last [`SparseGrid::rebuild`]: every set's particle blocks back to back,
/// each set's count, and the ownership; `valid` is cleared by anything that changes the index
/// outside a rebuild ([`SparseGrid::extend_blocks`]).
#[derive(Clone, Debug, Default)]
struct Built<const D: usize> {
    valid: bool,
    ownership: Ownership,
    counts: Vec<usize>,
    blocks: Vec<[i32; D]>,
}

impl<const D: usize> Built<D> {
    /// Whether a rebuild from `particle_blocks` under `ownership` would give this index again.
    fn same(&self, particle_blocks: &[&[[i32; D]]], ownership: Ownership) -> bool {
        if !self.valid || self.ownership != ownership || self.counts.len() != particle_blocks.len()
        {
            return false;
        }
        let mut at = 0;
        for (&n, b) in self.counts.iter().zip(particle_blocks) {
            if n != b.len() || self.blocks[at..at + n] != **b {
                return false;
            }
            at += n;
        }
        true
    }

    fn record(&mut self, particle_blocks: &[&[[i32; D]]], ownership: Ownership) {
        self.valid = true;
        self.ownership = ownership;
        self.counts.clear();
        self.counts.extend(particle_blocks.iter().map(|b| b.len()));
        self.blocks.clear();
        for b in particle_blocks {
            self.blocks.extend_from_slice(b);
        }
    }
}

impl<const D: usize> SparseGrid<D> {
    /// Nodes in one block.
    pub const NODES: usize = nodes_per_block(D);
    /// Nodes in one particle-block tile.
    pub const TILE_NODES: usize = nodes_per_tile(D);
    /// Blocks a particle block writes into (`2^D`).
    pub const OCTANTS: usize = 1 << D;
    /// Rows of [`BLOCK_SIDE`] nodes along x in a block.
    const ROWS: usize = nodes_per_block(D) / BLOCK_SIDE;

    /// The row starts of octant `o` (see `octant_rows`).
    fn rows(&self, o: usize) -> &[u32] {
        &self.octant_rows[o * Self::ROWS..(o + 1) * Self::ROWS]
    }

    /// An empty grid with `channels` float channels per node.
    pub fn new(channels: usize) -> Self {
        let mut octant_rows = Vec::with_capacity(Self::OCTANTS * Self::ROWS);
        for o in 0..Self::OCTANTS {
            for l in (0..Self::NODES).step_by(BLOCK_SIDE) {
                let mut t = 0usize;
                let mut rest = l;
                let mut scale = 1usize;
                for a in 0..D {
                    let la = rest % BLOCK_SIDE;
                    rest /= BLOCK_SIDE;
                    let oa = (o >> a) & 1;
                    t += (oa * BLOCK_SIDE + la) * scale;
                    scale *= TILE_SIDE;
                }
                octant_rows.push(t as u32);
            }
        }
        SparseGrid {
            channels,
            ownership: Ownership::All,
            keys: Vec::new(),
            coords: Vec::new(),
            owned: Vec::new(),
            map: HashMap::new(),
            data: Vec::new(),
            src_start: Vec::new(),
            srcs: Vec::new(),
            targets: Vec::new(),
            octant_rows,
            cursor: Vec::new(),
            touched: WaveTouched::default(),
            built: Built::default(),
        }
    }

    /// Float channels per node.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Floats per block (`channels * 4^D`).
    pub fn stride(&self) -> usize {
        self.channels * Self::NODES
    }

    /// Set which blocks are owned; takes effect at the next [`SparseGrid::rebuild`].
    pub fn set_ownership(&mut self, ownership: Ownership) {
        self.ownership = ownership;
    }

    /// Number of active blocks (owned and ghost).
    pub fn num_blocks(&self) -> usize {
        self.keys.len()
    }

    /// Keys of the active blocks in Morton order.
    pub fn keys(&self) -> &[BlockKey] {
        &self.keys
    }

    /// Block coordinates of the active blocks.
    pub fn coords(&self) -> &[[i32; D]] {
        &self.coords
    }

    /// Ownership flag of each active block.
    pub fn owned(&self) -> &[bool] {
        &self.owned
    }

    /// Slot of the block with key `k`, if active.
    pub fn slot(&self, k: BlockKey) -> Option<u32> {
        self.map.get(&k).copied()
    }

    /// All channel data (see the type's layout).
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// All channel data, mutable, with the block coordinates and ownership flags beside it.
    pub fn data_mut(&mut self) -> (&mut [f32], &[[i32; D]], &[bool]) {
        (&mut self.data, &self.coords, &self.owned)
    }

    /// Data of one block.
    pub fn block(&self, slot: usize) -> &[f32] {
        let s = self.stride();
        &self.data[slot * s..(slot + 1) * s]
    }

    /// Data of one block, mutable (e.g. to add ghost contributions received from another rank).
    pub fn block_mut(&mut self, slot: usize) -> &mut [f32] {
        let s = self.stride();
        &mut self.data[slot * s..(slot + 1) * s]
    }

    /// Bytes held by the arena and index structures (for memory reports).
    pub fn heap_bytes(&self) -> usize {
        self.data.capacity() * 4
            + self.keys.capacity() * 8
            + self.coords.capacity() * 4 * D
            + self.srcs.capacity() * std::mem::size_of::<TileSource>()
            + self.src_start.capacity() * 4
            + self.map.capacity() * 16
            + self.targets.iter().map(|t| t.capacity() * 4).sum::<usize>()
            + self.cursor.capacity() * 4
            + (self.touched.waves.iter())
                .map(|(w, t)| w.capacity() * 8 + t.capacity() * 4)
                .sum::<usize>()
            + self.built.blocks.capacity() * 4 * D
    }

    /// Grid slots that particle block `pblock` of set `set` writes into, one per octant.
    pub fn targets(&self, set: usize, pblock: usize) -> &[u32] {
        &self.targets[set][pblock * Self::OCTANTS..(pblock + 1) * Self::OCTANTS]
    }

    /// Rebuild the active set from the particle blocks of every body (one slice per tile set):
    /// the blocks `B + {0,1}^D` of every particle block `B`. Reuses all storage, and does
    /// nothing when the particle blocks and the ownership are those of the last rebuild and no
    /// block was added since (most steps: particles rarely change block).
    pub fn rebuild(&mut self, particle_blocks: &[&[[i32; D]]]) {
        if self.built.same(particle_blocks, self.ownership) {
            return;
        }
        self.built.record(particle_blocks, self.ownership);
        self.touched.waves.clear();
        self.map.clear();
        self.keys.clear();
        for blocks in particle_blocks {
            for c in blocks.iter() {
                for o in 0..Self::OCTANTS {
                    let k = BlockKey::from_coord(offset(*c, o));
                    if !self.map.contains_key(&k) {
                        self.map.insert(k, 0);
                        self.keys.push(k);
                    }
                }
            }
        }
        self.keys.sort_unstable();
        self.coords.clear();
        self.owned.clear();
        for (s, k) in self.keys.iter().enumerate() {
            self.map.insert(*k, s as u32);
            self.coords.push(k.coord::<D>());
            self.owned.push(self.ownership.owns(*k));
        }
        // Octant targets per particle block, and the inverse (sources per grid block, CSR).
        self.targets.resize_with(particle_blocks.len(), Vec::new);
        self.src_start.clear();
        self.src_start.resize(self.keys.len() + 1, 0);
        for (set, blocks) in particle_blocks.iter().enumerate() {
            let t = &mut self.targets[set];
            t.clear();
            for c in blocks.iter() {
                for o in 0..Self::OCTANTS {
                    let s = self.map[&BlockKey::from_coord(offset(*c, o))];
                    t.push(s);
                    self.src_start[s as usize + 1] += 1;
                }
            }
        }
        for s in 0..self.keys.len() {
            self.src_start[s + 1] += self.src_start[s];
        }
        let total = self.src_start[self.keys.len()] as usize;
        self.srcs.clear();
        self.srcs.resize(
            total,
            TileSource {
                set: 0,
                tile: 0,
                octant: 0,
            },
        );
        self.cursor.clear();
        self.cursor
            .extend_from_slice(&self.src_start[..self.keys.len()]);
        for (set, t) in self.targets.iter().enumerate().take(particle_blocks.len()) {
            for (i, &s) in t.iter().enumerate() {
                let at = &mut self.cursor[s as usize];
                self.srcs[*at as usize] = TileSource {
                    set: set as u32,
                    tile: (i / Self::OCTANTS) as u32,
                    octant: (i % Self::OCTANTS) as u8,
                };
                *at += 1;
            }
        }
        // Fold order: sources by (source block key, set). With one set the per-set order is
        // already by key; with several, merge them so that a distributed run, whose ranks own
        // contiguous key ranges, can reproduce the sum (see `gather_tiles`).
        if particle_blocks.len() > 1 {
            let srcs = &mut self.srcs;
            let starts = &self.src_start;
            for s in 0..self.keys.len() {
                srcs[starts[s] as usize..starts[s + 1] as usize].sort_unstable_by_key(|src| {
                    let c = particle_blocks[src.set as usize][src.tile as usize];
                    (BlockKey::from_coord(c), src.set)
                });
            }
        }
        self.data.resize(self.keys.len() * self.stride(), 0.0);
    }

    /// Add blocks that no local particle block writes into (a distributed run's owned blocks
    /// that only other ranks' particles reach), after the ones [`SparseGrid::rebuild`] made;
    /// keys already active are skipped. Returns the slots of `keys`, in order. The added
    /// blocks break the Morton order of [`SparseGrid::keys`] (they come last) until the next
    /// rebuild.
    pub fn extend_blocks(&mut self, keys: &[BlockKey]) -> Vec<u32> {
        let mut slots = Vec::with_capacity(keys.len());
        for &k in keys {
            let s = match self.map.get(&k) {
                Some(&s) => s,
                None => {
                    self.built.valid = false;
                    self.touched.waves.clear();
                    let s = self.keys.len() as u32;
                    self.map.insert(k, s);
                    self.keys.push(k);
                    self.coords.push(k.coord::<D>());
                    self.owned.push(self.ownership.owns(k));
                    let end = self.src_start[self.src_start.len() - 1];
                    self.src_start.push(end);
                    s
                }
            };
            slots.push(s);
        }
        self.data.resize(self.keys.len() * self.stride(), 0.0);
        slots
    }

    /// The P2G sources of block `slot`, in fold order (source block key, then set).
    pub fn sources(&self, slot: usize) -> &[TileSource] {
        &self.srcs[self.src_start[slot] as usize..self.src_start[slot + 1] as usize]
    }

    /// Octant `src.octant` of a source tile in the node order of the block it writes into:
    /// `tile_channels * 4^D` floats, channel-major (what [`SparseGrid::gather_tiles`] adds).
    pub fn source_octant(
        &self,
        tiles: &[Tiles<'_>],
        tile_channels: usize,
        src: TileSource,
        out: &mut Vec<f32>,
    ) {
        let nt = Self::TILE_NODES;
        let tile = tiles[src.set as usize].tile(src.tile as usize, tile_channels * nt);
        let rows = self.rows(src.octant as usize);
        for c in 0..tile_channels {
            let t = &tile[c * nt..(c + 1) * nt];
            for &r in rows {
                out.extend_from_slice(&t[r as usize..r as usize + BLOCK_SIDE]);
            }
        }
    }

    /// Sum particle-block tiles into the grid: channel `c < tile_channels` of every block becomes
    /// the sum of its sources in a fixed order (source block key, set; see
    /// [`SparseGrid::sources`]); other channels are zeroed.
    ///
    /// `tiles[set]` holds all of that set's tiles back to back, each `tile_channels * 8^D`
    /// floats. The same as [`SparseGrid::begin_fold`] and one [`SparseGrid::fold_wave`] over
    /// every particle block.
    pub fn gather_tiles(&mut self, tiles: &[&[f32]], tile_channels: usize) {
        let wave: Vec<Range<u32>> = tiles
            .iter()
            .map(|t| 0..(t.len() / (tile_channels * Self::TILE_NODES)) as u32)
            .collect();
        self.begin_fold();
        self.fold_wave(tiles, tile_channels, &wave);
    }

    /// Start summing a P2G that comes in waves ([`SparseGrid::fold_wave`]).
    pub fn begin_fold(&mut self) {
        let n = self.keys.len();
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.src_start[..n]);
        self.touched.next = 0;
    }

    /// Add one wave of tiles: `wave[set]` is the range of that set's particle blocks whose
    /// tiles `tiles[set]` holds, back to back. Waves must come in key order, each a key range
    /// over all sets (every particle block of a key below the wave's end is in it or in an
    /// earlier one), and together cover every particle block once. Each block then holds, once
    /// the last wave is in, the fold of [`SparseGrid::gather_tiles`], bit for bit: it is zeroed
    /// when its first source arrives and adds its sources in fold order. So a P2G can keep
    /// only one wave of tiles at a time.
    pub fn fold_wave(&mut self, tiles: &[&[f32]], tile_channels: usize, wave: &[Range<u32>]) {
        let stride = self.stride();
        // The blocks this wave writes into, in slot order: a wave touches about 8 blocks per
        // particle block, so the fold never walks the whole grid (at 64M particles that would
        // be 150k blocks times a thousand waves a step). Kept from the last fold while the
        // index and this wave's ranges are the same.
        let k = self.touched.next;
        self.touched.next += 1;
        let mut kept = std::mem::take(&mut self.touched.waves);
        if kept.get(k).is_none_or(|(w, _)| w.as_slice() != wave) {
            let mut touched = Vec::new();
            for (set, r) in wave.iter().enumerate() {
                for b in r.clone() {
                    touched.extend_from_slice(self.targets(set, b as usize));
                }
            }
            touched.sort_unstable();
            touched.dedup();
            // The later waves were cut for another plan.
            kept.truncate(k);
            kept.push((wave.to_vec(), touched));
        }
        let touched = &kept[k].1;
        let mut data = std::mem::take(&mut self.data);
        let mut cursor = std::mem::take(&mut self.cursor);
        let work = carve(touched, stride, &mut data, &mut cursor);
        let this = &*self;
        work.into_par_iter().for_each(|(s, block, at)| {
            let srcs = &this.srcs[*at as usize..this.src_start[s + 1] as usize];
            let now = srcs
                .iter()
                .take_while(|src| src.tile < wave[src.set as usize].end)
                .count();
            if *at == this.src_start[s] {
                block.fill(0.0);
            }
            let tile_len = tile_channels * Self::TILE_NODES;
            let tile = |src: &TileSource| {
                let at = (src.tile - wave[src.set as usize].start) as usize;
                &tiles[src.set as usize][at * tile_len..(at + 1) * tile_len]
            };
            this.add_sources(&srcs[..now], tile, tile_channels, block);
            *at += now as u32;
        });
        self.data = data;
        self.cursor = cursor;
        self.touched.waves = kept;
    }

    /// Re-sum the blocks in `slots` as contributions from other ranks followed by the local
    /// sources: block `slots[k]` starts from `prefix[k]` (a partial sum, or zero), adds the
    /// `raw[k]` octants in order (each `tile_channels * 4^D` floats in block node order), then
    /// its own sources as [`SparseGrid::gather_tiles`] does. When the remote parts are the
    /// sources of lower keys, this is the same floating-point fold as one process summing them.
    pub fn refold(
        &mut self,
        slots: &[u32],
        prefix: &[Option<&[f32]>],
        raw: &[Vec<&[f32]>],
        tiles: &[Tiles<'_>],
        tile_channels: usize,
    ) {
        let stride = self.stride();
        let n = tile_channels * Self::NODES;
        let sums: Vec<Vec<f32>> = slots
            .par_iter()
            .zip(prefix.par_iter().zip(raw.par_iter()))
            .map(|(&s, (pre, raws))| {
                let mut block = vec![0.0f32; stride];
                if let Some(p) = pre {
                    block[..n].copy_from_slice(&p[..n]);
                }
                for r in raws {
                    for (d, &x) in block[..n].iter_mut().zip(r.iter()) {
                        *d += x;
                    }
                }
                self.fold_sources(s as usize, tiles, tile_channels, &mut block);
                block
            })
            .collect();
        for (&s, sum) in slots.iter().zip(sums) {
            self.data[s as usize * stride..(s as usize + 1) * stride].copy_from_slice(&sum);
        }
    }

    /// Add the local sources of block `s` to `block`, in fold order, from every tile.
    fn fold_sources(&self, s: usize, tiles: &[Tiles<'_>], tile_channels: usize, block: &mut [f32]) {
        let tile_len = tile_channels * Self::TILE_NODES;
        let tile = |src: &TileSource| tiles[src.set as usize].tile(src.tile as usize, tile_len);
        self.add_sources(self.sources(s), tile, tile_channels, block);
    }

    /// Add `srcs` to `block` in order, each from the tile `tile(src)` finds.
    fn add_sources<'t>(
        &self,
        srcs: &[TileSource],
        tile: impl Fn(&TileSource) -> &'t [f32],
        tile_channels: usize,
        block: &mut [f32],
    ) {
        let (np, nt) = (Self::NODES, Self::TILE_NODES);
        for src in srcs {
            let tile = tile(src);
            let rows = self.rows(src.octant as usize);
            for c in 0..tile_channels {
                let dst = &mut block[c * np..(c + 1) * np];
                let t = &tile[c * nt..(c + 1) * nt];
                for (d, &r) in dst.chunks_exact_mut(BLOCK_SIDE).zip(rows) {
                    let t = &t[r as usize..r as usize + BLOCK_SIDE];
                    for (d, t) in d.iter_mut().zip(t) {
                        *d += *t;
                    }
                }
            }
        }
    }

    /// Copy channels `first .. first + count` of the `2^D` blocks around particle block `pblock`
    /// of set `set` into a tile of `8^D` nodes in `order`, for G2P (a node-major tile's floats
    /// past `count` are left as they are).
    pub fn fill_tile(
        &self,
        set: usize,
        pblock: usize,
        (first, count): (usize, usize),
        order: TileOrder,
        out: &mut [f32],
    ) {
        let np = Self::NODES;
        let nt = Self::TILE_NODES;
        let stride = self.stride();
        for (o, &s) in self.targets(set, pblock).iter().enumerate() {
            let block = &self.data[s as usize * stride..(s as usize + 1) * stride];
            let rows = self.rows(o);
            for c in 0..count {
                let src = &block[(first + c) * np..(first + c + 1) * np];
                match order {
                    TileOrder::ChannelMajor => {
                        let dst = &mut out[c * nt..(c + 1) * nt];
                        for (v, &r) in src.chunks_exact(BLOCK_SIDE).zip(rows) {
                            dst[r as usize..r as usize + BLOCK_SIDE].copy_from_slice(v);
                        }
                    }
                    TileOrder::NodeMajor { stride } => {
                        for (v, &r) in src.chunks_exact(BLOCK_SIDE).zip(rows) {
                            for (i, v) in v.iter().enumerate() {
                                out[(r as usize + i) * stride + c] = *v;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The blocks `slots` (increasing) of `data` (`stride` floats each) and their entries of
/// `cursor`, as disjoint mutable borrows for a parallel pass.
fn carve<'a>(
    slots: &[u32],
    stride: usize,
    data: &'a mut [f32],
    cursor: &'a mut [u32],
) -> Vec<(usize, &'a mut [f32], &'a mut u32)> {
    let mut out = Vec::with_capacity(slots.len());
    let (mut data, mut cursor, mut next) = (data, cursor, 0usize);
    for &s in slots {
        let s = s as usize;
        let (block, rest) = data[(s - next) * stride..].split_at_mut(stride);
        let (at, after) = cursor[s - next..]
            .split_first_mut()
            .expect("a touched slot is a block of the grid");
        out.push((s, block, at));
        (data, cursor, next) = (rest, after, s + 1);
    }
    out
}

/// Block coordinate `c + octant` (bit `a` of the octant adds one along axis `a`): for
/// `octant` in `0 .. 2^D`, the blocks a particle block at `c` writes into, and with
/// `c = G - (1, .., 1)` the blocks that can write into `G`.
#[inline(always)]
pub fn offset<const D: usize>(c: [i32; D], octant: usize) -> [i32; D] {
    let mut out = c;
    for (a, o) in out.iter_mut().enumerate() {
        *o += ((octant >> a) & 1) as i32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn active_set_is_the_dilated_particle_blocks() {
        let mut g = SparseGrid::<3>::new(4);
        let pb = [[0, 0, 0], [5, 5, 5]];
        g.rebuild(&[&pb]);
        assert_eq!(g.num_blocks(), 16);
        assert!(g.slot(BlockKey::from_coord([1, 1, 1])).is_some());
        assert!(g.slot(BlockKey::from_coord([2, 2, 2])).is_none());
        assert_eq!(g.data().len(), 16 * 4 * 64);
    }

    #[test]
    fn tiles_sum_into_the_right_nodes_and_round_trip() {
        // Two particle blocks side by side in 2D write 1.0 into every tile node of channel 0.
        let mut g = SparseGrid::<2>::new(3);
        let pb = [[0, 0], [1, 0]];
        g.rebuild(&[&pb]);
        let nt = SparseGrid::<2>::TILE_NODES;
        let mut tiles = vec![0.0f32; 2 * 2 * nt];
        for t in 0..2 {
            for n in 0..nt {
                tiles[t * 2 * nt + n] = 1.0;
                tiles[t * 2 * nt + nt + n] = (t * 100 + n) as f32;
            }
        }
        g.gather_tiles(&[&tiles], 2);
        // Block (1,0) receives from both particle blocks; (0,0) and (2,1) from one.
        let s10 = g.slot(BlockKey::from_coord([1, 0])).unwrap() as usize;
        let s00 = g.slot(BlockKey::from_coord([0, 0])).unwrap() as usize;
        let s21 = g.slot(BlockKey::from_coord([2, 1])).unwrap() as usize;
        assert!(g.block(s10)[..16].iter().all(|&m| m == 2.0));
        assert!(g.block(s00)[..16].iter().all(|&m| m == 1.0));
        assert!(g.block(s21)[..16].iter().all(|&m| m == 1.0));
        assert!(g.block(s00)[32..].iter().all(|&m| m == 0.0));
        // Node (0,0) of block (1,0) is tile node (4,0) of particle block 0 (value 4) plus tile
        // node (0,0) of particle block 1 (value 100).
        assert_eq!(g.block(s10)[16], 104.0);
        // Fill the tile back for particle block (0,0): channel 0 of node (4,0) is 2, of (0,0) is 1.
        let mut out = vec![0.0f32; nt];
        g.fill_tile(0, 0, (0, 1), TileOrder::ChannelMajor, &mut out);
        assert_eq!(out[0], 1.0);
        assert_eq!(out[4], 2.0);
        // Node-major with a stride of 3: channels 0 and 1 of node 4 at 12 and 13.
        let mut nodes = vec![-1.0f32; 3 * nt];
        g.fill_tile(0, 0, (0, 2), TileOrder::NodeMajor { stride: 3 }, &mut nodes);
        assert_eq!(&nodes[..3], &[1.0, g.block(s00)[16], -1.0]);
        assert_eq!(&nodes[12..15], &[2.0, 104.0, -1.0]);
    }

    #[test]
    fn ownership_marks_ghosts() {
        let mut g = SparseGrid::<2>::new(1);
        g.set_ownership(Ownership::MortonRange {
            lo: BlockKey::from_coord([0, 0]),
            hi: BlockKey::from_coord([1, 1]),
        });
        g.rebuild(&[&[[0, 0]]]);
        let owned: Vec<bool> = g.owned().to_vec();
        // Keys in Morton order: (0,0), (1,0), (0,1), (1,1); the last is outside the range.
        assert_eq!(owned, vec![true, true, true, false]);
    }

    #[test]
    fn a_rebuild_from_the_blocks_of_the_last_one_keeps_the_index_and_new_blocks_remake_it() {
        let mut g = SparseGrid::<3>::new(4);
        let (a, b) = ([[0, 0, 0], [5, 5, 5]], [[0, 0, 0], [1, 0, 0]]);
        g.rebuild(&[&a]);
        let keys = g.keys().to_vec();
        let targets: Vec<u32> = (0..2).flat_map(|p| g.targets(0, p).to_vec()).collect();
        g.rebuild(&[&a]);
        assert_eq!(g.keys(), keys);
        g.rebuild(&[&b]);
        assert_eq!(g.num_blocks(), 12);
        assert!(g.slot(BlockKey::from_coord([5, 5, 5])).is_none());
        // The same blocks split over two sets are another input: the targets are per set.
        g.rebuild(&[&a[..1], &a[1..]]);
        assert_eq!(g.targets(1, 0), &targets[8..]);
        g.rebuild(&[&a]);
        assert_eq!(g.keys(), keys);
        let again: Vec<u32> = (0..2).flat_map(|p| g.targets(0, p).to_vec()).collect();
        assert_eq!(again, targets);
    }

    #[test]
    fn a_rebuild_drops_the_blocks_added_since_even_from_the_same_particle_blocks() {
        let mut g = SparseGrid::<2>::new(1);
        let pb = [[0, 0]];
        g.rebuild(&[&pb]);
        let far = BlockKey::from_coord([9, 9]);
        // A key already active adds nothing.
        g.extend_blocks(&[BlockKey::from_coord([1, 1])]);
        assert_eq!(g.num_blocks(), 4);
        g.extend_blocks(&[far]);
        assert_eq!(g.num_blocks(), 5);
        g.rebuild(&[&pb]);
        assert_eq!(g.num_blocks(), 4);
        assert!(g.slot(far).is_none());
        assert_eq!(g.data().len(), 4 * g.stride());
    }

    #[test]
    fn a_rebuild_under_a_new_ownership_marks_the_new_ghosts() {
        let mut g = SparseGrid::<2>::new(1);
        g.rebuild(&[&[[0, 0]]]);
        assert!(g.owned().iter().all(|&o| o));
        g.set_ownership(Ownership::MortonRange {
            lo: BlockKey::from_coord([0, 0]),
            hi: BlockKey::from_coord([1, 1]),
        });
        g.rebuild(&[&[[0, 0]]]);
        assert_eq!(g.owned(), &[true, true, true, false]);
    }
}
