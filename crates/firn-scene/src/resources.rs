//! The resource plan: particles, grid blocks, bytes and steps of a scene, estimated from the
//! scene file alone before anything is sampled or allocated, and checked against a memory
//! budget and a step limit, so a scene that cannot run is refused in milliseconds with the
//! field that drives it, instead of aborting on an allocation or running for ever.
//!
//! Every count is an `f64`: a scene asking for 1e35 particles is a number here, not an
//! overflow. The model of each byte follows the arrays firn allocates (see
//! [`firn_sim::Body::bytes_per_particle`], the grid's blocks and tiles, the VDB leaves of the
//! volume writer) and is checked against measured runs by the tests.

use crate::bodies::Prepared;
use crate::ctx::Ctx;
use crate::emitters::EmitterPlan;
use crate::error::SceneError;
use crate::format::{MemorySpec, Scene};
use crate::output::{OutputSettings, PlyField};
use crate::settings::Settings;
use firn_grid::{BLOCK_SIDE, nodes_per_block, nodes_per_tile};
use firn_material::{FixedCorotated, Snapshot};
use firn_math::{Approx, Num};
use std::ops::Range;

/// Default of `sim.max_steps`: no run that needs more steps than this starts.
pub const DEFAULT_MAX_STEPS: f64 = 1e9;

/// Bytes a grid block costs besides its channels: key, coordinates, hash slot, the sources
/// and targets of its tile sum.
const BLOCK_OVERHEAD: usize = 8 + 12 + 16 + 8 * 16 + 4 * 8;
/// Bytes per particle while a `.vtu` frame is written: about 140 of arrays (position,
/// velocity, ids, material, J, model scalars, two 3x3 tensors, the vertex cell) held three
/// times (firn's arrays, vtkio's copy, the base64 text).
const VTU_BYTES_PER_PARTICLE: f64 = 3.0 * 140.0;
/// Voxels along a VDB leaf's side.
const LEAF_SIDE: f64 = 8.0;
/// Bytes per VDB leaf voxel while a frame is written: the splat's mass and momentum, the
/// density and velocity grids, the level set's distance, nearest particle and output.
const VDB_VOXEL_BYTES: f64 = (4 + 12 + 4 + 12 + 4 + 4 + 4) as f64;

/// What one body costs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BodyUse {
    /// Body name.
    pub name: String,
    /// Its material model (`fluid`, `sand`, ...).
    pub model: String,
    /// Particles per cell.
    pub ppc: u32,
    /// Size of its shape's bounding box along each axis (m); empty for a body that only its
    /// emitters fill.
    pub extent: Vec<f64>,
    /// Particles sampled at the start.
    pub particles: f64,
    /// Particles its emitters add over the run.
    pub emitted: f64,
    /// Bytes of its particle arrays at the end of the run.
    pub bytes: f64,
}

/// What one emitter adds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EmitterUse {
    /// Name of the body it fills.
    pub body: String,
    /// Volume per second (m^3/s; m^2/s in 2D).
    pub flow: f64,
    /// Start time (s).
    pub start: f64,
    /// Stop time as written (s; infinite when it never stops).
    pub stop: f64,
    /// When it stops emitting within the run (s): `stop`, or the end of the run.
    pub end: f64,
    /// Particles it adds over the run.
    pub particles: f64,
    /// Bytes of those particles.
    pub bytes: f64,
}

/// Where the memory budget comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum BudgetSource {
    /// `sim.max_memory` (or `--max-memory`, which sets it).
    Scene,
    /// The memory this machine has available now (`MemAvailable` of `/proc/meminfo`).
    Machine,
    /// Neither is known: no limit.
    Unlimited,
}

/// The resources a scene needs, from the scene alone.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResourcePlan {
    /// Per body.
    pub bodies: Vec<BodyUse>,
    /// Per emitter, in scene order.
    pub emitters: Vec<EmitterUse>,
    /// Particles at the end of the run (sampled and emitted).
    pub particles: f64,
    /// Active grid blocks (estimate).
    pub grid_blocks: f64,
    /// Bytes of the grid and the bodies' tiles.
    pub grid_bytes: f64,
    /// Bytes of one frame's VDB volumes while they are written (0 without VDB output).
    pub vdb_bytes: f64,
    /// Bytes of one frame's PLY and preview buffers.
    pub frame_bytes: f64,
    /// Everything at once.
    pub total_bytes: f64,
    /// The memory budget (bytes; `None` without one).
    pub budget_bytes: Option<f64>,
    /// Where the budget comes from.
    pub budget_source: BudgetSource,
    /// Fixed time step, if the scene sets one (s).
    pub fixed_dt: Option<f64>,
    /// The longest step the run can take (s): the fixed one, or `cfl dx / c` for the fastest
    /// wave speed `c` of the scene's materials.
    pub max_dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// Steps the run takes at least.
    pub min_steps: f64,
    /// Particle-steps at least (end-of-run particles times steps: an upper estimate of the
    /// emitted share).
    pub particle_steps: f64,
    /// The step limit (`sim.max_steps`).
    pub max_steps: f64,
    /// The numerical settings of the scene.
    pub numerics: SceneNumerics,
}

