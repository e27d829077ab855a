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
use rayon::prelude::*;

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
    ///
    /// Every pass runs in parallel over chunks of particles. A sequence that is nearly binned
    /// already (the previous binned order with emitted particles after it) is mostly runs of
    /// equal blocks, so only the first key of each run is sorted and looked up.
    pub fn full_sort(&mut self, block_of: &[[i32; D]]) -> &[u32] {
        let n = block_of.len();
        let chunk = n.div_ceil(4 * rayon::current_num_threads()).max(1);
        // The distinct keys in Morton order, from the first key of every run, made distinct
        // per chunk already: particles in no order (a freshly sampled body) have runs of one,
        // and a key per particle would be 8 bytes each at the high-water mark of the run.
        let mut keys = std::mem::take(&mut self.new_keys);
        keys.clear();
        keys.par_extend(block_of.par_chunks(chunk).flat_map_iter(|part| {
            let mut firsts = Vec::new();
            let mut last = None;
            for c in part {
                let k = BlockKey::from_coord(*c);
                if last != Some(k) {
                    firsts.push(k);
                    last = Some(k);
                }
            }
            firsts.sort_unstable();
            firsts.dedup();
            firsts
        }));
        keys.par_sort_unstable();
        keys.dedup();
        self.new_map.clear();
        for (r, k) in keys.iter().enumerate() {
            self.new_map.insert(*k, r as u32);
        }
        // Each particle's bucket: the rank of its key.
        self.bucket.clear();
        self.bucket.resize(n, 0);
        let ranks = &self.new_map;
        self.bucket
            .par_chunks_mut(chunk)
            .zip(block_of.par_chunks(chunk))
            .for_each(|(out, part)| {
                let mut last: Option<(BlockKey, u32)> = None;
                for (b, c) in out.iter_mut().zip(part) {
                    let k = BlockKey::from_coord(*c);
                    let r = match last {
                        Some((lk, r)) if lk == k => r,
                        _ => ranks[&k],
                    };
                    last = Some((k, r));
                    *b = r;
                }
            });
        self.new_keys = std::mem::replace(&mut self.keys, keys);
        self.finish_sort(n)
    }

    /// Re-bin after particles moved: `codes[i]` is particle `i`'s [`delta_code`] relative to the
    /// block it is binned in now; `far_block(i)` gives the real block of a [`FAR`] particle.
    ///
    /// Returns `None` when no particle changed block (the order is unchanged), otherwise the
    /// gather order as in [`Binning::full_sort`], in a scratch buffer of the binning that the
    /// caller may rewrite or take (by swapping in a buffer of its own). Every pass over the particles runs in
    /// parallel over the blocks, and the result does not depend on the thread count.
    pub fn rebin(
        &mut self,
        codes: &[u8],
        far_block: impl Fn(usize) -> [i32; D] + Sync,
    ) -> Option<&mut Vec<u32>> {
        let stay = stay_code(D);
        if codes.par_iter().all(|&c| c == stay) {
            return None;
        }
        let n = codes.len();
        let nb = self.keys.len();
        let starts = &self.starts;
        let range = |b: usize| starts[b] as usize..starts[b + 1] as usize;
        // Present codes per block as a bit mask (bit CODES marks a FAR particle).
        let mut masks = std::mem::take(&mut self.masks);
        (0..nb)
            .into_par_iter()
            .map(|b| {
                codes[range(b)].iter().fold(0u32, |m, &c| {
                    m | if c == FAR { 1 << Self::CODES } else { 1 << c }
                })
            })
            .collect_into_vec(&mut masks);
        // Candidate destination blocks: the neighbours each block's codes name, and the real
        // blocks of its far particles; sorted and deduplicated, they are the new key list.
        let coords = &self.coords;
        let per_block: Vec<Vec<BlockKey>> = (0..nb)
            .into_par_iter()
            .map(|b| {
                let m = masks[b];
                let mut keys: Vec<BlockKey> = (0..Self::CODES)
                    .filter(|code| m & (1 << code) != 0)
                    .map(|code| BlockKey::from_coord(apply_code(coords[b], code as u8)))
                    .collect();
                if m & (1 << Self::CODES) != 0 {
                    let r = range(b);
                    let far = codes[r.clone()].iter().zip(r).filter(|(c, _)| **c == FAR);
                    keys.extend(far.map(|(_, i)| BlockKey::from_coord(far_block(i))));
                }
                keys
            })
            .collect();
        self.new_keys.clear();
        self.new_keys.extend(per_block.into_iter().flatten());
        self.new_keys.par_sort_unstable();
        self.new_keys.dedup();
        self.new_map.clear();
        for (r, k) in self.new_keys.iter().enumerate() {
            self.new_map.insert(*k, r as u32);
        }
        // Per-block destination table, then each particle's bucket.
        let new_map = &self.new_map;
        self.table.clear();
        self.table.resize(nb * Self::CODES, u32::MAX);
        self.table
            .par_chunks_mut(Self::CODES)
            .enumerate()
            .for_each(|(b, row)| {
                for (code, slot) in row.iter_mut().enumerate() {
                    if masks[b] & (1 << code) != 0 {
                        let k = BlockKey::from_coord(apply_code(coords[b], code as u8));
                        *slot = new_map[&k];
                    }
                }
            });
        self.bucket.clear();
        self.bucket.resize(n, 0);
        let table = &self.table;
        split_at_starts(&mut self.bucket, starts)
            .into_par_iter()
            .enumerate()
            .for_each(|(b, out)| {
                let r = range(b);
                let row = &table[b * Self::CODES..(b + 1) * Self::CODES];
                for ((slot, &c), i) in out.iter_mut().zip(&codes[r.clone()]).zip(r) {
                    *slot = if c == FAR {
                        new_map[&BlockKey::from_coord(far_block(i))]
                    } else {
                        row[c as usize]
                    };
                }
            });
        self.masks = masks;
        std::mem::swap(&mut self.keys, &mut self.new_keys);
        self.finish_sort(n);
        Some(&mut self.order)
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

    /// Stable counting sort of `bucket` (ranks into `keys`) into `order`, rebuilding ranges and
    /// map. In parallel over chunks of the particles: each chunk counts and sorts its own
    /// particles, then each block gathers its particles chunk by chunk, which is the stable
    /// order whatever the chunking (so whatever the thread count).
    fn finish_sort(&mut self, n: usize) -> &[u32] {
        let nb = self.keys.len();
        self.coords.clear();
        self.coords.extend(self.keys.iter().map(|k| k.coord::<D>()));
        self.map.clear();
        for (b, k) in self.keys.iter().enumerate() {
            self.map.insert(*k, b as u32);
        }
        let chunks = (n / MIN_CHUNK).clamp(1, 4 * rayon::current_num_threads());
        let chunk_len = n.div_ceil(chunks).max(1);
        let chunks = n.div_ceil(chunk_len).max(1);
        // Per chunk: the count of each block, then its local start (prefix over the blocks).
        let bucket = &self.bucket;
        self.cursor.clear();
        self.cursor.resize(chunks * nb, 0);
        self.cursor
            .par_chunks_mut(nb.max(1))
            .zip(bucket.par_chunks(chunk_len))
            .for_each(|(count, part)| {
                for &b in part {
                    count[b as usize] += 1;
                }
            });
        self.starts.clear();
        self.starts.resize(nb + 1, 0);
        for c in 0..chunks {
            for b in 0..nb {
                self.starts[b + 1] += self.cursor[c * nb + b];
            }
        }
        for b in 0..nb {
            self.starts[b + 1] += self.starts[b];
        }
        // Each chunk sorts its particles by block into its own range of `order` (scratch here).
        let counts = &self.cursor;
        self.order.clear();
        self.order.resize(n, 0);
        let local_starts: Vec<Vec<u32>> = self
            .order
            .par_chunks_mut(chunk_len)
            .zip(bucket.par_chunks(chunk_len))
            .enumerate()
            .map(|(c, (out, part))| {
                let count = &counts[c * nb..(c + 1) * nb];
                let mut start = Vec::with_capacity(nb + 1);
                start.push(0u32);
                for &k in count {
                    start.push(start[start.len() - 1] + k);
                }
                let mut cursor = start.clone();
                let base = (c * chunk_len) as u32;
                for (k, &b) in part.iter().enumerate() {
                    let slot = &mut cursor[b as usize];
                    out[*slot as usize] = base + k as u32;
                    *slot += 1;
                }
                start
            })
            .collect();
        // Each block gathers its particles from the chunks, in chunk order, into `bucket` (no
        // longer needed), which then becomes the order.
        let sorted = &self.order;
        split_at_starts(&mut self.bucket, &self.starts)
            .into_par_iter()
            .enumerate()
            .for_each(|(b, out)| {
                let mut at = 0;
                for (c, start) in local_starts.iter().enumerate() {
                    let (s, e) = (start[b] as usize, start[b + 1] as usize);
                    let from = &sorted[c * chunk_len + s..c * chunk_len + e];
                    out[at..at + from.len()].copy_from_slice(from);
                    at += from.len();
                }
            });
        std::mem::swap(&mut self.bucket, &mut self.order);
        &self.order
    }
}

