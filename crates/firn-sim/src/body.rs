//! A body: particles of one material, stored as flat arrays with exactly the state it needs.

use crate::config::Transfer;
use crate::kept::KeptTiles;
use crate::permute::Permuter;
use crate::slots::Slots;
use crate::snapshot::{StateReader, StateWriter};
use crate::stencil::particle_block;
use crate::transfer::{
    BlockParticles, BlockParticlesMut, G2pOutcome, StepCtx, g2p_block, p2g_block, vector_gather,
};
use firn_grid::{Binning, Ownership, SparseGrid, TileOrder, Tiles, nodes_per_tile};
use firn_material::{Column, Constitutive, Snapshot};
use firn_math::{Cubic, Kernel, KernelKind, Matrix, Quadratic, Real, Vector};
use rayon::prelude::*;
use std::ops::Range;

/// Particles of one material. Mass and volume are per body (uniform sampling), so a particle
/// costs position, velocity, affine matrix, the material's own state and a stable `u32` id.
#[derive(Clone, Debug)]
pub struct Body<const D: usize, M: Constitutive<D>> {
    name: String,
    material: M,
    volume: Real,
    mass: Real,
    pub(crate) x: Vec<Vector<D>>,
    pub(crate) v: Vec<Vector<D>>,
    pub(crate) c: Vec<Matrix<D>>,
    pub(crate) s: Vec<M::State>,
    /// Stable particle ids: they move with the particles through every re-ordering.
    pub(crate) id: Vec<u32>,
    code: Vec<u8>,
    pub(crate) binning: Binning<D>,
    /// Binned order: the `k`-th binned particle is array entry `order[k]`.
    pub(crate) order: Vec<u32>,
    tiles: Vec<f32>,
    /// The tiles a distributed run's halo reads after the fold ([`crate::kept`]).
    kept: KeptTiles,
}

/// Mean run length (binned particles stored next to each other) below which a body stores its
/// particles in binned order again ([`Body::keep_local`]).
const LOCAL_RUN: usize = 16;

/// A body of any material, as the simulation holds it.
pub type AnyBody<const D: usize> = Box<dyn BodyDyn<D>>;

/// A per-particle tensor a body reports for output ([`BodyDyn::tensors`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParticleTensor {
    /// Cauchy stress `sigma` (Pa), [`Constitutive::cauchy`].
    CauchyStress,
    /// Hencky strain of the stored deformation (dimensionless), [`Constitutive::strain`].
    HenckyStrain,
}

impl<const D: usize, M: Constitutive<D>> Body<D, M> {
    /// Bytes per particle of the arrays that [`BodyDyn::heap_bytes`] counts (positions,
    /// velocities, `C`, states and ids, the move code and the binned order), for planning
    /// memory before a body exists. G2P updates them in place, whatever the transfer, so there
    /// are no double buffers. Tiles are per particle block, not per particle, and not included.
    pub fn bytes_per_particle() -> usize {
        let (v, m, s) = (
            std::mem::size_of::<Vector<D>>(),
            std::mem::size_of::<Matrix<D>>(),
            std::mem::size_of::<M::State>(),
        );
        2 * v + m + s + 4 + 1 + 4
    }

    /// A body of `material` with particles at `positions` (m) moving at `velocities` (m/s), each
    /// of rest volume `particle_volume` (m^3, or m^2 in 2D). Particles start undeformed.
    pub fn new(
        name: impl Into<String>,
        material: M,
        positions: Vec<Vector<D>>,
        velocities: Vec<Vector<D>>,
        particle_volume: Real,
    ) -> Self {
        let rest = vec![material.rest_state(); positions.len()];
        Self::with_states(name, material, positions, velocities, particle_volume, rest)
    }

