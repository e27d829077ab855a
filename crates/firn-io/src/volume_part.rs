//! Volumes built in parts, for distributed runs: each part rasterises only the leaves it owns,
//! from its own particles and copies of the others' particles near those leaves, and the parts
//! are then joined into the very grids [`crate::rasterise`] builds from all particles at once.
//!
//! Why the parts are exact: every value of a leaf depends only on the particles within
//! [`reach_voxels`] of it (the splat's 2^D voxels; for the level set the sphere shell, the
//! fixed number of propagation passes of the outer band and of the interior depth, each of
//! which moves information one voxel), and on those particles only through sums and minima
//! taken in particle order. Given every particle within that reach, in the same relative order
//! as the whole set, a part computes the same floats for its leaves. Only merging the 8^3
//! interior tiles into 128^3 ones needs every leaf; [`Volumes::absorb_part`] and
//! [`Volumes::finish_parts`] do it once the parts are joined.

use hashbrown::HashMap;

use crate::error::{IoError, Result};
use crate::vdb::{
    LEAF_VOXELS, LeafBlock, LeafMask, Tile, TileSpan, VdbGrid, VdbValue, leaf_origin,
};
use crate::volume::{
    EXACT_SHELL, ParticleVolume, VolumeSettings, Volumes, collapse_interior, rasterise_leaves,
    validate,
};

/// Checks particles and settings as [`crate::rasterise`] does, without rasterising.
pub fn check_particles(p: &ParticleVolume, s: &VolumeSettings) -> Result<()> {
    validate(p, s)
}

/// Voxels (along each axis) around a leaf beyond which no particle changes any of the leaf's
/// values, counted from a particle's base voxel (the voxel its position rounds down to).
pub fn reach_voxels(s: &VolumeSettings) -> i32 {
    // The splat writes the base voxel and the next one along each axis.
    let splat = 1.0f64;
    let surface = s.surface_radius.map_or(0.0, |r| {
        let rv = f64::from(r) / f64::from(s.voxel_size);
        let w = f64::from(s.half_band_voxels);
        let shell = rv + f64::from(EXACT_SHELL).min(w);
        let outer = if w > f64::from(EXACT_SHELL) {
            (w - f64::from(EXACT_SHELL)).ceil() + 1.0
        } else {
            0.0
        };
        // Sphere shell, outer-band passes, the crossing's one voxel, interior passes; a leaf
        // exists where a sphere's band reaches.
        (shell + outer + 1.0 + w.ceil() + 1.0).max(rv + w)
    });
    // One voxel for the base voxel's rounding, one for the radius's f32 rounding.
    splat.max(surface).ceil() as i32 + 2
}

/// The base voxel of position `x` (its index coordinates rounded down; k = 0 in 2D).
fn base_voxel(x: [f32; 3], s: &VolumeSettings) -> [i32; 3] {
    let inv_dx = 1.0 / f64::from(s.voxel_size);
    let mut b = [0i32; 3];
    for a in 0..s.dimension {
        b[a] = ((f64::from(x[a]) - s.origin[a]) * inv_dx).floor() as i32;
    }
    b
}

/// Particles per leaf of their base voxel, sorted by leaf origin: the work of each leaf, for
/// cutting the leaves between parts. Positions must have passed [`check_particles`].
pub fn leaf_weights(positions: &[[f32; 3]], s: &VolumeSettings) -> Vec<([i32; 3], u64)> {
    let mut counts: HashMap<[i32; 3], u64> = HashMap::new();
    for &x in positions {
        *counts.entry(leaf_origin(base_voxel(x, s))).or_default() += 1;
    }
    let mut v: Vec<([i32; 3], u64)> = counts.into_iter().collect();
    v.sort_unstable();
    v
}