/// The numerical settings a scene chose (or took by default).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneNumerics {
    /// Grid spacing (m).
    pub dx: f64,
    /// Kernel (`quadratic`, `cubic`).
    pub kernel: String,
    /// Transfer (`mls`, `apic`, `pic`, `flip`).
    pub transfer: String,
    /// The FLIP fraction of `flip`.
    pub flip_alpha: Option<f64>,
    /// CFL number.
    pub cfl: f64,
    /// Gravity (m/s^2), per axis.
    pub gravity: Vec<f64>,
    /// Cells of dx along each axis of the domain (whole numbers: the scene checks it).
    pub cells: Vec<u64>,
}

/// `bytes` for a person: `512 B`, `3.2 MiB`, `6.0 GiB`, `1.2e6 TiB`.
pub fn fmt_bytes(bytes: f64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v < 1e4 {
        format!("{v:.1} {}", UNITS[u])
    } else {
        format!("{} {}", Approx(v), UNITS[u])
    }
}

/// A memory size written as bytes or with a unit: `"512 MiB"`, `"8GiB"`, `"2 GB"`, `"1e9"`.
/// `None` if it is not one, or not finite and positive.
pub fn parse_bytes(text: &str) -> Option<f64> {
    let t = text.trim();
    let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    // An exponent's `e` is part of the number.
    let (num, unit) = if unit.starts_with(['e', 'E'])
        && unit[1..].starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+')
    {
        let end = unit[1..]
            .find(|c: char| c.is_ascii_alphabetic())
            .map_or(t.len(), |k| split + 1 + k);
        t.split_at(end)
    } else {
        (num, unit)
    };
    let x: f64 = num.trim().parse().ok()?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024.0f64.powi(2),
        "gib" => 1024.0f64.powi(3),
        "tib" => 1024.0f64.powi(4),
        _ => return None,
    };
    let bytes = x * scale;
    (bytes.is_finite() && bytes > 0.0).then_some(bytes)
}

/// The memory this machine has available now (`MemAvailable`, Linux); `None` elsewhere.
pub fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Blocks of side `BLOCK_SIDE dx` that the box `lo .. hi` touches, grown by `grow` blocks on
/// every side, at most the domain's.
fn box_blocks<const D: usize>(
    lo: &firn_math::Vector<D>,
    hi: &firn_math::Vector<D>,
    grow: f64,
    set: &Settings<D>,
) -> f64 {
    let side = set.dx as f64 * BLOCK_SIDE as f64;
    (0..D)
        .map(|a| {
            let n = ((hi[a] - lo[a]) as f64 / side).ceil() + 1.0 + 2.0 * grow;
            let all = (set.max[a] - set.min[a]) as f64 / side + 2.0;
            n.min(all).max(1.0)
        })
        .product()
}

