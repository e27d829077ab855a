//! Particles to OpenVDB volumes: density, velocity, a narrow-band level set of the material and
//! mass-weighted averages of named per-particle scalars, as [`VdbGrid`]s for [`crate::write_vdb`].
//!
//! * `density` (fog volume, kg/m^3): cloud-in-cell (trilinear) splat of each particle's mass onto
//!   the 2^D voxel centres around it, divided by the voxel volume. The weights of a particle sum
//!   to one, so `sum(density) * voxel_size^3 = sum(mass)` (Hockney & Eastwood, *Computer
//!   Simulation Using Particles*, 1988, sec. 5-2).
//! * `v` (vector, m/s, `contravariant relative`): `sum(w m v) / sum(w m)` with the same weights,
//!   active exactly where `density` is.
//! * extras (class unknown): `sum(w m q) / sum(w m)` for each named column `q`.
//! * `surface` (level set, metres, negative inside): the union of spheres of radius
//!   [`VolumeSettings::surface_radius`] around the particles, as OpenVDB's
//!   `tools::ParticlesToLevelSet` builds it: each voxel within `radius + 1.5` voxels of a particle
//!   takes `min_p(|x - p| - radius)`, exact outside the material; the rest of the outer band
//!   (out to `band` voxels) is filled by propagating each voxel's nearest particle outward
//!   (Danielsson 1980) and evaluating the distance to it, which saves evaluating every sphere
//!   out to the band's edge (3-5x fewer distance evaluations for a 3-voxel band). Inside, that value is only the depth
//!   in the deepest single sphere, so the depth below the union's surface is recomputed: voxels
//!   next to the zero crossing start from the linearly interpolated crossing distance and a
//!   26-neighbour chamfer propagation (steps 1, sqrt 2, sqrt 3 voxels) carries it inward for
//!   `band` voxels (Rosenfeld & Pfaltz, *Distance functions on digital pictures*, 1968).
//!   Voxels deeper than the band are inactive `-background`; every interior voxel lies within
//!   `radius` of a particle, so all of them are evaluated and the sign needs no flood fill.
//!   Leaves that end up entirely inactive inside collapse to `-background` tiles (and 16^3
//!   nodes made only of such tiles to 128^3 tiles), so a reader sees a closed, correctly signed
//!   surface; everything not stored is outside (`+background`).
//!
//! In two dimensions (plane scenes: particles at z = 0, masses per metre of depth) everything is
//! splatted into the single layer `k = 0` with bilinear weights and the voxel *area*, so
//! `density` is still kg/m^3 and `sum(density) * voxel_size^2` is the mass per metre; the
//! surface is the union of discs in that layer. The layer's world z is `origin[2]`.
//!
//! Accumulation is per 8^3 leaf (SoA arrays per leaf) found through a hash map of leaf origins
//! with a one-entry cache, so consecutive particles in the same leaf cost no hash lookup.

use hashbrown::HashMap;

use crate::error::{IoError, Result};
use crate::ply::ScalarColumn;
use crate::vdb::{
    AnyGrid, GridClass, LEAF_VOXELS, LeafBlock, Tile, TileSpan, VdbGrid, VdbTransform, VectorType,
    leaf_offset, leaf_origin,
};

/// Name of the density grid.
pub const DENSITY_GRID: &str = "density";
/// Name of the velocity grid.
pub const VELOCITY_GRID: &str = "v";
/// Name of the level-set grid.
pub const SURFACE_GRID: &str = "surface";

/// Largest voxel index magnitude accepted (keeps every index and leaf origin inside `i32`).
const MAX_INDEX: f64 = (1 << 30) as f64;

/// Settings of [`rasterise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeSettings {
    /// Voxel edge length (metres); finite and > 0.
    pub voxel_size: f32,
    /// World position of voxel `(0, 0, 0)`'s centre (metres).
    pub origin: [f64; 3],
    /// 3, or 2 for plane scenes (z ignored, masses per metre of depth, single layer k = 0).
    pub dimension: usize,
    /// Sphere radius of the `surface` level set (metres), typically the particle spacing;
    /// `None` skips the level set.
    pub surface_radius: Option<f32>,
    /// Half width of the level set's narrow band (voxels, >= 2); the grid's background is
    /// `half_band_voxels * voxel_size`.
    pub half_band_voxels: f32,
}

