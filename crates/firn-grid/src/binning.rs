//! Particle binning: particles sorted by block, with per-block ranges.
//!
//! The first binning of a body is a counting sort over all particles. After that, particles move
//! less than one cell per step (the CFL condition), so a particle's block changes by at most one
//! per axis; G2P records that change as a one-byte [`delta_code`] and [`Binning::rebin`] turns the
//! codes into the next order with a stable counting sort whose bucket lookups go through a small
//! per-block table instead of a hash of every particle. Particles that jumped further ([`FAR`])
//! fall back to a hash lookup of their real block.
//!
//! Order is deterministic: blocks in Morton order, particles inside a block in their previous
//! order (the sort is stable), whatever the thread count.

use crate::key::BlockKey;
use hashbrown::HashMap;

/// Delta code of a particle that moved more than one block along some axis.
pub const FAR: u8 = u8::MAX;

/// Delta code of a particle that stayed in its block: `(3^D - 1) / 2`.
pub const fn stay_code(d: usize) -> u8 {
    ((3usize.pow(d as u32) - 1) / 2) as u8
}

/// One-byte code of the block move `new - old` (each component in -1..=1), or [`FAR`].
#[inline(always)]
pub fn delta_code<const D: usize>(old: [i32; D], new: [i32; D]) -> u8 {
    let mut code = 0i32;
    let mut scale = 1i32;
    let mut far = false;
    for a in 0..D {
        let d = new[a] - old[a];
        far |= !(-1..=1).contains(&d);
        code += (d + 1) * scale;
        scale *= 3;
    }
    if far { FAR } else { code as u8 }
}

#[inline(always)]
fn apply_code<const D: usize>(c: [i32; D], code: u8) -> [i32; D] {
    let mut out = c;
    let mut rest = code as i32;
    for o in out.iter_mut() {
        *o += rest % 3 - 1;
        rest /= 3;
    }
    out
}

/// Particles of one body sorted by block: block list in Morton order and per-block ranges.
#[derive(Clone, Debug, Default)]
pub struct Binning<const D: usize> {
    keys: Vec<BlockKey>,
    coords: Vec<[i32; D]>,
    starts: Vec<u32>,
    map: HashMap<BlockKey, u32>,
    // Scratch reused across steps.
    order: Vec<u32>,
    bucket: Vec<u32>,
    cursor: Vec<u32>,
    table: Vec<u32>,
    masks: Vec<u32>,
    new_map: HashMap<BlockKey, u32>,
    new_keys: Vec<BlockKey>,
}

impl<const D: usize> Binning<D> {
    /// Number of codes per block (`3^D`).
    const CODES: usize = 3usize.pow(D as u32);

    /// Number of non-empty particle blocks.
    pub fn num_blocks(&self) -> usize {
        self.keys.len()
    }

    /// Keys of the particle blocks, in Morton order.
    pub fn keys(&self) -> &[BlockKey] {
        &self.keys
    }

    /// Block coordinates of the particle blocks, in Morton order.
    pub fn coords(&self) -> &[[i32; D]] {
        &self.coords
    }

    /// Particle range starts: block `b` holds particles `starts[b] .. starts[b + 1]`.
    pub fn starts(&self) -> &[u32] {
        &self.starts
    }

    /// Index of the particle block with key `k`, if particles live there.
    pub fn block_index(&self, k: BlockKey) -> Option<u32> {
        self.map.get(&k).copied()
    }

    /// Sort all particles by block from scratch; `block_of[i]` is particle `i`'s block.
    ///
    /// Returns the gather order: the new particle `j` is the old particle `order[j]`.
    pub fn full_sort(&mut self, block_of: &[[i32; D]]) -> &[u32] {
        let n = block_of.len();
        self.new_map.clear();
        self.new_keys.clear();
        self.bucket.clear();
        self.bucket.reserve(n);
        for c in block_of {
            let k = BlockKey::from_coord(*c);
            let next = self.new_keys.len() as u32;
            let slot = *self.new_map.entry(k).or_insert_with(|| {
                self.new_keys.push(k);
                next
            });
            self.bucket.push(slot);
        }
        // Rank the unique keys in Morton order; remap provisional slots to ranks.
        let mut ranked: Vec<u32> = (0..self.new_keys.len() as u32).collect();
        ranked.sort_unstable_by_key(|&s| self.new_keys[s as usize]);
        let mut rank_of_slot = vec![0u32; ranked.len()];
        for (r, &s) in ranked.iter().enumerate() {
            rank_of_slot[s as usize] = r as u32;
        }
        for b in &mut self.bucket {
            *b = rank_of_slot[*b as usize];
        }
        self.keys.clear();
        self.keys
            .extend(ranked.iter().map(|&s| self.new_keys[s as usize]));
        self.finish_sort(n)
    }