/// Particles per chunk below which the parallel counting sort takes fewer chunks.
const MIN_CHUNK: usize = 1 << 14;

/// `data` cut into the ranges `starts[b] .. starts[b + 1]` (`starts` increasing from 0 to
/// `data.len()`), for writing each block's range in parallel.
fn split_at_starts<'a, T>(mut data: &'a mut [T], starts: &[u32]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(starts.len().saturating_sub(1));
    for w in starts.windows(2) {
        let (head, rest) = std::mem::take(&mut data).split_at_mut((w[1] - w[0]) as usize);
        out.push(head);
        data = rest;
    }
    out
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

    /// Blocks of `n` particles spread over a few blocks, then moved by random deltas with a
    /// few far jumps: the current bins and the moved ones.
    fn moved_blocks(n: usize, seed: u64) -> (Vec<[i32; 3]>, Vec<[i32; 3]>) {
        let mut state = seed;
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as i32
        };
        let blocks: Vec<[i32; 3]> = (0..n).map(|_| [rnd() % 9, rnd() % 7, rnd() % 5]).collect();
        let moved = blocks
            .iter()
            .map(|c| match rnd() % 100 {
                0..70 => *c,
                70..99 => [
                    c[0] + rnd() % 3 - 1,
                    c[1] + rnd() % 3 - 1,
                    c[2] + rnd() % 3 - 1,
                ],
                _ => [c[0] - 6, c[1] + 4, c[2] + 9],
            })
            .collect();
        (blocks, moved)
    }

    #[test]
    fn the_parallel_sort_gives_one_order_whatever_the_thread_count() {
        // 300k particles: several chunks of the counting sort on any thread count.
        let (blocks, moved) = moved_blocks(300_000, 99);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut b = Binning::<3>::default();
                let first = b.full_sort(&blocks).to_vec();
                let binned: Vec<[i32; 3]> = first.iter().map(|&i| blocks[i as usize]).collect();
                let now: Vec<[i32; 3]> = first.iter().map(|&i| moved[i as usize]).collect();
                let codes: Vec<u8> = (0..binned.len())
                    .map(|i| delta_code(binned[i], now[i]))
                    .collect();
                let order = b.rebin(&codes, |i| now[i]).expect("moved").to_vec();
                (first, order, b.starts().to_vec(), b.keys().to_vec())
            })
        };
        let one = run(1);
        for threads in [2, 3, 8] {
            assert!(run(threads) == one, "{threads} threads");
        }
        // And it is the stable sort: against a plain sort by (block key, old position).
        let (first, order, _, _) = one;
        let now: Vec<BlockKey> = first
            .iter()
            .map(|&i| BlockKey::from_coord(moved[i as usize]))
            .collect();
        let mut reference: Vec<u32> = (0..now.len() as u32).collect();
        reference.sort_by_key(|&i| (now[i as usize], i));
        assert_eq!(order, reference);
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
