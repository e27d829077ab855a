//! Particles out of and into a body with their full state: the records a distributed run
//! sends when particles change rank, and the assembly of a body from local and received runs
//! of particles in binned order.
//!
//! A record is `x` (D), `v` (D), `C` (D x D), the material's state words
//! ([`firn_material::Snapshot::WORDS`]) as little-endian `f32`, then the `u32` id: every
//! bit of the particle, so a migrated particle continues exactly as if it had stayed.

use crate::body::{Body, BodyDyn};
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

    /// Replace the particles with `parts` in order (block keys must not decrease); the body
    /// is then binned with its arrays in binned order.
    pub(crate) fn assemble_parts(&mut self, parts: &[Part<'_>]) -> Result<(), String> {
        let rec = record_bytes::<D, M>();
        let total: usize = parts.iter().map(|p| p.count as usize).sum();
        let mut keys: Vec<BlockKey> = Vec::new();
        let mut counts: Vec<u32> = Vec::new();
        for p in parts {
            if let PartSrc::Packed(b) = p.src
                && b.len() != p.count as usize * rec
            {
                return Err(format!(
                    "body `{}`: {} bytes for {} particles of {rec} bytes",
                    self.name(),
                    b.len(),
                    p.count
                ));
            }
            match keys.last() {
                Some(&k) if k == p.key => *counts.last_mut().unwrap_or(&mut 0) += p.count,
                Some(&k) if k > p.key => {
                    return Err(format!("body `{}`: parts out of block order", self.name()));
                }
                _ => {
                    keys.push(p.key);
                    counts.push(p.count);
                }
            }
        }
        let mut nx = Vec::with_capacity(total);
        let mut nv = Vec::with_capacity(total);
        let mut nc = Vec::with_capacity(total);
        let mut ns = Vec::with_capacity(total);
        let mut nid = Vec::with_capacity(total);
        {
            let (x, v, c, s, id) = self.arrays();
            let order = self.binned_order();
            for p in parts {
                match p.src {
                    PartSrc::Local(first) => {
                        for &i in &order[first as usize..(first + p.count) as usize] {
                            let i = i as usize;
                            nx.push(x[i]);
                            nv.push(v[i]);
                            nc.push(c[i]);
                            ns.push(s[i]);
                            nid.push(id[i]);
                        }
                    }
                    PartSrc::Packed(bytes) => {
                        for r in bytes.chunks_exact(rec) {
                            let f: Vec<f32> = words(&r[..rec - 4]).collect();
                            nx.push(Vector::<D>::from_column_slice(&f[..D]));
                            nv.push(Vector::<D>::from_column_slice(&f[D..2 * D]));
                            nc.push(Matrix::<D>::from_column_slice(&f[2 * D..2 * D + D * D]));
                            ns.push(M::unpack(&f[2 * D + D * D..]));
                            let t = &r[rec - 4..];
                            nid.push(u32::from_le_bytes([t[0], t[1], t[2], t[3]]));
                        }
                    }
                }
            }
        }
        // Keep the keys of non-empty blocks only.
        let (keys, counts): (Vec<BlockKey>, Vec<u32>) =
            keys.into_iter().zip(counts).filter(|(_, c)| *c > 0).unzip();
        self.install_sorted(nx, nv, nc, ns, nid, &keys, &counts);
        Ok(())
    }
}
