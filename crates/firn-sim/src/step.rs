//! One step as a pipeline of named passes: emit, P2G, grid update, G2P, report, migrate. A
//! [`Halo`] adds the communication of a distributed run between the passes; the one-process
//! run uses [`Serial`], whose hooks do nothing, so both runs execute the same code.

use crate::body::{AnyBody, block_of};
use crate::config::Transfer;
use crate::error::SimError;
use crate::grid_update::{GridCtx, update_grid};
use crate::halo::{Candidate, Halo, Serial};
use crate::migrate::{Part, PartSrc};
use crate::overlap::{self, overlapped};
use crate::simulation::{Simulation, StepStats};
use crate::transfer::{Fault, G2pOutcome};
use crate::waves::WAVE_BLOCKS_PER_THREAD;
use firn_grid::{BlockKey, Ownership, Tiles, nodes_per_tile};
use firn_math::{Real, Vector};
use std::sync::Arc;

/// What this rank's G2P found: maxima, each body's fastest particle speed and the first
/// faulty particle (body, binned index, fault, position).
struct LocalOutcome {
    max_speed: Real,
    max_wave: Real,
    body_speed: Vec<Real>,
    fault: Option<(usize, usize, Fault, Vec<Real>)>,
}

impl<const D: usize> Simulation<D> {
    /// Bin the particles (on first use) and build the grid's active set as the next step will
    /// see it; returns the number of active blocks.
    pub fn bin(&mut self) -> usize {
        let ctx = self.step_ctx(0.0);
        let kernel = self.config.kernel;
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            if !self.binned {
                for b in &mut self.bodies {
                    b.full_bin(&ctx.origin, ctx.inv_dx, kernel);
                }
                self.binned = true;
            }
            let blocks: Vec<&[[i32; D]]> =
                self.bodies.iter().map(|b| b.particle_blocks()).collect();
            self.grid.rebuild(&blocks);
        });
        self.grid.num_blocks()
    }

    /// Store every body's particles in binned order, so that the arrays (and so output files
    /// and saved states) list them in the order a distributed run reproduces rank by rank.
    /// Changes no value: the next step reads the same particles in the same order.
    pub fn sort_particles(&mut self) {
        self.bin();
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            for b in &mut self.bodies {
                b.apply_order();
            }
        });
    }

    /// Keep only the particles whose particle block `own` owns (a rank of a distributed run
    /// after building or restoring the whole scene); the grid owns the same blocks from the
    /// next step on.
    pub fn retain_owned(&mut self, own: Ownership) -> Result<(), SimError> {
        self.sort_particles();
        self.grid.set_ownership(own);
        for b in &mut self.bodies {
            let parts: Vec<Part<'_>> = b
                .block_keys()
                .iter()
                .zip(b.block_starts().windows(2))
                .filter(|(k, _)| own.owns(**k))
                .map(|(&key, w)| Part {
                    key,
                    count: w[1] - w[0],
                    src: PartSrc::Local(w[0]),
                })
                .collect();
            b.assemble(&parts)
                .map_err(|reason| SimError::Restore { reason })?;
        }
        Ok(())
    }

    /// Phase 1 of a step: bin if needed, rebuild the active set, scatter every body into
    /// tiles and sum them into the grid (mass and momentum), in waves of particle blocks so
    /// that only one wave's tiles exist at a time ([`crate::waves`]).
    pub fn phase_p2g(&mut self, dt: f64) {
        self.p2g_in_waves(dt, Some(self.per_wave()), None);
    }

    /// Particle blocks per P2G wave on this simulation's pool.
    fn per_wave(&self) -> usize {
        WAVE_BLOCKS_PER_THREAD * self.pool.current_num_threads()
    }

    /// P2G in waves of about `per_wave` particle blocks (`None`: one wave of everything); all
    /// give the same grid, bit for bit. With `keep`, each body keeps the tiles of its particle
    /// blocks next to blocks that `keep` leaves to other ranks, for the halo
    /// ([`BodyDyn::kept_tiles`]).
    pub(crate) fn p2g_in_waves(
        &mut self,
        dt: f64,
        per_wave: Option<usize>,
        keep: Option<Ownership>,
    ) {
        self.bin();
        let ctx = self.step_ctx(dt);
        let kernel = self.config.kernel;
        let channels = ctx.transfer.channels(D).count();
        if let Some(own) = &keep {
            for b in &mut self.bodies {
                b.begin_keeping(own, channels * nodes_per_tile(D));
            }
        }
        let mut kept = std::mem::take(&mut self.wave_plan);
        let keys: Vec<&[BlockKey]> = self.bodies.iter().map(|b| b.block_keys()).collect();
        let plan = kept.plan(&keys, per_wave);
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            self.grid.begin_fold();
            for wave in plan {
                for (b, r) in self.bodies.iter_mut().zip(wave) {
                    b.p2g(&ctx, kernel, r.clone());
                }
                let tiles: Vec<&[f32]> = self.bodies.iter().map(|b| b.tiles()).collect();
                self.grid.fold_wave(&tiles, channels, wave);
                if keep.is_some() {
                    for (b, r) in self.bodies.iter_mut().zip(wave) {
                        b.keep_tiles(r.clone());
                    }
                }
            }
        });
        self.wave_plan = kept;
    }

    /// Phase 2: momentum to velocity, gravity, walls and colliders on the owned blocks, then
    /// the mirror nodes of clamped planes among them.
    pub fn phase_grid_update(&mut self, dt: f64) {
        self.update_blocks(dt, None);
        self.mirror_clamped(true);
    }

    /// The nodes behind clamped planes take the mirror image of those in front
    /// ([`crate::clamp`]): with `owned_only`, where both are owned (the owned blocks are final
    /// after the grid update); otherwise wherever both are held (the ghosts are final once they
    /// have their owners' velocities).
    fn mirror_clamped(&mut self, owned_only: bool) {
        let mirrors = self.mirrors();
        if mirrors.as_slice().is_empty() {
            return;
        }
        let keep_old = matches!(self.config.transfer, Transfer::Flip { .. });
        let grid = &mut self.grid;
        let owned = grid.owned().to_vec();
        self.pool.install(|| {
            crate::clamp::mirror_clamped(grid, &mirrors, keep_old, |s| !owned_only || owned[s])
        });
    }

    /// The grid update of the owned blocks `select` flags (one flag per slot; `None`: all).
    fn update_blocks(&mut self, dt: f64, select: Option<&[bool]>) {
        let gctx = GridCtx {
            origin: Vector::<D>::from(self.config.domain_min),
            dx: self.config.dx,
            dt: dt as Real,
            time: self.time as Real,
            gravity: Vector::<D>::from(self.config.gravity),
            cells: self.config.cells(),
            walls: self.config.walls,
            colliders: &self.config.colliders,
            keep_old: matches!(self.config.transfer, Transfer::Flip { .. }),
        };
        let grid = &mut self.grid;
        self.pool.install(|| update_grid(grid, &gctx, select));
    }

    /// Phase 3: gather velocities, update particle state, advect, check every particle, re-bin.
    /// Time advances by `dt` when it succeeds.
    pub fn phase_g2p(&mut self, dt: f64) -> Result<StepStats, SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let outcomes = self.g2p_pass(dt, None);
        self.finish_step(dt, outcomes, &mut Serial)
    }

    /// G2P of the particle blocks `select` flags (one list of flags per body; `None`: all),
    /// without re-binning; one outcome per body.
    fn g2p_pass(&mut self, dt: f64, select: Option<&[Vec<bool>]>) -> Vec<G2pOutcome> {
        let ctx = self.step_ctx(dt);
        let kernel = self.config.kernel;
        let (bodies, grid) = (&mut self.bodies, &self.grid);
        self.pool.install(|| {
            bodies
                .iter_mut()
                .enumerate()
                .map(|(set, b)| {
                    let sel = select.map(|s| s[set].as_slice());
                    b.g2p(&ctx, kernel, grid, set, sel)
                })
                .collect()
        })
    }

    /// What this rank's G2P found (`outcomes`, one per body), and the re-binning of every body
    /// (also when one faulted, so the state stays consistent and inspectable).
    fn g2p_local(&mut self, dt: f64, outcomes: Vec<G2pOutcome>) -> LocalOutcome {
        let ctx = self.step_ctx(dt);
        let kernel = self.config.kernel;
        let pool = Arc::clone(&self.pool);
        pool.install(|| {
            let mut out = LocalOutcome {
                max_speed: 0.0,
                max_wave: 0.0,
                body_speed: Vec::with_capacity(self.bodies.len()),
                fault: None,
            };
            for (set, (b, o)) in self.bodies.iter_mut().zip(outcomes).enumerate() {
                if let (None, Some((i, fault))) = (&out.fault, o.fault) {
                    // Its position before re-binning changes what binned index i means.
                    let x = b.positions()[b.binned_order()[i] as usize];
                    out.fault = Some((set, i, fault, x.iter().copied().collect()));
                }
                out.max_speed = out.max_speed.max(o.max_speed);
                out.max_wave = out.max_wave.max(o.max_wave);
                out.body_speed.push(o.max_speed);
                b.rebin(&ctx.origin, ctx.inv_dx, kernel);
            }
            out
        })
    }

    /// After G2P (`outcomes`, one per body): re-binning, the agreement of all ranks on the
    /// maxima and faults (one max reduction of the maxima, the fault flag and each body's
    /// fastest speed), the report and, when the step succeeded, migration.
    fn finish_step(
        &mut self,
        dt: f64,
        outcomes: Vec<G2pOutcome>,
        halo: &mut dyn Halo<D>,
    ) -> Result<StepStats, SimError> {
        let local = self.g2p_local(dt, outcomes);
        let mut m = vec![
            f64::from(local.max_speed),
            f64::from(local.max_wave),
            f64::from(u8::from(local.fault.is_some())),
        ];
        m.extend(local.body_speed.iter().map(|&s| f64::from(s)));
        halo.max_all(&mut m);
        let outcome = if m[2] > 0.0 {
            let cand = local.fault.map(|(set, i, fault, position)| Candidate {
                set,
                index: i,
                priority: 0.0,
                fault: Some(fault),
                position,
            });
            let first = halo.first_of(cand, &self.counts());
            Err(self.fault_error(first, &m[3..]))
        } else {
            self.accept(m[0] as Real, m[1] as Real, dt, halo)
        };
        match &outcome {
            Ok(_) => halo.migrate(&mut self.bodies),
            Err(e) => self.failed = Some(e.clone()),
        }
        outcome
    }

    /// Particles per body on this rank.
    fn counts(&self) -> Vec<usize> {
        self.bodies.iter().map(|b| b.len()).collect()
    }

    /// Take a step that every rank found sound: new maxima, the fixed-dt CFL check, time.
    fn accept(
        &mut self,
        max_speed: Real,
        max_wave: Real,
        dt: f64,
        halo: &mut dyn Halo<D>,
    ) -> Result<StepStats, SimError> {
        self.max_speed = max_speed;
        self.max_wave = max_wave;
        if self.config.fixed_dt.is_some() && (max_speed as f64) * dt > self.config.dx as f64 {
            let fastest = halo.first_of(self.fastest_particle(), &self.counts());
            let (set, i) = fastest.map_or((0, 0), |c| (c.set, c.index));
            return Err(self.diverged(
                set,
                i,
                format!(
                    "CFL violated: the fastest particle moves {:.2} cells per step at the \
                     fixed dt; lower dt",
                    max_speed as f64 * dt / self.config.dx as f64
                ),
            ));
        }
        self.time += dt;
        self.steps += 1;
        Ok(StepStats {
            dt,
            active_blocks: self.grid.num_blocks(),
            max_speed,
            interior_particles: self.num_particles(),
        })
    }

    /// Advance by one step of `dt` seconds: P2G, grid update, G2P (no CFL check: see
    /// [`Simulation::advance_to`]).
    pub fn step(&mut self, dt: f64) -> Result<StepStats, SimError> {
        self.step_with(dt, &mut Serial)
    }

    /// One step with a [`Halo`]'s communication between the passes: emit, P2G, the ghost
    /// contributions to their owners, grid update, the owners' velocities to the ghosts, G2P,
    /// one max reduction of (max speed, max wave speed, fault flag), report, `migrate`. Each
    /// exchange overlaps with the work that needs nothing from it (`overlap.rs`: the grid
    /// blocks and particle blocks that need no message run first). With [`Serial`] this is
    /// [`Simulation::step`].
    pub fn step_with(&mut self, dt: f64, halo: &mut dyn Halo<D>) -> Result<StepStats, SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        let own = halo.ownership();
        self.grid.set_ownership(own);
        if let Err(e) = self.run_emitters(dt, own) {
            self.failed = Some(e.clone());
            return Err(e);
        }
        // A halo that reads tiles gets those next to other ranks' blocks; one that does not,
        // none.
        let keep = halo.needs_tiles();
        self.p2g_in_waves(dt, Some(self.per_wave()), keep.then_some(own));
        // One process owns everything: one pass each, nothing to wait for.
        let split = own != Ownership::All;
        self.grid_with(dt, halo, split.then_some(own), keep);
        self.mirror_clamped(true);
        let (outcomes, interior) = self.g2p_with(dt, halo, split);
        let stats = self.finish_step(dt, outcomes, halo)?;
        Ok(StepStats {
            interior_particles: interior.unwrap_or(stats.interior_particles),
            ..stats
        })
    }

    /// The ghost contributions to their owners and the grid update: while they travel, the
    /// update of the owned blocks that no other rank writes into; after the fold, the rest.
    /// `split` is this rank's share of a distributed run (`None`: one process, one pass).
    fn grid_with(&mut self, dt: f64, halo: &mut dyn Halo<D>, split: Option<Ownership>, keep: bool) {
        let channels = self.config.transfer.channels(D).count();
        halo.post_p2g(&self.grid, &tiles_of(&self.bodies, keep), channels);
        let done = split.map(|own| overlap::final_after_local_fold(&self.grid, own));
        let pool = Arc::clone(&self.pool);
        overlapped(&pool, halo, || self.update_blocks(dt, done.as_deref()));
        halo.fold_p2g(&mut self.grid, &tiles_of(&self.bodies, keep), channels);
        if let Some(mut done) = done {
            // The fold appends the blocks only other ranks write into: none of them is final.
            done.resize(self.grid.num_blocks(), false);
            let rest: Vec<bool> = done.iter().map(|f| !f).collect();
            self.update_blocks(dt, Some(&rest));
        }
    }

    /// The owners' velocities to the ghosts and G2P: while they travel, G2P of the particle
    /// blocks that read no ghost block; after the fold, the rest (`split`: a distributed
    /// run's rank). Returns each body's outcome and, when split, the particles of the first
    /// pass.
    fn g2p_with(
        &mut self,
        dt: f64,
        halo: &mut dyn Halo<D>,
        split: bool,
    ) -> (Vec<G2pOutcome>, Option<usize>) {
        halo.post_velocities(&self.grid);
        let interior: Option<Vec<Vec<bool>>> = split.then(|| {
            (0..self.bodies.len())
                .map(|set| {
                    let blocks = self.bodies[set].particle_blocks().len();
                    overlap::reads_only_owned(&self.grid, set, blocks)
                })
                .collect()
        });
        let pool = Arc::clone(&self.pool);
        let mut outcomes = overlapped(&pool, halo, || self.g2p_pass(dt, interior.as_deref()));
        halo.fold_velocities(&mut self.grid);
        let Some(interior) = interior else {
            return (outcomes, None);
        };
        self.mirror_clamped(false);
        let first = self.selected_particles(&interior);
        let boundary: Vec<Vec<bool>> = interior
            .iter()
            .map(|b| b.iter().map(|i| !i).collect())
            .collect();
        let rest = self.g2p_pass(dt, Some(&boundary));
        for (o, r) in outcomes.iter_mut().zip(rest) {
            *o = o.merge(r);
        }
        (outcomes, Some(first))
    }

    /// Particles in the particle blocks `select` flags (one list per body).
    fn selected_particles(&self, select: &[Vec<bool>]) -> usize {
        self.bodies
            .iter()
            .zip(select)
            .map(|(b, sel)| {
                b.block_starts()
                    .windows(2)
                    .zip(sel)
                    .filter(|(_, s)| **s)
                    .map(|(w, _)| (w[1] - w[0]) as usize)
                    .sum::<usize>()
            })
            .sum()
    }

    /// Add this step's particles from every active emitter (fractional counts carry over),
    /// with the next ids; only those in blocks of `own` are kept (every rank draws the same
    /// positions and ids, so the ranks together hold what one process would). An emitter that
    /// owes more than [`crate::MAX_EMITTED_PER_STEP`] particles (or a count that is not
    /// finite) stops the run before anything is allocated for them.
    fn run_emitters(&mut self, dt: f64, own: Ownership) -> Result<(), SimError> {
        let (origin, inv_dx) = (
            Vector::<D>::from(self.config.domain_min),
            1.0 / self.config.dx,
        );
        let kernel = self.config.kernel;
        for (k, e) in self.config.emitters.iter().enumerate() {
            if self.time < e.start || self.time >= e.stop {
                continue;
            }
            let x = match e
                .take_due(&mut self.emit_debt[k], dt)
                .and_then(|n| e.positions(self.steps, n))
            {
                Ok(x) => x,
                Err(too_many) => return Err(self.emission_too_large(k, too_many.per_step)),
            };
            if !x.is_empty() {
                let first = self.next_id;
                self.next_id = u32::try_from(x.len())
                    .ok()
                    .and_then(|n| first.checked_add(n))
                    .ok_or(SimError::IdsExhausted {
                        step: self.steps,
                        time: self.time,
                        wanted: x.len() as u64,
                    })?;
                let (mut kept, mut ids) = (Vec::with_capacity(x.len()), Vec::new());
                for (j, p) in x.iter().enumerate() {
                    let key = BlockKey::from_coord(block_of(p, &origin, inv_dx, kernel));
                    if own.owns(key) {
                        kept.push(*p);
                        ids.push(first + j as u32);
                    }
                }
                self.bodies[e.body].emit(&kept, &Vector::<D>::from(e.velocity), &ids);
                self.binned = false;
            }
        }
        Ok(())
    }

    /// The fastest particle of this rank (for error reports only): body, binned index and its
    /// squared speed as the priority.
    fn fastest_particle(&self) -> Option<Candidate> {
        let mut best: Option<Candidate> = None;
        for (set, b) in self.bodies.iter().enumerate() {
            let (x, v) = (b.positions(), b.velocities());
            for (k, &i) in b.binned_order().iter().enumerate() {
                let s = v[i as usize].norm_squared();
                if best.as_ref().is_none_or(|c| s > c.priority) {
                    best = Some(Candidate {
                        set,
                        index: k,
                        priority: s,
                        fault: None,
                        position: x[i as usize].iter().copied().collect(),
                    });
                }
            }
        }
        best
    }

    /// Step until simulated time `t_end` (s), landing on it exactly: the adaptive step (or the
    /// fixed one) is shortened evenly over the last steps. Returns the number of steps taken.
    pub fn advance_to(&mut self, t_end: f64) -> Result<u64, SimError> {
        self.advance_to_with(t_end, &mut Serial)
    }

    /// [`Simulation::advance_to`] with a [`Halo`] (see [`Simulation::step_with`]); every rank
    /// takes the same steps, since the step length depends only on reduced maxima.
    pub fn advance_to_with(&mut self, t_end: f64, halo: &mut dyn Halo<D>) -> Result<u64, SimError> {
        let mut n = 0;
        while self.time < t_end {
            let remaining = t_end - self.time;
            let dt_max = match self.config.fixed_dt {
                Some(dt) => dt,
                None => self.stable_dt(),
            };
            // Split the remainder into equal steps no longer than dt_max.
            let k = (remaining / dt_max).ceil().max(1.0);
            let dt = if k <= 1.0 { remaining } else { remaining / k };
            self.step_with(dt, halo)?;
            if k <= 1.0 {
                self.time = t_end;
            }
            n += 1;
        }
        Ok(n)
    }
}

/// The bodies' kept tiles, for a halo that reads them (`keep`); none otherwise.
fn tiles_of<const D: usize>(bodies: &[AnyBody<D>], keep: bool) -> Vec<Tiles<'_>> {
    if keep {
        bodies.iter().map(|b| b.kept_tiles()).collect()
    } else {
        Vec::new()
    }
}