impl Default for VolumeSettings {
    fn default() -> Self {
        VolumeSettings {
            voxel_size: 0.05,
            origin: [0.0; 3],
            dimension: 3,
            surface_radius: None,
            half_band_voxels: 3.0,
        }
    }
}

impl VolumeSettings {
    /// The grids' transform.
    pub fn transform(&self) -> VdbTransform {
        VdbTransform {
            voxel_size: f64::from(self.voxel_size),
            origin: self.origin,
        }
    }
}

/// Particle data to rasterise (SI units).
#[derive(Debug, Clone, Copy)]
pub struct ParticleVolume<'a> {
    /// Positions (metres).
    pub positions: &'a [[f32; 3]],
    /// Masses (kg; kg per metre of depth in 2D), finite and >= 0.
    pub masses: &'a [f32],
    /// Velocities (m/s).
    pub velocities: &'a [[f32; 3]],
    /// Named per-particle scalars, each written as its own mass-weighted grid.
    pub extras: &'a [ScalarColumn<'a>],
}

/// The grids built by [`rasterise`].
#[derive(Debug, Clone)]
pub struct Volumes {
    /// Mass density (kg/m^3), fog volume.
    pub density: VdbGrid<f32>,
    /// Mass-weighted velocity (m/s).
    pub velocity: VdbGrid<[f32; 3]>,
    /// Narrow-band signed distance to the material (metres), if requested.
    pub surface: Option<VdbGrid<f32>>,
    /// One mass-weighted grid per extra column, in input order.
    pub extras: Vec<VdbGrid<f32>>,
}

impl Volumes {
    /// All grids, for [`crate::write_vdb`]: density, v, surface (if any), then the extras.
    pub fn grids(&self) -> Vec<AnyGrid<'_>> {
        let mut g = vec![AnyGrid::Float(&self.density), AnyGrid::Vec3(&self.velocity)];
        if let Some(s) = &self.surface {
            g.push(AnyGrid::Float(s));
        }
        g.extend(self.extras.iter().map(AnyGrid::Float));
        g
    }
}

fn invalid(reason: String) -> IoError {
    IoError::InvalidParticles { reason }
}

/// Checks lengths, finiteness, ranges and names before any work is done.
pub(crate) fn validate(p: &ParticleVolume, s: &VolumeSettings) -> Result<()> {
    let n = p.positions.len();
    if p.masses.len() != n || p.velocities.len() != n {
        return Err(invalid(format!(
            "{n} positions but {} masses and {} velocities",
            p.masses.len(),
            p.velocities.len()
        )));
    }
    if !(s.voxel_size.is_finite() && s.voxel_size > 0.0) {
        return Err(invalid(format!(
            "voxel size {} m must be finite and > 0",
            s.voxel_size
        )));
    }
    if !s.origin.iter().all(|c| c.is_finite()) {
        return Err(invalid(format!("origin {:?} is not finite", s.origin)));
    }
    if s.dimension != 2 && s.dimension != 3 {
        return Err(invalid(format!("dimension {} must be 2 or 3", s.dimension)));
    }
    if let Some(r) = s.surface_radius
        && !(r.is_finite() && r > 0.0)
    {
        return Err(invalid(format!(
            "surface radius {r} m must be finite and > 0"
        )));
    }
    if !(s.half_band_voxels.is_finite() && s.half_band_voxels >= 2.0) {
        return Err(invalid(format!(
            "half band width {} voxels must be finite and >= 2",
            s.half_band_voxels
        )));
    }
    let mut names: Vec<&str> = vec![DENSITY_GRID, VELOCITY_GRID, SURFACE_GRID];
    for col in p.extras {
        if col.values.len() != n {
            return Err(invalid(format!(
                "extra '{}' has {} values but there are {n} particles",
                col.name,
                col.values.len()
            )));
        }
        if col.name.is_empty() || names.contains(&col.name) {
            return Err(invalid(format!(
                "extra name '{}' is empty or already used",
                col.name
            )));
        }
        names.push(col.name);
        if let Some(i) = col.values.iter().position(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "extra '{}' of particle {i} is not finite",
                col.name
            )));
        }
    }
    let inv = 1.0 / f64::from(s.voxel_size);
    for i in 0..n {
        let x = p.positions[i];
        let ok = (0..s.dimension).all(|a| {
            let g = (f64::from(x[a]) - s.origin[a]) * inv;
            g.is_finite() && g.abs() < MAX_INDEX
        });
        if !ok {
            return Err(invalid(format!(
                "position {x:?} of particle {i} is not finite or too far from the origin"
            )));
        }
        if !(p.masses[i].is_finite() && p.masses[i] >= 0.0) {
            return Err(invalid(format!(
                "mass {} of particle {i} must be finite and >= 0",
                p.masses[i]
            )));
        }
        if !p.velocities[i].iter().all(|c| c.is_finite()) {
            return Err(invalid(format!(
                "velocity {:?} of particle {i} is not finite",
                p.velocities[i]
            )));
        }
    }
    Ok(())
}