/// For every particle, in order, each part other than `me` that owns a leaf within
/// [`reach_voxels`] of it: `send(particle, part)`, parts ascending. `owner` maps a leaf origin
/// to its part and must be the same function in every part.
pub fn ghost_targets(
    positions: &[[f32; 3]],
    s: &VolumeSettings,
    owner: &dyn Fn([i32; 3]) -> usize,
    me: usize,
    send: &mut dyn FnMut(usize, usize),
) {
    let reach = reach_voxels(s);
    let axes = s.dimension;
    // The parts near a leaf of base voxels, the same for every particle in it.
    let mut near: HashMap<[i32; 3], Vec<usize>> = HashMap::new();
    for (i, &x) in positions.iter().enumerate() {
        let leaf = leaf_origin(base_voxel(x, s));
        let parts = near.entry(leaf).or_insert_with(|| {
            let mut lo = [0i32; 3];
            let mut hi = [0i32; 3];
            for a in 0..axes {
                lo[a] = leaf_origin([leaf[a] - reach, 0, 0])[0];
                hi[a] = leaf[a] + 7 + reach;
            }
            let mut parts = Vec::new();
            let mut o = lo;
            loop {
                let p = owner(o);
                if p != me && !parts.contains(&p) {
                    parts.push(p);
                }
                // Next leaf origin of the box, z fastest.
                let mut a = axes;
                loop {
                    if a == 0 {
                        parts.sort_unstable();
                        return parts;
                    }
                    a -= 1;
                    o[a] += 8;
                    if o[a] <= hi[a] {
                        break;
                    }
                    o[a] = lo[a];
                }
            }
        });
        for &p in parts.iter() {
            send(i, p);
        }
    }
}

/// [`crate::rasterise`] keeping only the leaves (and interior tiles) whose origin `keep`
/// accepts; the level set's interior tiles stay 8^3 until [`Volumes::finish_parts`].
/// `p` must hold every particle within [`reach_voxels`] of each kept leaf, in the order of
/// the whole set, for the kept leaves to be those of the whole set.
pub fn rasterise_part(
    p: &ParticleVolume,
    s: &VolumeSettings,
    keep: &dyn Fn([i32; 3]) -> bool,
) -> Result<Volumes> {
    rasterise_leaves(p, s, keep)
}

fn malformed(reason: impl Into<String>) -> IoError {
    IoError::MalformedPart {
        reason: reason.into(),
    }
}

fn put_grid<T: VdbValue>(g: &VdbGrid<T>, out: &mut Vec<u8>) {
    let mut leaves: Vec<(&[i32; 3], &LeafBlock<T>)> = g.leaves.iter().collect();
    leaves.sort_unstable_by_key(|l| *l.0);
    out.extend_from_slice(&(leaves.len() as u64).to_le_bytes());
    for (o, l) in leaves {
        o.iter()
            .for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
        l.active.put(out);
        l.values.iter().for_each(|v| v.put(out));
    }
    out.extend_from_slice(&(g.tiles.len() as u64).to_le_bytes());
    for t in &g.tiles {
        let span = match t.span {
            TileSpan::Voxels8 => 0u8,
            TileSpan::Voxels128 => 1,
            TileSpan::Voxels4096 => 2,
        };
        out.extend_from_slice(&[span, u8::from(t.active)]);
        t.origin
            .iter()
            .for_each(|c| out.extend_from_slice(&c.to_le_bytes()));
        t.value.put(out);
    }
}

/// Reads what [`put_grid`] wrote, failing on a short or inconsistent message.
struct Reader<'a> {
    b: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.b.len() < n {
            return Err(malformed(format!(
                "{} bytes left where {n} were expected",
                self.b.len()
            )));
        }
        let (now, rest) = self.b.split_at(n);
        self.b = rest;
        Ok(now)
    }
    fn u64(&mut self) -> Result<u64> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    }
    fn origin(&mut self) -> Result<[i32; 3]> {
        let b = self.take(12)?;
        Ok(std::array::from_fn(|a| {
            i32::from_le_bytes([b[4 * a], b[4 * a + 1], b[4 * a + 2], b[4 * a + 3]])
        }))
    }
    /// A count of records of at least `min` bytes each, refused when the message cannot hold
    /// them (so a corrupt count allocates nothing).
    fn count(&mut self, min: usize) -> Result<usize> {
        let n = self.u64()?;
        if n > (self.b.len() / min) as u64 {
            return Err(malformed(format!(
                "{n} records cannot fit in {} bytes",
                self.b.len()
            )));
        }
        Ok(n as usize)
    }
}