/// The estimate of what the scene needs (see the module docs).
pub(crate) fn plan<const D: usize>(
    scene: &Scene,
    set: &Settings<D>,
    bodies: &[Prepared<D>],
    emitters: &[EmitterPlan<D>],
    out: &OutputSettings,
) -> ResourcePlan
where
    FixedCorotated: Snapshot<D>,
{
    let dx = set.dx as f64;
    let cell = dx.powi(D as i32);
    let duration = set.frames as f64 / set.fps;
    let channels = set.transfer.channels(D).count() as f64;
    let block_bytes = channels * nodes_per_block(D) as f64 * 4.0 + BLOCK_OVERHEAD as f64;
    let tile_bytes = channels * nodes_per_tile(D) as f64 * 4.0;
    let cells_per_block = nodes_per_block(D) as f64;
    let domain_blocks = box_blocks(&set.min, &set.max, 0.0, set);
    let (mut uses, mut particle_blocks, mut grid_blocks) = (Vec::new(), 0.0, 0.0);
    let emitted_by = |e: &EmitterPlan<D>, ppc: u32| {
        let active = (e.stop.min(duration) - e.start).max(0.0);
        e.flow * active / cell * ppc as f64
    };
    let emitter_uses = emitters
        .iter()
        .filter_map(|e| {
            let b = bodies.iter().find(|b| b.index == e.body)?;
            let particles = emitted_by(e, b.ppc);
            Some(EmitterUse {
                body: b.name.clone(),
                flow: e.flow,
                start: e.start,
                stop: e.stop,
                end: e.stop.min(duration).max(e.start),
                particles,
                bytes: particles * b.model.bytes_per_particle() as f64,
            })
        })
        .collect();
    for b in bodies {
        let sampled = b.shape.as_ref().map_or(0.0, |s| {
            let (lo, hi) = s.bounds();
            let bbox: f64 = (0..D).map(|a| (hi[a] - lo[a]) as f64).product();
            let volume = (s.volume() as f64).abs().min(bbox);
            particle_blocks += box_blocks(&lo, &hi, 0.0, set);
            grid_blocks += box_blocks(&lo, &hi, 1.0, set);
            volume / cell * b.ppc as f64
        });
        let emitted: f64 = emitters
            .iter()
            .filter(|e| e.body == b.index)
            .map(|e| emitted_by(e, b.ppc))
            .sum();
        // Poured material lies loosely: twice the blocks it would fill packed.
        let loose = 2.0 * emitted / (b.ppc as f64 * cells_per_block);
        particle_blocks += loose;
        grid_blocks += 2.0 * loose;
        let n = sampled + emitted;
        uses.push(BodyUse {
            name: b.name.clone(),
            model: b.model.name().to_string(),
            ppc: b.ppc,
            extent: b.shape.as_ref().map_or(Vec::new(), |shape| {
                let (lo, hi) = shape.bounds();
                (0..D).map(|a| f64::from(hi[a] - lo[a])).collect()
            }),
            particles: sampled,
            emitted,
            bytes: n * b.model.bytes_per_particle() as f64,
        });
    }
    let particle_blocks = particle_blocks.min(domain_blocks * bodies.len() as f64);
    let grid_blocks = grid_blocks.min(domain_blocks);
    let particles: f64 = uses.iter().map(|u| u.particles + u.emitted).sum();
    // P2G holds one wave of tiles at a time, sized by the threads a run takes by default.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let held = particle_blocks.min(firn_sim::waves::tiles_held(usize::MAX, threads) as f64);
    let grid_bytes = grid_blocks * block_bytes + held * tile_bytes;
    let vdb_bytes = if out.vdb {
        vdb_leaves(set, bodies, &uses, out.voxel_size as f64)
            * LEAF_SIDE.powi(3)
            * (VDB_VOXEL_BYTES + 4.0 * out.vdb_extras.len() as f64)
    } else {
        0.0
    };
    // Positions, velocities, J, ids and the extra columns of the PLY; the preview's pixels.
    let opt_in: usize = out
        .ply_fields
        .iter()
        .map(|f| match f {
            PlyField::Stress | PlyField::Strain => 6,
            PlyField::Pressure | PlyField::VonMisesStress | PlyField::Speed => 1,
        })
        .sum();
    let columns = (2 * D + 3 + out.vdb_extras.len() + opt_in) as f64;
    let ply = if out.ply {
        particles * 4.0 * columns
    } else {
        0.0
    };
    let vtk = if out.vtk {
        particles * VTU_BYTES_PER_PARTICLE
    } else {
        0.0
    };
    let preview = if out.preview {
        16.0 * out.preview_size[0] as f64 * out.preview_size[1] as f64
    } else {
        0.0
    };
    let frame_bytes = ply + vtk + preview;
    let body_bytes: f64 = uses.iter().map(|u| u.bytes).sum();
    let total_bytes = body_bytes + grid_bytes + vdb_bytes.max(frame_bytes);
    let wave = bodies
        .iter()
        .map(|b| b.model.wave_speed() as f64)
        .fold(0.0, f64::max);
    let max_dt = match set.fixed_dt {
        Some(dt) => dt,
        None if wave > 0.0 => set.cfl as f64 * dx / wave,
        None => f64::INFINITY,
    };
    let min_steps = if duration > 0.0 {
        (duration / max_dt).ceil().max(set.frames as f64)
    } else {
        0.0
    };
    let (budget_bytes, budget_source) = match budget(scene) {
        Some(b) => (Some(b), BudgetSource::Scene),
        None => match available_memory() {
            Some(b) => (Some(b), BudgetSource::Machine),
            None => (None, BudgetSource::Unlimited),
        },
    };
    ResourcePlan {
        bodies: uses,
        emitters: emitter_uses,
        particles,
        grid_blocks,
        grid_bytes,
        vdb_bytes,
        frame_bytes,
        total_bytes,
        budget_bytes,
        budget_source,
        fixed_dt: set.fixed_dt,
        max_dt,
        duration,
        min_steps,
        particle_steps: min_steps * particles,
        max_steps: scene
            .sim
            .max_steps
            .as_ref()
            .map_or(DEFAULT_MAX_STEPS, |s| *s.get_ref() as f64),
        numerics: SceneNumerics {
            dx,
            kernel: set.kernel.to_string(),
            transfer: set.transfer.to_string(),
            flip_alpha: match set.transfer {
                firn_sim::Transfer::Flip { alpha } => Some(f64::from(alpha)),
                _ => None,
            },
            cfl: f64::from(set.cfl),
            gravity: set.gravity.iter().map(|&g| f64::from(g)).collect(),
            cells: (0..D)
                .map(|a| (f64::from(set.max[a] - set.min[a]) / dx).round() as u64)
                .collect(),
        },
    }
}