/// Leaf-blocked sparse storage: a hash map from leaf origin to a dense leaf index, with a
/// one-entry cache of the last lookup.
struct LeafIndex {
    map: HashMap<[i32; 3], u32>,
    origins: Vec<[i32; 3]>,
    last: ([i32; 3], u32),
}

impl LeafIndex {
    fn new() -> Self {
        LeafIndex {
            map: HashMap::new(),
            origins: Vec::new(),
            last: ([i32::MIN; 3], 0),
        }
    }

    /// Dense index of the leaf with origin `o`; `created` is set when it is new.
    #[inline]
    fn get_or_insert(&mut self, o: [i32; 3], created: &mut bool) -> usize {
        if self.last.0 == o {
            return self.last.1 as usize;
        }
        let next = self.origins.len() as u32;
        let idx = *self.map.entry(o).or_insert_with(|| {
            *created = true;
            next
        });
        if idx == next && *created {
            self.origins.push(o);
        }
        self.last = (o, idx);
        idx as usize
    }

    fn get(&self, o: [i32; 3]) -> Option<usize> {
        self.map.get(&o).map(|&i| i as usize)
    }
}

/// Rasterises particles into density, velocity, optional surface and extra grids.
///
/// Errors ([`IoError::InvalidParticles`]) for mismatched lengths, non-finite or negative
/// masses, non-finite positions, velocities or extras, bad settings or clashing extra names.
pub fn rasterise(p: &ParticleVolume, s: &VolumeSettings) -> Result<Volumes> {
    let mut v = rasterise_leaves(p, s, &|_| true)?;
    if let Some(g) = v.surface.as_mut() {
        collapse_interior(g, s.dimension);
    }
    Ok(v)
}

/// [`rasterise`] keeping only the leaves (and interior tiles) whose origin `keep` accepts, and
/// without merging interior tiles into 128^3 ones (that needs every leaf: see
/// [`collapse_interior`]).
pub(crate) fn rasterise_leaves(
    p: &ParticleVolume,
    s: &VolumeSettings,
    keep: &dyn Fn([i32; 3]) -> bool,
) -> Result<Volumes> {
    validate(p, s)?;
    let transform = s.transform();
    let (density, velocity, extras) = splat(p, s, transform, keep);
    let surface = s
        .surface_radius
        .map(|r| level_set(p.positions, s, r, transform, keep));
    Ok(Volumes {
        density,
        velocity,
        surface,
        extras,
    })
}