    /// As [`Body::new`], but particle `i` starts in `states[i]` (e.g. a per-particle hardness).
    /// Particle `i` gets id `i`; [`crate::Simulation::new`] renumbers the bodies so that ids
    /// are unique across the simulation.
    pub fn with_states(
        name: impl Into<String>,
        material: M,
        positions: Vec<Vector<D>>,
        velocities: Vec<Vector<D>>,
        particle_volume: Real,
        states: Vec<M::State>,
    ) -> Self {
        let n = positions.len();
        assert_eq!(n, velocities.len(), "one velocity per particle");
        assert_eq!(n, states.len(), "one state per particle");
        let mass = particle_volume * material.density();
        Body {
            name: name.into(),
            material,
            volume: particle_volume,
            mass,
            x: positions,
            v: velocities,
            c: vec![Matrix::<D>::zeros(); n],
            s: states,
            id: (0..n as u32).collect(),
            code: vec![0; n],
            binning: Binning::default(),
            order: (0..n as u32).collect(),
            tiles: Vec::new(),
            kept: KeptTiles::default(),
        }
    }

    /// The material model.
    pub fn material(&self) -> &M {
        &self.material
    }

    /// Per-particle material state.
    pub fn states(&self) -> &[M::State] {
        &self.s
    }

    /// Particle arrays in stored order: positions, velocities, affine matrices, states, ids.
    #[allow(clippy::type_complexity)] // five parallel arrays, named in the doc
    pub(crate) fn arrays(
        &self,
    ) -> (
        &[Vector<D>],
        &[Vector<D>],
        &[Matrix<D>],
        &[M::State],
        &[u32],
    ) {
        (&self.x, &self.v, &self.c, &self.s, &self.id)
    }

    /// Take a new binned order of the arrays (a permutation of all of them), with its blocks
    /// (`keys` increasing, block `b` holding the next `counts[b]` particles).
    pub(crate) fn install_order(
        &mut self,
        order: Vec<u32>,
        keys: &[firn_grid::BlockKey],
        counts: &[u32],
    ) {
        let n = self.x.len();
        debug_assert_eq!(order.len(), n);
        let binned = self.binning.set_sorted(keys, counts);
        debug_assert_eq!(binned, n);
        self.order = order;
        self.fit_buffers();
    }

    /// Size the move codes to the particle count (codes say "stayed").
    fn fit_buffers(&mut self) {
        let n = self.x.len();
        self.code.clear();
        self.code.resize(n, firn_grid::stay_code(D));
    }