    /// Re-bin after particles moved: `codes[i]` is particle `i`'s [`delta_code`] relative to the
    /// block it is binned in now; `far_block(i)` gives the real block of a [`FAR`] particle.
    ///
    /// Returns `None` when no particle changed block (the order is unchanged), otherwise the
    /// gather order as in [`Binning::full_sort`].
    pub fn rebin(
        &mut self,
        codes: &[u8],
        mut far_block: impl FnMut(usize) -> [i32; D],
    ) -> Option<&[u32]> {
        let stay = stay_code(D);
        if codes.iter().all(|&c| c == stay) {
            return None;
        }
        let n = codes.len();
        let nb = self.keys.len();
        // Present codes per block as a bit mask (bit CODES marks a FAR particle).
        let mut masks = std::mem::take(&mut self.masks);
        masks.clear();
        masks.resize(nb, 0);
        for b in 0..nb {
            let (s, e) = (self.starts[b] as usize, self.starts[b + 1] as usize);
            let mut m = 0u32;
            for &c in &codes[s..e] {
                m |= if c == FAR { 1 << Self::CODES } else { 1 << c };
            }
            masks[b] = m;
        }
        // Candidate destination blocks.
        self.new_map.clear();
        self.new_keys.clear();
        let mut far_keys = Vec::new();
        for b in 0..nb {
            let m = masks[b];
            for code in 0..Self::CODES {
                if m & (1 << code) != 0 {
                    let k = BlockKey::from_coord(apply_code(self.coords[b], code as u8));
                    if !self.new_map.contains_key(&k) {
                        self.new_map.insert(k, 0);
                        self.new_keys.push(k);
                    }
                }
            }
            if m & (1 << Self::CODES) != 0 {
                let (s, e) = (self.starts[b] as usize, self.starts[b + 1] as usize);
                for (i, &c) in codes[s..e].iter().enumerate() {
                    if c == FAR {
                        let k = BlockKey::from_coord(far_block(s + i));
                        far_keys.push(k);
                        if !self.new_map.contains_key(&k) {
                            self.new_map.insert(k, 0);
                            self.new_keys.push(k);
                        }
                    }
                }
            }
        }
        self.new_keys.sort_unstable();
        for (r, k) in self.new_keys.iter().enumerate() {
            self.new_map.insert(*k, r as u32);
        }
        // Per-block destination table, then each particle's bucket.
        self.table.clear();
        self.table.resize(nb * Self::CODES, u32::MAX);
        for b in 0..nb {
            for code in 0..Self::CODES {
                if masks[b] & (1 << code) != 0 {
                    let k = BlockKey::from_coord(apply_code(self.coords[b], code as u8));
                    self.table[b * Self::CODES + code] = self.new_map[&k];
                }
            }
        }
        self.bucket.clear();
        self.bucket.reserve(n);
        let mut far_iter = far_keys.into_iter();
        for b in 0..nb {
            let (s, e) = (self.starts[b] as usize, self.starts[b + 1] as usize);
            let row = &self.table[b * Self::CODES..(b + 1) * Self::CODES];
            for &c in &codes[s..e] {
                let r = if c == FAR {
                    let k = far_iter.next().unwrap_or_default();
                    self.new_map[&k]
                } else {
                    row[c as usize]
                };
                self.bucket.push(r);
            }
        }
        self.masks = masks;
        std::mem::swap(&mut self.keys, &mut self.new_keys);
        Some(self.finish_sort(n))
    }

    /// Take particles that are already in binned order: block `keys[b]` (strictly increasing)
    /// holds the next `counts[b]` particles. Returns the number of particles.
    pub fn set_sorted(&mut self, keys: &[BlockKey], counts: &[u32]) -> usize {
        debug_assert!(keys.windows(2).all(|w| w[0] < w[1]), "keys must increase");
        self.keys.clear();
        self.keys.extend_from_slice(keys);
        self.coords.clear();
        self.coords.extend(keys.iter().map(|k| k.coord::<D>()));
        self.map.clear();
        self.starts.clear();
        self.starts.push(0);
        let mut n = 0u32;
        for (b, (k, c)) in keys.iter().zip(counts).enumerate() {
            self.map.insert(*k, b as u32);
            n += c;
            self.starts.push(n);
        }
        n as usize
    }

