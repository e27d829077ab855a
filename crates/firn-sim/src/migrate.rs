//! Particles out of and into a body with their full state: the records a distributed run
//! sends when particles change rank, and the assembly of a body from local and received runs
//! of particles in binned order.
//!
//! A record is `x` (D), `v` (D), `C` (D x D), the material's state words
//! ([`firn_material::Snapshot::WORDS`]) as little-endian `f32`, then the `u32` id: every
//! bit of the particle, so a migrated particle continues exactly as if it had stayed.

use crate::body::{Body, BodyDyn, reserve_for};
use firn_grid::BlockKey;
use firn_material::Snapshot;
use firn_math::{Matrix, Vector};

/// Where the particles of one [`Part`] come from.
#[derive(Clone, Copy, Debug)]
pub enum PartSrc<'a> {
    /// This body's particles at binned positions `first .. first + count`.
    Local(u32),
    /// `count` records packed by [`crate::BodyDyn::pack`] (of a body of the same model).
    Packed(&'a [u8]),
}

/// A run of particles of one block, in binned order.
#[derive(Clone, Copy, Debug)]
pub struct Part<'a> {
    /// The particle block they are binned in.
    pub key: BlockKey,
    /// How many.
    pub count: u32,
    /// Where they come from.
    pub src: PartSrc<'a>,
}

/// Bytes of one record of model `M` in dimension `D`.
pub(crate) const fn record_bytes<const D: usize, M: Snapshot<D>>() -> usize {
    4 * (2 * D + D * D + M::WORDS + 1)
}