    /// The order [`BodyDyn::save`] writes the particles in: the binned order, or the stored
    /// order while particles appended since the last binning (an emit) have none yet.
    fn saved_order(&self) -> std::borrow::Cow<'_, [u32]> {
        let n = self.x.len();
        if self.order.len() == n {
            std::borrow::Cow::Borrowed(&self.order)
        } else {
            std::borrow::Cow::Owned((0..n as u32).collect())
        }
    }

    fn p2g_impl<K: Kernel, const GRAD: bool>(&mut self, ctx: &StepCtx<D>, blocks: Range<u32>) {
        let tile_len = ctx.transfer.channels(D).count() * nodes_per_tile(D);
        let nb = blocks.len();
        // Grown by at most 1/64 over the need: one more block must not double the tiles.
        reserve_for(&mut self.tiles, nb * tile_len);
        self.tiles.resize(nb * tile_len, 0.0);
        let first = blocks.start as usize;
        let starts = &self.binning.starts()[first..];
        let coords = &self.binning.coords()[first..];
        let (order, x, v, c, s) = (&self.order, &self.x, &self.v, &self.c, &self.s);
        let material = &self.material;
        let (mass, volume) = (self.mass, self.volume);
        self.tiles
            .par_chunks_mut(tile_len)
            .enumerate()
            .for_each(|(b, tile)| {
                let r = starts[b] as usize..starts[b + 1] as usize;
                let p = BlockParticles {
                    idx: &order[r],
                    x,
                    v,
                    c,
                    s,
                };
                p2g_block::<K, M, D, GRAD>(ctx, material, mass, volume, &coords[b], p, tile);
                let channels = tile.len() / nodes_per_tile(D);
                crate::clamp::fold_tile(tile, &coords[b], &ctx.mirrors, channels);
            });
    }

    fn g2p_impl<K: Kernel, const GRAD: bool>(
        &mut self,
        ctx: &StepCtx<D>,
        (grid, set, select): (&SparseGrid<D>, usize, Option<&[bool]>),
    ) -> G2pOutcome {
        let channels = ctx.transfer.channels(D).gathered();
        let starts = self.binning.starts();
        let coords = self.binning.coords();
        let material = &self.material;
        // Each particle is updated in its own slot; the arrays keep their stored order.
        let slots = Slots::new(
            &self.order,
            &mut self.x,
            &mut self.v,
            &mut self.c,
            &mut self.s,
        )
        .expect("the binned order is a permutation of the particles");
        let p = BlockParticlesMut {
            slots,
            code: &mut self.code,
        };
        // The vector gather reads node-major velocities (lanes.rs), the others channel-major.
        let order = if vector_gather::<D, GRAD>(ctx) {
            TileOrder::NodeMajor {
                stride: crate::lanes::NODE,
            }
        } else {
            TileOrder::ChannelMajor
        };
        let first = firn_grid::Channels::VELOCITY;
        let run = |b: usize, p: BlockParticlesMut<'_, D, M::State>| {
            if select.is_some_and(|s| !s[b]) {
                return G2pOutcome::default();
            }
            let mut tile = [0.0f32; 6 * 512];
            let tile = &mut tile[..channels.max(crate::lanes::NODE) * nodes_per_tile(D)];
            grid.fill_tile(set, b, (first, channels), order, tile);
            g2p_block::<K, M, D, GRAD>(ctx, material, &coords[b], p, tile)
        };
        split_blocks(0, coords.len(), starts, p, &run)
    }
}