fn take_grid<T: VdbValue>(r: &mut Reader, g: &mut VdbGrid<T>) -> Result<()> {
    let leaf_bytes = 12 + 64 + LEAF_VOXELS * T::BYTES;
    for _ in 0..r.count(leaf_bytes)? {
        let o = r.origin()?;
        let mut active = LeafMask::EMPTY;
        for (w, c) in active.0.iter_mut().zip(r.take(64)?.chunks_exact(8)) {
            *w = u64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
        }
        let vals = r.take(LEAF_VOXELS * T::BYTES)?;
        let values = std::array::from_fn(|n| T::get(&vals[n * T::BYTES..(n + 1) * T::BYTES]));
        if o != leaf_origin(o) || g.leaves.insert(o, LeafBlock { values, active }).is_some() {
            return Err(malformed(format!(
                "grid '{}': leaf {o:?} is misaligned or in two parts",
                g.name
            )));
        }
    }
    for _ in 0..r.count(14 + T::BYTES)? {
        let head = r.take(2)?;
        let span = match head[0] {
            0 => TileSpan::Voxels8,
            1 => TileSpan::Voxels128,
            2 => TileSpan::Voxels4096,
            k => return Err(malformed(format!("tile span code {k}"))),
        };
        let origin = r.origin()?;
        let value = T::get(r.take(T::BYTES)?);
        g.tiles.push(Tile {
            span,
            origin,
            value,
            active: head[1] != 0,
        });
    }
    Ok(())
}

impl Volumes {
    /// This part's leaves and tiles of every grid, as bytes for [`Volumes::absorb_part`].
    pub fn encode_part(&self) -> Vec<u8> {
        let mut out = Vec::new();
        put_grid(&self.density, &mut out);
        put_grid(&self.velocity, &mut out);
        if let Some(s) = &self.surface {
            put_grid(s, &mut out);
        }
        self.extras.iter().for_each(|g| put_grid(g, &mut out));
        out
    }

    /// Adds the leaves and tiles of another part ([`Volumes::encode_part`] of volumes built
    /// with the same settings and extras). Refuses a malformed message or a leaf that two
    /// parts hold ([`IoError::MalformedPart`]).
    pub fn absorb_part(&mut self, bytes: &[u8]) -> Result<()> {
        let mut r = Reader { b: bytes };
        take_grid(&mut r, &mut self.density)?;
        take_grid(&mut r, &mut self.velocity)?;
        if let Some(s) = self.surface.as_mut() {
            take_grid(&mut r, s)?;
        }
        for g in &mut self.extras {
            take_grid(&mut r, g)?;
        }
        if !r.b.is_empty() {
            return Err(malformed(format!("{} bytes beyond the grids", r.b.len())));
        }
        Ok(())
    }