/// Cloud-in-cell splat of mass, momentum and mass-weighted extras, then the per-voxel division.
fn splat(
    p: &ParticleVolume,
    s: &VolumeSettings,
    transform: VdbTransform,
    keep: &dyn Fn([i32; 3]) -> bool,
) -> (VdbGrid<f32>, VdbGrid<[f32; 3]>, Vec<VdbGrid<f32>>) {
    let dim = s.dimension;
    let inv_dx = 1.0 / f64::from(s.voxel_size);
    let n_extra = p.extras.len();
    let mut index = LeafIndex::new();
    let mut mass: Vec<[f32; LEAF_VOXELS]> = Vec::new();
    let mut mom: Vec<[[f32; 3]; LEAF_VOXELS]> = Vec::new();
    let mut extra: Vec<Vec<[f32; LEAF_VOXELS]>> = vec![Vec::new(); n_extra];
    let corners = if dim == 3 { 8 } else { 4 };
    for i in 0..p.positions.len() {
        let m = p.masses[i];
        if m == 0.0 {
            continue;
        }
        let x = p.positions[i];
        let mut base = [0i32; 3];
        let mut frac = [0f32; 3];
        for a in 0..dim {
            let g = (f64::from(x[a]) - s.origin[a]) * inv_dx;
            let b = g.floor();
            base[a] = b as i32;
            frac[a] = (g - b) as f32;
        }
        let v = p.velocities[i];
        for c in 0..corners {
            // Corner c's offset from the base voxel; in 2D only (x, y) in layer k = 0.
            let off = if dim == 3 {
                [c >> 2 & 1, c >> 1 & 1, c & 1]
            } else {
                [c >> 1 & 1, c & 1, 0]
            };
            let mut w = 1.0f32;
            let mut ijk = [0i32; 3];
            for a in 0..dim {
                let o = off[a];
                ijk[a] = base[a] + o;
                w *= if o == 1 { frac[a] } else { 1.0 - frac[a] };
            }
            if w == 0.0 {
                continue;
            }
            let mut created = false;
            let li = index.get_or_insert(leaf_origin(ijk), &mut created);
            if created {
                mass.push([0.0; LEAF_VOXELS]);
                mom.push([[0.0; 3]; LEAF_VOXELS]);
                extra.iter_mut().for_each(|e| e.push([0.0; LEAF_VOXELS]));
            }
            let n = leaf_offset(ijk);
            let wm = w * m;
            mass[li][n] += wm;
            for a in 0..3 {
                mom[li][n][a] += wm * v[a];
            }
            for (k, col) in p.extras.iter().enumerate() {
                extra[k][li][n] += wm * col.values[i];
            }
        }
    }

    let cell = f64::from(s.voxel_size).powi(dim as i32);
    let inv_cell = (1.0 / cell) as f32;
    let mut density = VdbGrid::new(DENSITY_GRID, GridClass::FogVolume, transform, 0.0f32);
    let mut velocity = VdbGrid::new(VELOCITY_GRID, GridClass::Unknown, transform, [0.0f32; 3]);
    velocity.vector_type = Some(VectorType::ContravariantRelative);
    let mut extra_grids: Vec<VdbGrid<f32>> = p
        .extras
        .iter()
        .map(|c| VdbGrid::new(c.name, GridClass::Unknown, transform, 0.0f32))
        .collect();
    for (li, &o) in index.origins.iter().enumerate() {
        if !keep(o) {
            continue;
        }
        let mut d = LeafBlock::filled(0.0f32);
        let mut vl = LeafBlock::filled([0.0f32; 3]);
        let mut el: Vec<LeafBlock<f32>> = vec![LeafBlock::filled(0.0); n_extra];
        for n in 0..LEAF_VOXELS {
            let mv = mass[li][n];
            if mv <= 0.0 {
                continue;
            }
            let inv_m = 1.0 / mv;
            d.values[n] = mv * inv_cell;
            d.active.set_on(n);
            vl.values[n] = mom[li][n].map(|q| q * inv_m);
            vl.active.set_on(n);
            for k in 0..n_extra {
                el[k].values[n] = extra[k][li][n] * inv_m;
                el[k].active.set_on(n);
            }
        }
        if d.active.count_on() == 0 {
            continue;
        }
        density.leaves.insert(o, d);
        velocity.leaves.insert(o, vl);
        for (g, l) in extra_grids.iter_mut().zip(el) {
            g.leaves.insert(o, l);
        }
    }
    (density, velocity, extra_grids)
}

/// Padded leaf neighbourhood: the leaf's 8^3 voxels plus one voxel on every side (10^3).
const PAD: usize = 10;

/// Index into a padded 10^3 block of local coordinates `-1..=8`.
#[inline]
fn pad_index(x: i32, y: i32, z: i32) -> usize {
    ((x + 1) as usize * PAD + (y + 1) as usize) * PAD + (z + 1) as usize
}