/// Run `f` on every particle block in parallel by recursive halving, merging outcomes in block
/// order (deterministic whatever the schedule).
fn split_blocks<const D: usize, S: Send, F>(
    lo: usize,
    hi: usize,
    starts: &[u32],
    p: BlockParticlesMut<'_, D, S>,
    f: &F,
) -> G2pOutcome
where
    F: Fn(usize, BlockParticlesMut<'_, D, S>) -> G2pOutcome + Sync,
{
    if hi <= lo {
        return G2pOutcome::default();
    }
    if hi - lo == 1 {
        return f(lo, p);
    }
    let mid = (lo + hi) / 2;
    let cut = (starts[mid] - starts[lo]) as usize;
    let (a, b) = p.split_at(cut);
    let (ra, rb) = rayon::join(
        || split_blocks(lo, mid, starts, a, f),
        || split_blocks(mid, hi, starts, b, f),
    );
    let base = (starts[mid] - starts[lo]) as usize;
    let rb = G2pOutcome {
        fault: rb.fault.map(|(i, e)| (i + base, e)),
        ..rb
    };
    ra.merge(rb)
}

/// What the simulation needs from a body, whatever its material (one virtual call per phase).
pub trait BodyDyn<const D: usize>: Send + Sync {
    /// Body name (from the scene).
    fn name(&self) -> &str;
    /// Material model name.
    fn model_name(&self) -> &'static str;
    /// Number of particles.
    fn len(&self) -> usize;
    /// Whether the body has no particles.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Mass of one particle (kg).
    fn particle_mass(&self) -> Real;
    /// Rest volume of one particle (m^3, m^2 in 2D).
    fn particle_volume(&self) -> Real;
    /// Dilational wave speed of the material (m/s).
    fn wave_speed(&self) -> Real;
    /// Positions (m), in stored order: the arrays keep their order from step to step (G2P
    /// updates each particle in place), and [`BodyDyn::apply_order`] (which
    /// [`crate::Simulation::sort_particles`] runs) puts them in binned order.
    fn positions(&self) -> &[Vector<D>];
    /// Velocities (m/s), in stored order.
    fn velocities(&self) -> &[Vector<D>];
    /// Mutable velocities (m/s), e.g. to set an initial spin.
    fn velocities_mut(&mut self) -> &mut [Vector<D>];
    /// Affine velocity matrices `C` (1/s).
    fn affine(&self) -> &[Matrix<D>];
    /// Stable particle ids, in the same order as [`BodyDyn::positions`]: an id stays with its
    /// particle from step to step, unique across the simulation.
    fn ids(&self) -> &[u32];
    /// Give the particles ids `first, first + 1, ...` in their stored order.
    fn number_from(&mut self, first: u32);
    /// Give the particles these ids, in their stored order (one per particle).
    fn set_ids(&mut self, ids: Vec<u32>);
    /// Volume ratio `J` of particle `i`.
    fn volume_ratio(&self, i: usize) -> Real;
    /// Cauchy stress of particle `i` (Pa).
    fn cauchy(&self, i: usize) -> Matrix<D>;
    /// Hencky strain of particle `i` (see [`Constitutive::strain`] for which deformation).
    fn strain(&self, i: usize) -> Matrix<D>;
    /// Append `kind` of every particle, in stored order (in parallel on the current pool).
    fn tensors(&self, kind: ParticleTensor, out: &mut Vec<Matrix<D>>);
    /// Stored elastic energy of the body, `sum_p V0 psi(s_p)` (J, J/m in 2D) with `V0` the
    /// particle's reference volume ([`BodyDyn::particle_volume`]) and `psi` the model's
    /// [`Constitutive::energy_density`]: the densities are evaluated in parallel on the
    /// current pool, summed in `f64` in binned order (deterministic, and the same whatever
    /// order the arrays are stored in).
    fn elastic_energy(&self) -> f64;
    /// Fastest particle speed (m/s).
    fn max_speed(&self) -> Real;
    /// Bytes of particle storage (for memory reports).
    fn heap_bytes(&self) -> usize;
    /// Binned order: the `k`-th binned particle is stored entry `order[k]` (a permutation).
    fn binned_order(&self) -> &[u32];
    /// Sort particles by block from scratch (first step, or after an external change).
    fn full_bin(&mut self, ctx_origin: &Vector<D>, inv_dx: Real, kernel: KernelKind);
    /// Block coordinates of the particle blocks.
    fn particle_blocks(&self) -> &[[i32; D]];
    /// Scatter particle blocks `blocks` (a range of [`BodyDyn::particle_blocks`]) into this
    /// body's tiles, one tile per block.
    #[doc(hidden)]
    fn p2g(&mut self, ctx: &crate::transfer::StepCtx<D>, kernel: KernelKind, blocks: Range<u32>);
    /// This body's tiles after the last P2G, those of the blocks it was given.
    fn tiles(&self) -> &[f32];
    /// Before a P2G whose tiles a halo reads after the fold: keep, from each wave, the tiles
    /// of the particle blocks next to blocks that `own` leaves to other ranks
    /// ([`crate::kept`]); `tile_len` floats each.
    #[doc(hidden)]
    fn begin_keeping(&mut self, own: &Ownership, tile_len: usize);
    /// After the P2G of particle blocks `blocks`: copy the tiles [`BodyDyn::begin_keeping`]
    /// asked for.
    #[doc(hidden)]
    fn keep_tiles(&mut self, blocks: Range<u32>);
    /// The tiles kept since the last [`BodyDyn::begin_keeping`], by particle block.
    #[doc(hidden)]
    fn kept_tiles(&self) -> Tiles<'_>;
    /// Gather from the grid and update particles; the body is tile set `set` of the grid.
    /// `select` (one flag per particle block) limits it to the flagged blocks; the fault
    /// index of the outcome counts every block either way.
    #[doc(hidden)]
    fn g2p(
        &mut self,
        ctx: &crate::transfer::StepCtx<D>,
        kernel: KernelKind,
        grid: &SparseGrid<D>,
        set: usize,
        select: Option<&[bool]>,
    ) -> crate::transfer::G2pOutcome;
    /// Re-bin after G2P using the move codes it wrote.
    fn rebin(&mut self, origin: &Vector<D>, inv_dx: Real, kernel: KernelKind);
    /// Append undeformed particles (an emitter) with the given ids; the caller re-bins before
    /// the next P2G.
    fn emit(&mut self, positions: &[Vector<D>], velocity: &Vector<D>, ids: &[u32]);
    /// Scalars the body's model exports beyond `J` (see [`firn_material::Snapshot`]).
    fn columns(&self) -> &'static [Column];
    /// Append one value per particle of column `col`: the model's value, or `col.neutral`
    /// when the model lacks that state.
    fn column(&self, col: &Column, out: &mut Vec<f32>);
    /// Append the particles (positions, velocities, affine matrices, material state words,
    /// ids) in binned order, whatever order they are stored in.
    fn save(&self, w: &mut StateWriter);
    /// Replace the particles with ones [`BodyDyn::save`] wrote for a body of the same name and
    /// model; the caller re-bins before the next step.
    fn restore(&mut self, r: &mut StateReader<'_>) -> Result<(), String>;
    /// Keys of the particle blocks, in Morton order.
    fn block_keys(&self) -> &[firn_grid::BlockKey];
    /// Binned positions of the particle blocks: block `b` holds `starts[b] .. starts[b + 1]`.
    fn block_starts(&self) -> &[u32];
    /// Bytes of one packed particle record (see [`crate::migrate`]).
    fn record_bytes(&self) -> usize;
    /// Append the records of the particles at binned positions `lo .. hi`.
    fn pack(&self, lo: usize, hi: usize, out: &mut Vec<u8>);
    /// Replace the particles with `parts`, in order (block keys must not decrease): runs of
    /// this body's binned particles and received records. The body is binned afterwards and
    /// its arrays are in binned order.
    fn assemble(&mut self, parts: &[crate::migrate::Part<'_>]) -> Result<(), String>;
    /// Store the particles in binned order (the order then reads straight through), so that
    /// [`BodyDyn::positions`] and the other arrays list them in binned order.
    fn apply_order(&mut self);
    /// The concrete [`Body`], for callers that know its material and need its states (e.g.
    /// the damage of a fracture body): `as_any().downcast_ref::<Body<D, M>>()`.
    fn as_any(&self) -> &dyn std::any::Any;
}

/// Flatten fixed-size float arrays (vectors, matrices), taken in `order`, into one `f32` run.
fn flat<const R: usize, const C: usize>(
    v: &[nalgebra::SMatrix<f32, R, C>],
    order: &[u32],
) -> Vec<f32> {
    order
        .iter()
        .flat_map(|&i| v[i as usize].as_slice().iter().copied())
        .collect()
}

pub(crate) fn block_of<const D: usize>(
    x: &Vector<D>,
    origin: &Vector<D>,
    inv_dx: Real,
    k: KernelKind,
) -> [i32; D] {
    let xg = (x - origin) * inv_dx;
    match k {
        KernelKind::Quadratic => particle_block::<Quadratic, D>(&xg),
        KernelKind::Cubic => particle_block::<Cubic, D>(&xg),
    }
}

impl<const D: usize, M: Snapshot<D>> Body<D, M> {
    /// Store the particles in binned order again once the order has drifted far from the
    /// stored one: P2G and G2P read through the order, and a block whose particles lie in
    /// many separate runs of the arrays costs a cache miss per run. More than one run start
    /// per [`LOCAL_RUN`] particles triggers [`Body::store_binned`].
    fn keep_local(&mut self) {
        let breaks = self
            .order
            .par_windows(2)
            .filter(|w| w[1] != w[0].wrapping_add(1))
            .count();
        if breaks * LOCAL_RUN > self.order.len() {
            self.store_binned();
        }
    }

    /// Permute the arrays into binned order ([`Permuter`]); the order becomes the identity.
    fn store_binned(&mut self) {
        if self.order.iter().enumerate().all(|(k, &i)| k == i as usize) {
            return;
        }
        let mut p = Permuter::new(&self.order);
        p.reals(&mut self.x);
        p.reals(&mut self.v);
        p.reals(&mut self.c);
        p.states::<M, D>(&mut self.s);
        p.ids(&mut self.id);
        drop(p);
        let n = self.x.len() as u32;
        self.order.clear();
        self.order.extend(0..n);
    }
}

impl<const D: usize, M: Snapshot<D>> BodyDyn<D> for Body<D, M> {
    fn name(&self) -> &str {
        &self.name
    }
    fn model_name(&self) -> &'static str {
        M::NAME
    }
    fn len(&self) -> usize {
        self.x.len()
    }
    fn particle_mass(&self) -> Real {
        self.mass
    }
    fn particle_volume(&self) -> Real {
        self.volume
    }
    fn wave_speed(&self) -> Real {
        self.material.wave_speed()
    }
    fn positions(&self) -> &[Vector<D>] {
        &self.x
    }
    fn velocities(&self) -> &[Vector<D>] {
        &self.v
    }
    fn velocities_mut(&mut self) -> &mut [Vector<D>] {
        &mut self.v
    }
    fn affine(&self) -> &[Matrix<D>] {
        &self.c
    }
    fn ids(&self) -> &[u32] {
        &self.id
    }
    fn number_from(&mut self, first: u32) {
        for (k, id) in self.id.iter_mut().enumerate() {
            *id = first + k as u32;
        }
    }
    fn set_ids(&mut self, ids: Vec<u32>) {
        assert_eq!(ids.len(), self.x.len(), "one id per particle");
        self.id = ids;
    }
    fn volume_ratio(&self, i: usize) -> Real {
        self.material.volume_ratio(&self.s[i])
    }
    fn cauchy(&self, i: usize) -> Matrix<D> {
        self.material.cauchy(&self.s[i])
    }
    fn strain(&self, i: usize) -> Matrix<D> {
        self.material.strain(&self.s[i])
    }
    fn tensors(&self, kind: ParticleTensor, out: &mut Vec<Matrix<D>>) {
        let m = &self.material;
        let of = |s: &M::State| match kind {
            ParticleTensor::CauchyStress => m.cauchy(s),
            ParticleTensor::HenckyStrain => m.strain(s),
        };
        out.par_extend(self.s.par_iter().map(of));
    }
    fn elastic_energy(&self) -> f64 {
        let m = &self.material;
        let s = &self.s;
        let mut psi = Vec::with_capacity(s.len());
        psi.par_extend(
            self.order
                .par_iter()
                .map(|&i| m.energy_density(&s[i as usize])),
        );
        f64::from(self.volume) * psi.iter().map(|&e| f64::from(e)).sum::<f64>()
    }
    fn max_speed(&self) -> Real {
        self.v
            .par_iter()
            .map(|v| v.norm())
            .reduce(|| 0.0, Real::max)
    }
    fn heap_bytes(&self) -> usize {
        self.x.capacity() * std::mem::size_of::<Vector<D>>()
            + self.v.capacity() * std::mem::size_of::<Vector<D>>()
            + self.c.capacity() * std::mem::size_of::<Matrix<D>>()
            + self.s.capacity() * std::mem::size_of::<M::State>()
            + self.code.capacity()
            + self.tiles.capacity() * 4
            + self.kept.heap_bytes()
            + self.order.capacity() * 4
            + self.id.capacity() * 4
    }
    fn binned_order(&self) -> &[u32] {
        &self.order
    }
    fn full_bin(&mut self, origin: &Vector<D>, inv_dx: Real, kernel: KernelKind) {
        // Stable over the current binned order, then the particles appended since (emitted):
        // the arrays need not be in binned order (after a migration they are not).
        let n = self.x.len();
        let mut seq = std::mem::take(&mut self.order);
        seq.truncate(n);
        let m = seq.len() as u32;
        seq.extend(m..n as u32);
        let blocks: Vec<[i32; D]> = seq
            .par_iter()
            .map(|&i| block_of(&self.x[i as usize], origin, inv_dx, kernel))
            .collect();
        let sorted = self.binning.full_sort(&blocks);
        self.order = sorted.iter().map(|&k| seq[k as usize]).collect();
        // Freed before the arrays are stored in binned order: their 16 bytes per particle
        // (12 in 2D) make room for the permuter's 12 bytes of scratch.
        drop((blocks, seq));
        self.code.resize(n, firn_grid::stay_code(D));
        self.keep_local();
    }
    fn particle_blocks(&self) -> &[[i32; D]] {
        self.binning.coords()
    }
    fn p2g(&mut self, ctx: &StepCtx<D>, kernel: KernelKind, blocks: Range<u32>) {
        let grad = !matches!(ctx.transfer, Transfer::Mls);
        match (kernel, grad) {
            (KernelKind::Quadratic, false) => self.p2g_impl::<Quadratic, false>(ctx, blocks),
            (KernelKind::Quadratic, true) => self.p2g_impl::<Quadratic, true>(ctx, blocks),
            (KernelKind::Cubic, false) => self.p2g_impl::<Cubic, false>(ctx, blocks),
            (KernelKind::Cubic, true) => self.p2g_impl::<Cubic, true>(ctx, blocks),
        }
    }
    fn tiles(&self) -> &[f32] {
        &self.tiles
    }
    fn begin_keeping(&mut self, own: &Ownership, tile_len: usize) {
        let coords = self.binning.coords();
        let keep = coords.iter().map(|c| crate::kept::next_to_others(own, c));
        self.kept.begin(keep, tile_len);
    }
    fn keep_tiles(&mut self, blocks: Range<u32>) {
        self.kept.keep(blocks, &self.tiles);
    }
    fn kept_tiles(&self) -> Tiles<'_> {
        self.kept.view()
    }
    fn g2p(
        &mut self,
        ctx: &StepCtx<D>,
        kernel: KernelKind,
        grid: &SparseGrid<D>,
        set: usize,
        select: Option<&[bool]>,
    ) -> G2pOutcome {
        let grad = !matches!(ctx.transfer, Transfer::Mls);
        let at = (grid, set, select);
        match (kernel, grad) {
            (KernelKind::Quadratic, false) => self.g2p_impl::<Quadratic, false>(ctx, at),
            (KernelKind::Quadratic, true) => self.g2p_impl::<Quadratic, true>(ctx, at),
            (KernelKind::Cubic, false) => self.g2p_impl::<Cubic, false>(ctx, at),
            (KernelKind::Cubic, true) => self.g2p_impl::<Cubic, true>(ctx, at),
        }
    }
    fn emit(&mut self, positions: &[Vector<D>], velocity: &Vector<D>, ids: &[u32]) {
        let rest = self.material.rest_state();
        let n = positions.len();
        self.id.extend_from_slice(ids);
        self.x.extend_from_slice(positions);
        self.v.extend(std::iter::repeat_n(*velocity, n));
        self.c.extend(std::iter::repeat_n(Matrix::<D>::zeros(), n));
        self.s.extend(std::iter::repeat_n(rest, n));
        self.fit_buffers();
    }
    fn rebin(&mut self, origin: &Vector<D>, inv_dx: Real, kernel: KernelKind) {
        // The arrays stay where they are: the binning sorts binned positions, and the new
        // binned particle k is the old binned particle perm[k], in slot order[perm[k]].
        let (x, order) = (&self.x, &self.order);
        let far = |k: usize| block_of(&x[order[k] as usize], origin, inv_dx, kernel);
        if let Some(perm) = self.binning.rebin(&self.code, far) {
            perm.par_iter_mut().for_each(|p| *p = order[*p as usize]);
            std::mem::swap(perm, &mut self.order);
            self.keep_local();
        }
    }
    fn columns(&self) -> &'static [Column] {
        M::COLUMNS
    }
    fn column(&self, col: &Column, out: &mut Vec<f32>) {
        let Some(k) = M::COLUMNS.iter().position(|c| c.name == col.name) else {
            out.extend(std::iter::repeat_n(col.neutral, self.s.len()));
            return;
        };
        let mut vals = vec![0.0; M::COLUMNS.len()];
        out.extend(self.s.iter().map(|s| {
            self.material.column_values(s, &mut vals);
            vals[k]
        }));
    }
    fn save(&self, w: &mut StateWriter) {
        w.str(&self.name);
        w.str(M::NAME);
        w.u64(self.x.len() as u64);
        w.u32(M::WORDS as u32);
        // In binned order, whatever the storage order: restoring re-bins by a stable sort of
        // the saved order, which gives back this binned order exactly.
        let order = self.saved_order();
        w.f32s(&flat(&self.x, &order));
        w.f32s(&flat(&self.v, &order));
        w.f32s(&flat(&self.c, &order));
        let mut words = Vec::with_capacity(self.s.len() * M::WORDS);
        for &i in order.iter() {
            M::pack(&self.s[i as usize], &mut words);
        }
        w.f32s(&words);
        let ids: Vec<u32> = order.iter().map(|&i| self.id[i as usize]).collect();
        w.u32s(&ids);
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
    fn block_keys(&self) -> &[firn_grid::BlockKey] {
        self.binning.keys()
    }
    fn block_starts(&self) -> &[u32] {
        self.binning.starts()
    }
    fn record_bytes(&self) -> usize {
        crate::migrate::record_bytes::<D, M>()
    }
    fn pack(&self, lo: usize, hi: usize, out: &mut Vec<u8>) {
        self.pack_binned(lo, hi, out);
    }
    fn assemble(&mut self, parts: &[crate::migrate::Part<'_>]) -> Result<(), String> {
        self.assemble_parts(parts)
    }
    fn apply_order(&mut self) {
        self.store_binned();
    }
    fn restore(&mut self, r: &mut StateReader<'_>) -> Result<(), String> {
        let name = r.str("body name")?;
        let model = r.str("model name")?;
        if name != self.name || model != M::NAME {
            return Err(format!(
                "holds body `{name}` ({model}) where the scene has `{}` ({})",
                self.name,
                M::NAME
            ));
        }
        let n = r.u64("particle count")? as usize;
        let words = r.u32("state words")? as usize;
        if words != M::WORDS {
            return Err(format!(
                "body `{name}` stores {words} state words per particle; {} expects {}",
                M::NAME,
                M::WORDS
            ));
        }
        let what = |s: &str| format!("body `{name}` {s}");
        let x = r.f32s(n * D, &what("positions"))?;
        let v = r.f32s(n * D, &what("velocities"))?;
        let c = r.f32s(n * D * D, &what("affine matrices"))?;
        let s = r.f32s(n * words, &what("material state"))?;
        let id = r.u32s(n, &what("particle ids"))?;
        self.x = x
            .chunks_exact(D)
            .map(Vector::<D>::from_column_slice)
            .collect();
        self.v = v
            .chunks_exact(D)
            .map(Vector::<D>::from_column_slice)
            .collect();
        self.c = c
            .chunks_exact(D * D)
            .map(Matrix::<D>::from_column_slice)
            .collect();
        self.s = s
            .chunks_exact(words.max(1))
            .take(n)
            .map(M::unpack)
            .collect();
        self.id = id;
        self.fit_buffers();
        self.order.clear();
        self.order.extend(0..n as u32);
        Ok(())
    }
}

/// Make room in `v` for `n` elements with at most 1/64 to spare, instead of the doubling of
/// `Vec`'s own growth: a body of a distributed run gains a few migrated particles in most
/// steps, and doubling would leave its arrays up to twice the memory the particles need.
pub(crate) fn reserve_for<T>(v: &mut Vec<T>, n: usize) {
    if n > v.capacity() {
        v.reserve_exact(n + n / 64 - v.len());
    }
}