/// `sim.max_memory` in bytes (already validated by [`check_fields`]).
fn budget(scene: &Scene) -> Option<f64> {
    scene
        .sim
        .max_memory
        .as_ref()
        .and_then(|m| memory_value(m.get_ref()))
}

fn memory_value(m: &MemorySpec) -> Option<f64> {
    match m {
        MemorySpec::Bytes(b) => (*b > 0).then_some(*b as f64),
        MemorySpec::Float(x) => (x.is_finite() && *x > 0.0).then_some(*x),
        MemorySpec::Text(t) => parse_bytes(t),
    }
}

/// Check `sim.max_memory` and `sim.max_steps`.
pub(crate) fn check_fields(scene: &Scene, cx: &Ctx<'_>) -> Result<(), SceneError> {
    if let Some(m) = &scene.sim.max_memory
        && memory_value(m.get_ref()).is_none()
    {
        let shown = match m.get_ref() {
            MemorySpec::Bytes(b) => b.to_string(),
            MemorySpec::Float(x) => Num(*x).to_string(),
            MemorySpec::Text(t) => format!("{t:?}"),
        };
        return Err(cx.invalid(
            m.span(),
            "sim.max_memory",
            shown,
            "must be a positive size: bytes, or a number with a unit (\"512 MiB\", \"8 GiB\", \
             \"2 GB\")",
        ));
    }
    if let Some(s) = &scene.sim.max_steps
        && *s.get_ref() < 1
    {
        return Err(cx.invalid(s.span(), "sim.max_steps", s.get_ref(), "must be at least 1"));
    }
    Ok(())
}

/// VDB leaves of one frame: the least of three estimates, each an upper bound in its own
/// regime: every particle's band in leaves of its own (sparse particles, fine voxels); the
/// bodies' bounding boxes grown by the band (compact bodies); the whole domain.
fn vdb_leaves<const D: usize>(
    set: &Settings<D>,
    bodies: &[Prepared<D>],
    uses: &[BodyUse],
    voxel: f64,
) -> f64 {
    let leaf = LEAF_SIDE * voxel;
    let mut per_particle = 0.0;
    let mut boxes = 0.0;
    for (b, u) in bodies.iter().zip(uses) {
        let spacing = set.dx as f64 / (b.ppc as f64).powf(1.0 / D as f64);
        // The level set's sphere radius and half band (frame.rs), in metres.
        let reach = spacing.max(1.5 * voxel) + 3.0 * voxel;
        let per_axis = (2.0 * reach / leaf).ceil() + 1.0;
        per_particle += (u.particles + u.emitted) * per_axis.powi(D as i32);
        boxes += match &b.shape {
            Some(s) if u.emitted == 0.0 => {
                let (lo, hi) = s.bounds();
                (0..D)
                    .map(|a| ((hi[a] - lo[a]) as f64 + 2.0 * reach) / leaf + 1.0)
                    .product::<f64>()
            }
            // Emitted material may end up anywhere.
            _ => f64::INFINITY,
        };
    }
    let domain: f64 = (0..D)
        .map(|a| (set.max[a] - set.min[a]) as f64 / leaf + 2.0)
        .product();
    per_particle.min(boxes).min(domain)
}