    /// Once every part is absorbed: merges the level set's interior tiles as
    /// [`crate::rasterise`] does, so the grids equal those of the whole set.
    pub fn finish_parts(&mut self, s: &VolumeSettings) {
        if let Some(g) = self.surface.as_mut() {
            collapse_interior(g, s.dimension);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ply::ScalarColumn;
    use crate::vdb::{VdbCompression, encode_vdb};
    use crate::volume::rasterise;

    /// A lumpy cloud in `dim` dimensions: a jittered lattice ball, a second ball, particles
    /// exactly on leaf faces and corners and two strays far apart.
    fn cloud(dim: usize, dx: f32) -> Vec<[f32; 3]> {
        let mut v = Vec::new();
        let n = 14i32;
        let kr = if dim == 3 { -n..=n } else { 0..=0 };
        for i in -n..=n {
            for j in -n..=n {
                for k in kr.clone() {
                    let jit = |a: i32| ((a * 7919 + i * 31 + j * 17 + k * 13) % 97) as f32 / 97.0;
                    let q = [i as f32 + 0.3 * jit(1), j as f32 + 0.3 * jit(2), k as f32];
                    if q[0] * q[0] + q[1] * q[1] + q[2] * q[2] <= (n * n) as f32 {
                        let z = if dim == 3 { q[2] * 0.5 * dx } else { 0.0 };
                        v.push([q[0] * 0.5 * dx + 0.013, q[1] * 0.5 * dx - 0.021, z]);
                    }
                }
            }
        }
        // On leaf boundaries: index coordinates that are multiples of 8, and just below.
        for c in [-16.0f32, -8.0, 0.0, 8.0, 16.0] {
            for e in [0.0f32, -1e-3] {
                let z = if dim == 3 { (c + e) * dx } else { 0.0 };
                v.push([(c + e) * dx, 8.0 * dx, z]);
                v.push([24.0 * dx, (c + e) * dx, z]);
            }
        }
        v.push([3.0, -2.0, if dim == 3 { 1.0 } else { 0.0 }]);
        v.push([-0.7, 0.9, 0.0]);
        v
    }

    /// A scattered owner: neighbouring leaves mostly belong to different parts.
    fn owner(o: [i32; 3]) -> usize {
        let l = o.map(|c| c.div_euclid(8));
        (l[0] * 7 + l[1] * 3 + l[2]).rem_euclid(3) as usize
    }

    /// Each of 3 parts holds a contiguous third of the particles (as ranks do), takes copies of
    /// the others' particles [`ghost_targets`] sends it (all of them with `ghosts`, none
    /// without) and rasterises its leaves; part 0 joins them.
    fn in_parts(
        pos: &[[f32; 3]],
        mass: &[f32],
        vel: &[[f32; 3]],
        jp: &[f32],
        s: &VolumeSettings,
        ghosts: bool,
    ) -> Volumes {
        let parts = 3;
        let cut = |r: usize| r * pos.len() / parts;
        // sent[r][s]: indices (in the whole set) of part s's particles part r gets.
        let mut sent = vec![vec![Vec::new(); parts]; parts];
        for src in 0..parts {
            let range = cut(src)..cut(src + 1);
            let mut send = |i: usize, to: usize| sent[to][src].push(range.start + i);
            ghost_targets(&pos[range.clone()], s, &owner, src, &mut send);
        }
        let mut built: Vec<Volumes> = Vec::new();
        for (r, from) in sent.iter().enumerate() {
            let mut idx = Vec::new();
            for (src, got) in from.iter().enumerate() {
                if src == r {
                    idx.extend(cut(r)..cut(r + 1));
                } else if ghosts {
                    idx.extend(got);
                }
            }
            let pick = |f: &dyn Fn(usize) -> [f32; 3]| idx.iter().map(|&i| f(i)).collect();
            let (x, v): (Vec<[f32; 3]>, Vec<[f32; 3]>) = (pick(&|i| pos[i]), pick(&|i| vel[i]));
            let m: Vec<f32> = idx.iter().map(|&i| mass[i]).collect();
            let e: Vec<f32> = idx.iter().map(|&i| jp[i]).collect();
            let extras = [ScalarColumn {
                name: "jp",
                values: &e,
            }];
            let p = ParticleVolume {
                positions: &x,
                masses: &m,
                velocities: &v,
                extras: &extras,
            };
            built.push(rasterise_part(&p, s, &|o| owner(o) == r).unwrap());
        }
        let mut whole = built.remove(0);
        for b in &built {
            whole.absorb_part(&b.encode_part()).unwrap();
        }
        whole.finish_parts(s);
        whole
    }

    fn file(v: &Volumes) -> Vec<u8> {
        encode_vdb(&v.grids(), VdbCompression::Zip).unwrap()
    }

    #[test]
    fn parts_with_their_ghosts_join_into_the_whole_volume_bit_for_bit() {
        for dim in [3, 2] {
            let dx = 0.02f32;
            let pos = cloud(dim, dx);
            let n = pos.len();
            let mass: Vec<f32> = (0..n).map(|i| 0.3 + (i % 7) as f32 * 0.1).collect();
            let vel: Vec<[f32; 3]> = (0..n)
                .map(|i| [(i % 5) as f32 - 2.0, 0.1 * (i % 3) as f32, 1.0])
                .collect();
            let jp: Vec<f32> = (0..n).map(|i| 1.0 + (i % 11) as f32 * 0.01).collect();
            let s = VolumeSettings {
                voxel_size: dx,
                origin: [-0.05, 0.01, 0.0],
                dimension: dim,
                surface_radius: Some(0.015),
                half_band_voxels: 3.0,
            };
            let extras = [ScalarColumn {
                name: "jp",
                values: &jp,
            }];
            let all = ParticleVolume {
                positions: &pos,
                masses: &mass,
                velocities: &vel,
                extras: &extras,
            };
            let whole = rasterise(&all, &s).unwrap();
            let joined = in_parts(&pos, &mass, &vel, &jp, &s, true);
            assert!(whole.density.leaves.len() > 20, "{dim}D");
            assert_eq!(whole.density.leaves, joined.density.leaves, "{dim}D");
            let (a, b) = (whole.surface.as_ref(), joined.surface.as_ref());
            assert_eq!(a.map(|g| &g.leaves), b.map(|g| &g.leaves), "{dim}D");
            assert_eq!(file(&whole), file(&joined), "{dim}D");
            // Without the ghosts, leaves next to another part's particles come out wrong.
            let alone = in_parts(&pos, &mass, &vel, &jp, &s, false);
            assert_ne!(file(&whole), file(&alone), "{dim}D");
        }
    }

    #[test]
    fn a_deep_interior_collapses_to_a_128_tile_only_once_the_parts_are_joined() {
        // A solid cube of spheres of radius 4 voxels 4 voxels apart, from voxel -8 to 132:
        // the whole 128^3 node of voxels 0..128 lies more than the band's depth inside.
        let dx = 1.0f32;
        let mut pos = Vec::new();
        for i in -2..34 {
            for j in -2..34 {
                for k in -2..34 {
                    pos.push([4.0 * i as f32, 4.0 * j as f32, 4.0 * k as f32]);
                }
            }
        }
        let n = pos.len();
        let (mass, vel, jp) = (vec![1.0f32; n], vec![[0.0f32; 3]; n], vec![0.0f32; n]);
        let s = VolumeSettings {
            voxel_size: dx,
            surface_radius: Some(4.0),
            ..VolumeSettings::default()
        };
        let extras = [ScalarColumn {
            name: "jp",
            values: &jp,
        }];
        let all = ParticleVolume {
            positions: &pos,
            masses: &mass,
            velocities: &vel,
            extras: &extras,
        };
        let whole = rasterise(&all, &s).unwrap();
        let big = |v: &Volumes| {
            let tiles = &v.surface.as_ref().unwrap().tiles;
            tiles
                .iter()
                .filter(|t| t.span == TileSpan::Voxels128)
                .count()
        };
        assert_eq!(big(&whole), 1);
        let joined = in_parts(&pos, &mass, &vel, &jp, &s, true);
        assert_eq!(big(&joined), 1);
        assert_eq!(file(&whole), file(&joined));
    }

    #[test]
    fn malformed_or_overlapping_parts_are_refused() {
        let pos = [[0.1f32, 0.2, 0.3], [0.5, 0.5, 0.5]];
        let p = ParticleVolume {
            positions: &pos,
            masses: &[1.0, 2.0],
            velocities: &[[0.0; 3]; 2],
            extras: &[],
        };
        let s = VolumeSettings {
            surface_radius: Some(0.1),
            ..VolumeSettings::default()
        };
        let mut a = rasterise_part(&p, &s, &|o| o[0] < 8).unwrap();
        let b = rasterise_part(&p, &s, &|o| o[0] >= 8).unwrap();
        let bytes = b.encode_part();
        let e = a.absorb_part(&bytes[..bytes.len() - 3]).unwrap_err();
        assert!(e.to_string().contains("malformed volume part"), "{e}");
        let mut a = rasterise_part(&p, &s, &|o| o[0] < 8).unwrap();
        let mine = a.encode_part();
        let e = a.absorb_part(&mine).unwrap_err();
        assert!(e.to_string().contains("in two parts"), "{e}");
        let mut long = bytes.clone();
        long.push(0);
        let mut a = rasterise_part(&p, &s, &|o| o[0] < 8).unwrap();
        let e = a.absorb_part(&long).unwrap_err();
        assert!(e.to_string().contains("beyond the grids"), "{e}");
        let mut huge = bytes;
        huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        let e = a.absorb_part(&huge).unwrap_err();
        assert!(e.to_string().contains("cannot fit"), "{e}");
        assert!(
            check_particles(
                &ParticleVolume {
                    masses: &[1.0],
                    ..p
                },
                &s
            )
            .is_err()
        );
    }
}