/// Copies leaf `o`'s field and the one-voxel rim from its neighbours into a padded block;
/// voxels of missing leaves read `fill`.
fn gather_padded<T: Copy>(
    index: &LeafIndex,
    field: &[[T; LEAF_VOXELS]],
    o: [i32; 3],
    dim: usize,
    fill: T,
    block: &mut [T; PAD * PAD * PAD],
) {
    block.fill(fill);
    let kr: std::ops::RangeInclusive<i32> = if dim == 3 { -1..=1 } else { 0..=0 };
    for dx in -1..=1 {
        for dy in -1..=1 {
            for dz in kr.clone() {
                let no = [o[0] + 8 * dx, o[1] + 8 * dy, o[2] + 8 * dz];
                let Some(li) = index.get(no) else { continue };
                let src = &field[li];
                // Local range in this leaf's frame covered by the neighbour.
                let r = |d: i32| match d {
                    -1 => -1..=-1,
                    0 => 0..=7,
                    _ => 8..=8,
                };
                for x in r(dx) {
                    for y in r(dy) {
                        for z in r(dz) {
                            let v = src[leaf_offset([x & 7, y & 7, z & 7])];
                            block[pad_index(x, y, z)] = v;
                        }
                    }
                }
            }
        }
    }
}

/// Voxels beyond a sphere's surface out to which spheres are evaluated exactly (see
/// [`level_set`]); 1.5 covers every voxel next to the zero crossing, including diagonals.
pub(crate) const EXACT_SHELL: f32 = 1.5;
/// No particle (in the nearest-particle field of [`level_set`]).
const NONE: u32 = u32::MAX;