impl ResourcePlan {
    /// Refuse the scene if it needs more memory than the budget or more steps than the
    /// limit, naming the field that drives it.
    pub(crate) fn check<const D: usize>(
        &self,
        cx: &Ctx<'_>,
        scene: &Scene,
        bodies: &[Prepared<D>],
        emitters: &[EmitterPlan<D>],
    ) -> Result<(), SceneError> {
        if self.min_steps > self.max_steps {
            let (field, span, value) = self.steps_driver(scene);
            return Err(cx.invalid(
                span,
                field,
                value,
                format!(
                    "the run needs at least {} steps ({} s simulated in steps of at most {} s), \
                     more than sim.max_steps = {}; {}, or raise sim.max_steps",
                    Approx(self.min_steps),
                    Approx(self.duration),
                    Approx(self.max_dt),
                    Approx(self.max_steps),
                    advice_for(field)
                ),
            ));
        }
        let ids = self.particles;
        if ids > u32::MAX as f64 {
            let (field, span, what) = self.largest_particles(scene, bodies, emitters);
            return Err(cx.invalid(
                span,
                &field,
                what,
                format!(
                    "the scene would hold about {} particles, more than the {} that get \
                     distinct ids; {}",
                    Approx(ids),
                    u32::MAX,
                    advice(&field, false)
                ),
            ));
        }
        if let Some(budget) = self.budget_bytes
            && self.total_bytes > budget
        {
            let (field, span, what) = self.largest_memory(scene, bodies, emitters);
            let limit = match self.budget_source {
                BudgetSource::Scene => "the budget sim.max_memory (or --max-memory)",
                _ => "the memory this machine has available",
            };
            return Err(cx.invalid(
                span,
                &field,
                what,
                format!(
                    "the scene needs about {} ({}) but {limit} is {}; {}",
                    fmt_bytes(self.total_bytes),
                    self.breakdown(),
                    fmt_bytes(budget),
                    advice_for(&field)
                ),
            ));
        }
        Ok(())
    }

    /// What the plan allows but a user should hear before a long run: an output that costs
    /// far more than the simulation.
    pub fn warnings(&self) -> Vec<String> {
        let sim: f64 = self.bodies.iter().map(|b| b.bytes).sum::<f64>() + self.grid_bytes;
        let mut w = Vec::new();
        if self.vdb_bytes > (1u64 << 30) as f64 && self.vdb_bytes > 10.0 * sim {
            w.push(format!(
                "each VDB frame needs about {} while it is written, {} times the simulation's \
                 {}: expect slow frames; a coarser output.voxel_size (the default is dx) or \
                 vdb = false avoids it",
                fmt_bytes(self.vdb_bytes),
                Approx(self.vdb_bytes / sim),
                fmt_bytes(sim)
            ));
        }
        w
    }

    /// The memory by part, for messages.
    pub fn breakdown(&self) -> String {
        let mut parts: Vec<String> = self
            .bodies
            .iter()
            .map(|b| {
                format!(
                    "body `{}` {} particles {}",
                    b.name,
                    Approx(b.particles + b.emitted),
                    fmt_bytes(b.bytes)
                )
            })
            .collect();
        parts.push(format!("grid {}", fmt_bytes(self.grid_bytes)));
        if self.vdb_bytes > 0.0 {
            parts.push(format!("VDB frame {}", fmt_bytes(self.vdb_bytes)));
        }
        parts.push(format!("PLY/preview frame {}", fmt_bytes(self.frame_bytes)));
        parts.join(", ")
    }