fn put(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn words(b: &[u8]) -> impl Iterator<Item = f32> + '_ {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

impl<const D: usize, M: Snapshot<D>> Body<D, M> {
    /// Append the records of binned positions `lo .. hi`.
    pub(crate) fn pack_binned(&self, lo: usize, hi: usize, out: &mut Vec<u8>) {
        let (x, v, c, s, id) = self.arrays();
        let order = self.binned_order();
        out.reserve((hi - lo) * record_bytes::<D, M>());
        let mut w = Vec::with_capacity(M::WORDS);
        for &i in &order[lo..hi] {
            let i = i as usize;
            put(out, x[i].as_slice());
            put(out, v[i].as_slice());
            put(out, c[i].as_slice());
            w.clear();
            M::pack(&s[i], &mut w);
            put(out, &w);
            out.extend_from_slice(&id[i].to_le_bytes());
        }
    }

    /// Replace the particles with `parts` in order (block keys must not decrease; a local
    /// part is one whole particle block). Works in place: received particles take the array
    /// slots of the ones that left, the rest are appended or the tail is moved into the
    /// remaining holes, and only the binned order is rebuilt, so a step that moves a few
    /// particles costs a few record copies and one pass over the `u32` order. The array order
    /// is then not the binned one; everything that reads the arrays in order goes through
    /// [`crate::BodyDyn::apply_order`] or the order.
    pub(crate) fn assemble_parts(&mut self, parts: &[Part<'_>]) -> Result<(), String> {
        let rec = record_bytes::<D, M>();
        let name = self.name().to_string();
        let n = self.x.len();
        if self.order.len() != n {
            return Err(format!("body `{name}` is not binned"));
        }
        // A body never binned has no blocks: every particle is a hole.
        let starts = match self.binning.starts() {
            [] => vec![0, n as u32],
            s => s.to_vec(),
        };
        let nb = starts.len() - 1;
        let mut kept = vec![false; nb];
        let (mut keys, mut counts): (Vec<BlockKey>, Vec<u32>) = (Vec::new(), Vec::new());
        for p in parts {
            match p.src {
                PartSrc::Packed(b) if b.len() != p.count as usize * rec => {
                    return Err(format!(
                        "body `{name}`: {} bytes for {} particles of {rec} bytes",
                        b.len(),
                        p.count
                    ));
                }
                PartSrc::Local(first) => {
                    let b = starts.partition_point(|&s| s < first);
                    if b >= nb || starts[b] != first || starts[b + 1] - first != p.count {
                        return Err(format!("body `{name}`: a local part is not one block"));
                    }
                    if std::mem::replace(&mut kept[b], true) {
                        return Err(format!("body `{name}`: block {b} used twice"));
                    }
                }
                PartSrc::Packed(_) => {}
            }
            match keys.last() {
                Some(&k) if k == p.key => {
                    if let Some(c) = counts.last_mut() {
                        *c += p.count;
                    }
                }
                Some(&k) if k > p.key => {
                    return Err(format!("body `{name}`: parts out of block order"));
                }
                _ => {
                    keys.push(p.key);
                    counts.push(p.count);
                }
            }
        }
        // Slots of the particles that are not kept, ascending.
        let mut holes: Vec<u32> = (0..nb)
            .filter(|&b| !kept[b])
            .flat_map(|b| {
                self.order[starts[b] as usize..starts[b + 1] as usize]
                    .iter()
                    .copied()
            })
            .collect();
        holes.sort_unstable();
        // Received particles fill the lowest holes, then go to the end.
        let received: usize = parts
            .iter()
            .filter(|p| matches!(p.src, PartSrc::Packed(_)))
            .map(|p| p.count as usize)
            .sum();
        let grown = n + received.saturating_sub(holes.len());
        reserve_for(&mut self.x, grown);
        reserve_for(&mut self.v, grown);
        reserve_for(&mut self.c, grown);
        reserve_for(&mut self.s, grown);
        reserve_for(&mut self.id, grown);
        let mut placed: Vec<u32> = Vec::with_capacity(received);
        let mut next_hole = 0;
        for p in parts {
            let PartSrc::Packed(bytes) = p.src else {
                continue;
            };
            for r in bytes.chunks_exact(rec) {
                let f: Vec<f32> = words(&r[..rec - 4]).collect();
                let x = Vector::<D>::from_column_slice(&f[..D]);
                let v = Vector::<D>::from_column_slice(&f[D..2 * D]);
                let c = Matrix::<D>::from_column_slice(&f[2 * D..2 * D + D * D]);
                let s = M::unpack(&f[2 * D + D * D..]);
                let t = &r[rec - 4..];
                let id = u32::from_le_bytes([t[0], t[1], t[2], t[3]]);
                let at = match holes.get(next_hole) {
                    Some(&h) => {
                        next_hole += 1;
                        let h = h as usize;
                        (self.x[h], self.v[h], self.c[h], self.s[h], self.id[h]) = (x, v, c, s, id);
                        h
                    }
                    None => {
                        self.x.push(x);
                        self.v.push(v);
                        self.c.push(c);
                        self.s.push(s);
                        self.id.push(id);
                        self.x.len() - 1
                    }
                };
                placed.push(at as u32);
            }
        }
        // Close the remaining holes with the live particles of the tail.
        let rest = &holes[next_hole..];
        let len = self.x.len() - rest.len();
        let mut remap: std::collections::HashMap<u32, u32> = std::collections::HashMap::new();
        let low_holes = rest.iter().copied().filter(|&h| (h as usize) < len);
        let tail_live = (len..self.x.len())
            .map(|i| i as u32)
            .filter(|i| rest.binary_search(i).is_err());
        for (h, i) in low_holes.zip(tail_live) {
            let (hu, iu) = (h as usize, i as usize);
            self.x[hu] = self.x[iu];
            self.v[hu] = self.v[iu];
            self.c[hu] = self.c[iu];
            self.s[hu] = self.s[iu];
            self.id[hu] = self.id[iu];
            remap.insert(i, h);
        }
        self.x.truncate(len);
        self.v.truncate(len);
        self.c.truncate(len);
        self.s.truncate(len);
        self.id.truncate(len);
        // The new binned order.
        let at = |i: u32| remap.get(&i).copied().unwrap_or(i);
        let mut order = Vec::with_capacity(len);
        let mut received = placed.into_iter();
        for p in parts {
            match p.src {
                PartSrc::Local(first) => order.extend(
                    self.order[first as usize..(first + p.count) as usize]
                        .iter()
                        .map(|&i| at(i)),
                ),
                PartSrc::Packed(_) => {
                    order.extend(received.by_ref().take(p.count as usize).map(at));
                }
            }
        }
        let (keys, counts): (Vec<BlockKey>, Vec<u32>) =
            keys.into_iter().zip(counts).filter(|(_, c)| *c > 0).unzip();
        self.install_order(order, &keys, &counts);
        Ok(())
    }
}