    /// Stable counting sort of `bucket` (ranks into `keys`) into `order`, rebuilding ranges and map.
    fn finish_sort(&mut self, n: usize) -> &[u32] {
        let nb = self.keys.len();
        self.coords.clear();
        self.coords.extend(self.keys.iter().map(|k| k.coord::<D>()));
        self.map.clear();
        for (b, k) in self.keys.iter().enumerate() {
            self.map.insert(*k, b as u32);
        }
        self.cursor.clear();
        self.cursor.resize(nb + 1, 0);
        for &b in &self.bucket {
            self.cursor[b as usize + 1] += 1;
        }
        for b in 0..nb {
            self.cursor[b + 1] += self.cursor[b];
        }
        self.starts.clear();
        self.starts.extend_from_slice(&self.cursor);
        self.order.clear();
        self.order.resize(n, 0);
        for (i, &b) in self.bucket.iter().enumerate() {
            let slot = &mut self.cursor[b as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        &self.order
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_sort_orders_blocks_by_key_and_is_stable() {
        let blocks = [[1, 0], [0, 0], [1, 0], [0, 1], [0, 0]];
        let mut b = Binning::<2>::default();
        let order = b.full_sort(&blocks).to_vec();
        assert_eq!(order, vec![1, 4, 0, 2, 3]);
        assert_eq!(b.coords(), &[[0, 0], [1, 0], [0, 1]]);
        assert_eq!(b.starts(), &[0, 2, 4, 5]);
    }

    #[test]
    fn rebin_matches_a_full_sort() {
        // 3D: particles spread over a few blocks, then moved by random deltas including far jumps.
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as i32
        };
        let n = 5000;
        let mut blocks: Vec<[i32; 3]> = (0..n).map(|_| [rnd() % 5, rnd() % 4, rnd() % 3]).collect();
        let mut b = Binning::<3>::default();
        let order = b.full_sort(&blocks).to_vec();
        blocks = order.iter().map(|&i| blocks[i as usize]).collect();
        for round in 0..5 {
            let moved: Vec<[i32; 3]> = blocks
                .iter()
                .map(|c| {
                    let r = rnd() % 100;
                    if r < 70 {
                        *c
                    } else if r < 98 {
                        [
                            c[0] + rnd() % 3 - 1,
                            c[1] + rnd() % 3 - 1,
                            c[2] + rnd() % 3 - 1,
                        ]
                    } else {
                        [c[0] + 5, c[1] - 7, c[2]]
                    }
                })
                .collect();
            // Current bins: particle i is in block blocks[i].
            let codes: Vec<u8> = (0..n).map(|i| delta_code(blocks[i], moved[i])).collect();
            let order = b.rebin(&codes, |i| moved[i]).expect("moved").to_vec();
            let mut reference = Binning::<3>::default();
            let ref_order = reference.full_sort(&moved).to_vec();
            assert_eq!(order, ref_order, "round {round}");
            assert_eq!(b.starts(), reference.starts());
            assert_eq!(b.coords(), reference.coords());
            blocks = order.iter().map(|&i| moved[i as usize]).collect();
        }
    }

    #[test]
    fn rebin_without_moves_keeps_the_order() {
        let blocks = [[0, 0, 0], [1, 0, 0]];
        let mut b = Binning::<3>::default();
        b.full_sort(&blocks);
        let codes = [stay_code(3); 2];
        assert!(b.rebin(&codes, |_| [0, 0, 0]).is_none());
    }

    #[test]
    fn delta_codes_round_trip() {
        for dx in -1..=1 {
            for dy in -1..=1 {
                let c = delta_code([5, 5], [5 + dx, 5 + dy]);
                assert_eq!(apply_code([5, 5], c), [5 + dx, 5 + dy]);
            }
        }
        assert_eq!(delta_code([0, 0], [2, 0]), FAR);
        assert_eq!(delta_code([0, 0], [0, 0]), stay_code(2));
    }
}