    /// The field that puts the most particles in the scene: a body's `particles_per_cell` (or
    /// `domain.dx`) or an emitter's `flow_rate`.
    fn largest_particles<const D: usize>(
        &self,
        scene: &Scene,
        bodies: &[Prepared<D>],
        emitters: &[EmitterPlan<D>],
    ) -> (String, Range<usize>, String) {
        let mut best: (f64, String, Range<usize>, String) =
            (-1.0, String::new(), 0..0, String::new());
        for (b, u) in bodies.iter().zip(&self.bodies) {
            if u.particles > best.0 {
                best = match &scene.bodies[b.index].particles_per_cell {
                    Some(p) if p.get_ref() > &(1i64 << D) => (
                        u.particles,
                        format!("body[{}].particles_per_cell", b.index),
                        p.span(),
                        p.get_ref().to_string(),
                    ),
                    _ => (
                        u.particles,
                        "domain.dx".to_string(),
                        scene.domain.dx.span(),
                        Num(*scene.domain.dx.get_ref()).to_string(),
                    ),
                };
            }
        }
        for (k, e) in emitters.iter().enumerate() {
            let u = &self.bodies[e.body];
            let share = u.emitted * e.flow / total_flow(emitters, e.body);
            if share > best.0 {
                best = (
                    share,
                    format!("emitter[{k}].flow_rate"),
                    e.flow_span.clone(),
                    Num(*scene.emitters[k].flow_rate.get_ref()).to_string(),
                );
            }
        }
        (best.1, best.2, best.3)
    }

    /// The field behind the largest share of the memory.
    fn largest_memory<const D: usize>(
        &self,
        scene: &Scene,
        bodies: &[Prepared<D>],
        emitters: &[EmitterPlan<D>],
    ) -> (String, Range<usize>, String) {
        let body_bytes: f64 = self.bodies.iter().map(|b| b.bytes).sum();
        let out = &scene.output;
        if self.vdb_bytes > body_bytes.max(self.grid_bytes).max(self.frame_bytes) {
            let span = out.voxel_size.as_ref().map_or(0..0, |v| v.span());
            let value = out
                .voxel_size
                .as_ref()
                .map_or("dx (default)".to_string(), |v| {
                    Num(*v.get_ref()).to_string()
                });
            return ("output.voxel_size".to_string(), span, value);
        }
        if self.grid_bytes > body_bytes {
            return (
                "domain.dx".to_string(),
                scene.domain.dx.span(),
                Num(*scene.domain.dx.get_ref()).to_string(),
            );
        }
        self.largest_particles(scene, bodies, emitters)
    }

    /// The field that makes the run take so many steps.
    fn steps_driver(&self, scene: &Scene) -> (&'static str, Range<usize>, String) {
        let s = &scene.sim;
        let shown = |v: &Option<toml::Spanned<f64>>| {
            v.as_ref().map_or((0..0, String::new()), |x| {
                (x.span(), Num(*x.get_ref()).to_string())
            })
        };
        // Beyond a simulated day the frame rate is the cause, else the step length.
        if self.duration > 86_400.0 && s.fps.is_some() {
            let (span, v) = shown(&s.fps);
            return ("sim.fps", span, v);
        }
        if s.dt.is_some() {
            let (span, v) = shown(&s.dt);
            return ("sim.dt", span, v);
        }
        if s.cfl.as_ref().is_some_and(|c| *c.get_ref() < 0.05) {
            let (span, v) = shown(&s.cfl);
            return ("sim.cfl", span, v);
        }
        (
            "domain.dx",
            scene.domain.dx.span(),
            Num(*scene.domain.dx.get_ref()).to_string(),
        )
    }
}

fn total_flow<const D: usize>(emitters: &[EmitterPlan<D>], body: usize) -> f64 {
    emitters
        .iter()
        .filter(|e| e.body == body)
        .map(|e| e.flow)
        .sum()
}

/// What to change, for the field a refusal names.
fn advice_for(field: &str) -> &'static str {
    advice(field, true)
}

/// [`advice_for`], leaving out the memory budget when `memory` is false.
fn advice(field: &str, memory: bool) -> &'static str {
    if field.ends_with("particles_per_cell") {
        if memory {
            "lower particles_per_cell, make the body smaller, or raise --max-memory"
        } else {
            "lower particles_per_cell or make the body smaller"
        }
    } else if field.ends_with("flow_rate") {
        "lower flow_rate or stop the emitter earlier"
    } else if field == "domain.dx" {
        if memory {
            "use a coarser dx (fewer cells and particles), smaller bodies, or raise --max-memory"
        } else {
            "use a coarser dx (fewer cells and particles) or smaller bodies"
        }
    } else if field == "output.voxel_size" {
        "use a coarser voxel_size (the default is dx) or set vdb = false"
    } else if field == "sim.fps" {
        "give fps in frames per second of simulated time (24 is usual)"
    } else if field == "sim.dt" {
        "use a larger dt, or omit it for the adaptive step"
    } else if field == "sim.cfl" {
        "use a cfl near 0.5 (the default)"
    } else {
        "change the scene or raise the limit"
    }
}