/// Union-of-spheres narrow-band level set with the interior depth recomputed (module docs).
fn level_set(
    positions: &[[f32; 3]],
    s: &VolumeSettings,
    radius: f32,
    transform: VdbTransform,
    keep: &dyn Fn([i32; 3]) -> bool,
) -> VdbGrid<f32> {
    let dim = s.dimension;
    let inv_dx = 1.0 / f64::from(s.voxel_size);
    let rv = (f64::from(radius) * inv_dx) as f32; // radius in voxels
    let w = s.half_band_voxels;
    // Leaves are allocated out to the band's edge, but spheres are evaluated only out to
    // EXACT_SHELL voxels beyond their surface; the rest of the outer band is filled by
    // chamfer propagation below (an upper bound within ~8% of the distance).
    let reach = rv + w;
    let shell = rv + EXACT_SHELL.min(w);
    let shell2 = shell * shell;
    let mut index = LeafIndex::new();
    let mut phi: Vec<[f32; LEAF_VOXELS]> = Vec::new();
    // The particle that gave each voxel its phi (NONE where no sphere reached).
    let mut near: Vec<[u32; LEAF_VOXELS]> = Vec::new();

    // 1. phi = min_p(|x - p| - r) in voxel units within r + EXACT_SHELL of each particle
    //    (ParticlesToLevelSet's sphere rasterisation, without its early interior shortcut).
    //    Every voxel with phi < EXACT_SHELL is reached by its nearest particle, so it is exact.
    for (pid, x) in positions.iter().enumerate() {
        let mut g = [0f32; 3];
        let mut lo = [0i32; 3];
        let mut hi = [0i32; 3];
        let mut leaf_lo = [0i32; 3];
        let mut leaf_hi = [0i32; 3];
        for a in 0..dim {
            let ga = (f64::from(x[a]) - s.origin[a]) * inv_dx;
            g[a] = ga as f32;
            lo[a] = (ga - f64::from(shell)).ceil() as i32;
            hi[a] = (ga + f64::from(shell)).floor() as i32;
            leaf_lo[a] = (ga - f64::from(reach)).ceil() as i32;
            leaf_hi[a] = (ga + f64::from(reach)).floor() as i32;
        }
        // Origin of each leaf overlapped by the band box [leaf_lo, leaf_hi].
        let lo_leaf = leaf_origin(leaf_lo);
        let hi_leaf = leaf_origin(leaf_hi);
        let mut lx = lo_leaf[0];
        while lx <= hi_leaf[0] {
            let mut ly = lo_leaf[1];
            while ly <= hi_leaf[1] {
                let mut lz = lo_leaf[2];
                while lz <= hi_leaf[2] {
                    let o = [lx, ly, lz];
                    let mut created = false;
                    let li = index.get_or_insert(o, &mut created);
                    if created {
                        phi.push([f32::INFINITY; LEAF_VOXELS]);
                        near.push([NONE; LEAF_VOXELS]);
                    }
                    let (leaf, owner) = (&mut phi[li], &mut near[li]);
                    for i in lo[0].max(lx)..=hi[0].min(lx + 7) {
                        let d0 = i as f32 - g[0];
                        for j in lo[1].max(ly)..=hi[1].min(ly + 7) {
                            let d1 = j as f32 - g[1];
                            let d01 = d0 * d0 + d1 * d1;
                            if d01 > shell2 {
                                continue;
                            }
                            // Only the z span of this row inside the shell sphere.
                            let h = (shell2 - d01).sqrt();
                            let k0 = lo[2].max(lz).max((g[2] - h).ceil() as i32);
                            let k1 = hi[2].min(lz + 7).min((g[2] + h).floor() as i32);
                            let row = leaf_offset([i, j, 0]);
                            for k in k0..=k1 {
                                let d2 = k as f32 - g[2];
                                let d = (d01 + d2 * d2).sqrt() - rv;
                                let n = row | (k & 7) as usize;
                                if d < leaf[n] {
                                    leaf[n] = d;
                                    owner[n] = pid as u32;
                                }
                            }
                        }
                    }
                    lz += 8;
                }
                ly += 8;
            }
            lx += 8;
        }
    }

    // 1b. The outer band beyond the exact shell, by vector propagation (Danielsson 1980): a
    //     voxel tries the nearest particles of its neighbours and keeps the closest sphere,
    //     so it gets the exact distance to a near-nearest particle, never below the truth.
    let steps = neighbour_steps(dim);
    let nl = index.origins.len();
    let mut block = [0f32; PAD * PAD * PAD];
    let mut owners = [NONE; PAD * PAD * PAD];
    let grid_pos = |q: u32| -> [f32; 3] {
        let x = positions[q as usize];
        let mut g = [0f32; 3];
        for a in 0..dim {
            g[a] = ((f64::from(x[a]) - s.origin[a]) * inv_dx) as f32;
        }
        g
    };
    if w > EXACT_SHELL {
        let passes = (w - EXACT_SHELL).ceil() as usize + 1;
        let (mut next, mut next_near) = (phi.clone(), near.clone());
        for _ in 0..passes {
            let mut changed = false;
            for li in 0..nl {
                let o = index.origins[li];
                gather_padded(&index, &phi, o, dim, f32::INFINITY, &mut block);
                gather_padded(&index, &near, o, dim, NONE, &mut owners);
                for n in 0..LEAF_VOXELS {
                    let (x, y, z) = ((n >> 6) as i32, (n >> 3 & 7) as i32, (n & 7) as i32);
                    if block[pad_index(x, y, z)] < EXACT_SHELL {
                        continue;
                    }
                    let v = [(o[0] + x) as f32, (o[1] + y) as f32, (o[2] + z) as f32];
                    for &(d, _) in &steps {
                        let q = owners[pad_index(x + d[0], y + d[1], z + d[2])];
                        if q == NONE || q == next_near[li][n] {
                            continue;
                        }
                        let g = grid_pos(q);
                        let r2: f32 = (0..dim).map(|a| (v[a] - g[a]).powi(2)).sum();
                        let dist = r2.sqrt() - rv;
                        if dist < next[li][n] && dist < w {
                            next[li][n] = dist;
                            next_near[li][n] = q;
                            changed = true;
                        }
                    }
                }
            }
            phi.clone_from(&next);
            near.clone_from(&next_near);
            if !changed {
                break;
            }
        }
    }

    // 2. Interior depth u (voxels): start at the interpolated zero crossing towards each
    //    outside neighbour, then chamfer propagation u(x) = min(u(x), u(n) + |x - n|).
    let mut u: Vec<[f32; LEAF_VOXELS]> = vec![[f32::INFINITY; LEAF_VOXELS]; nl];
    for li in 0..nl {
        let o = index.origins[li];
        // Unevaluated voxels are at least `band` voxels outside every sphere.
        gather_padded(&index, &phi, o, dim, w, &mut block);
        for n in 0..LEAF_VOXELS {
            let (x, y, z) = ((n >> 6) as i32, (n >> 3 & 7) as i32, (n & 7) as i32);
            let px = block[pad_index(x, y, z)];
            if px >= 0.0 {
                continue;
            }
            let mut best = f32::INFINITY;
            for &(d, len) in &steps {
                let py = block[pad_index(x + d[0], y + d[1], z + d[2])].min(w);
                if py >= 0.0 {
                    best = best.min(len * px / (px - py));
                }
            }
            u[li][n] = best;
        }
    }
    let passes = w.ceil() as usize + 1;
    let mut next = u.clone();
    for _ in 0..passes {
        let mut changed = false;
        for li in 0..nl {
            let o = index.origins[li];
            gather_padded(&index, &u, o, dim, f32::INFINITY, &mut block);
            for n in 0..LEAF_VOXELS {
                if phi[li][n] >= 0.0 {
                    continue;
                }
                let (x, y, z) = ((n >> 6) as i32, (n >> 3 & 7) as i32, (n & 7) as i32);
                let mut best = block[pad_index(x, y, z)];
                for &(d, len) in &steps {
                    best = best.min(block[pad_index(x + d[0], y + d[1], z + d[2])] + len);
                }
                if best < next[li][n] {
                    next[li][n] = best;
                    changed = true;
                }
            }
        }
        u.clone_from(&next);
        if !changed {
            break;
        }
    }

    // 3. Narrow band in metres; deep interior leaves become -background tiles.
    let dx = s.voxel_size;
    let bg = w * dx;
    let mut grid = VdbGrid::new(SURFACE_GRID, GridClass::LevelSet, transform, bg);
    for li in 0..nl {
        let o = index.origins[li];
        if !keep(o) {
            continue;
        }
        let mut leaf = LeafBlock::filled(bg);
        let mut inside_count = 0;
        for n in 0..LEAF_VOXELS {
            let p = phi[li][n];
            if p >= 0.0 {
                if p < w {
                    leaf.values[n] = p * dx;
                    leaf.active.set_on(n);
                }
            } else {
                let depth = u[li][n].max(-p);
                if depth < w {
                    leaf.values[n] = -depth * dx;
                    leaf.active.set_on(n);
                } else {
                    leaf.values[n] = -bg;
                    inside_count += 1;
                }
            }
        }
        if inside_count == LEAF_VOXELS {
            grid.tiles.push(Tile {
                span: TileSpan::Voxels8,
                origin: o,
                value: -bg,
                active: false,
            });
        } else if leaf.active.count_on() > 0 || inside_count > 0 {
            grid.leaves.insert(o, leaf);
        }
    }
    grid
}

/// Merges the 8^3 interior tiles of a level set built by [`level_set`]: 16^3 nodes made
/// entirely of them collapse into one 128^3 tile (3D only).
pub(crate) fn collapse_interior(grid: &mut VdbGrid<f32>, dim: usize) {
    if dim != 3 {
        return;
    }
    let mut interior_tiles: HashMap<[i32; 3], usize> = HashMap::new();
    for t in grid.tiles.iter().filter(|t| t.span == TileSpan::Voxels8) {
        *interior_tiles
            .entry(t.origin.map(|c| c & !127))
            .or_default() += 1;
    }
    let bg = grid.background;
    for (node, count) in interior_tiles {
        if count == 16 * 16 * 16 {
            grid.tiles
                .retain(|t| !(t.span == TileSpan::Voxels8 && t.origin.map(|c| c & !127) == node));
            grid.tiles.push(Tile {
                span: TileSpan::Voxels128,
                origin: node,
                value: -bg,
                active: false,
            });
        }
    }
}

/// The 26 (3D) or 8 (2D) neighbour offsets with their lengths (voxels).
fn neighbour_steps(dim: usize) -> Vec<([i32; 3], f32)> {
    let mut v = Vec::new();
    let kr: std::ops::RangeInclusive<i32> = if dim == 3 { -1..=1 } else { 0..=0 };
    for x in -1..=1 {
        for y in -1..=1 {
            for z in kr.clone() {
                if (x, y, z) != (0, 0, 0) {
                    v.push(([x, y, z], ((x * x + y * y + z * z) as f32).sqrt()));
                }
            }
        }
    }
    v
}

#[cfg(test)]
#[path = "volume_tests.rs"]
mod tests;
