//! `firn run`: simulate a scene frame by frame and write particles and previews atomically.

use crate::checkpoint;
use crate::claim::{Claim, RunManifest};
use crate::frame::{FrameLayout, write_frame};
use crate::out_dir::{Unwritten, Written, create_dirs, lock_out};
use crate::progress::{FrameDone, Progress};
use crate::stepper::Stepper;

use firn_grid::BlockKey;
use firn_mpi::{Comm, CommExt, Partition};
use firn_scene::{BuiltScene, Scene, SceneError};
use firn_sim::{SimError, Simulation};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Why a run stopped early.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The simulation failed (frames written before stay valid).
    #[error("{source} (frames 0..={last_good_frame} in {} are complete)", out.display())]
    Sim {
        /// What failed.
        source: SimError,
        /// Index of the last frame written (inclusive).
        last_good_frame: u32,
        /// Output directory.
        out: PathBuf,
    },
    /// Output could not be written.
    #[error(transparent)]
    Io(#[from] firn_io::IoError),
    /// A checkpoint cannot be resumed from.
    #[error("cannot resume from {path}: {reason}")]
    Resume {
        /// The checkpoint file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Another rank of a distributed run failed (rank 0 names the cause).
    #[error("stopped after frame {frame}: another rank failed (rank 0 printed why)")]
    Peer {
        /// The frame being written when it happened.
        frame: u32,
    },
    /// `firn partition` could not cut the scene.
    #[error("cannot partition the scene: {0}")]
    Plan(String),
    /// `firn merge` could not merge a frame's parts.
    #[error("cannot merge {path}: {reason}")]
    Merge {
        /// The file at fault.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A command-line option has an unusable value.
    #[error("option {option} {value}: {reason}")]
    Option {
        /// The option, e.g. `--frames`.
        option: &'static str,
        /// The value given.
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// A directory of the output could not be created.
    #[error("cannot create directory {}: {source}", path.display())]
    OutDir {
        /// The directory that could not be created (not its existing parent).
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The output directory holds the frames of another scene (see [`crate::claim`]).
    #[error("{} holds {files} output files of {holder}; {hint}", out.display())]
    OtherRun {
        /// Output directory.
        out: PathBuf,
        /// Output files found there.
        files: usize,
        /// Whose they are.
        holder: String,
        /// What to do.
        hint: &'static str,
    },
    /// The output directory is held by another process, or could not be locked.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// A frame's files or a checkpoint could not be written; what is on disk stays valid.
    #[error("{source}; {}", written.describe(out))]
    Write {
        /// What failed.
        source: Box<RunError>,
        /// What the output directory holds.
        written: Written,
        /// Output directory.
        out: PathBuf,
    },
    /// More worker threads than [`MAX_THREADS_PER_CORE`] per core were asked for.
    #[error(
        "--threads {requested} is too many: {cores} cores found, at most {max} threads \
         ({MAX_THREADS_PER_CORE} per core); use --threads 0 for one per core"
    )]
    Threads {
        /// The thread count asked for.
        requested: usize,
        /// Cores found (`std::thread::available_parallelism`).
        cores: usize,
        /// The most accepted.
        max: usize,
    },
}

/// Options of one run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Scene file; `None` runs the built-in default scene.
    pub scene: Option<PathBuf>,
    /// Output directory.
    pub out: PathBuf,
    /// Override of the scene's frame count.
    pub frames: Option<u32>,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// No progress display (a bar on a terminal, a line per frame otherwise); the closing
    /// summary line is still printed.
    pub quiet: bool,
    /// Continue from the newest valid checkpoint in `out` (from frame 0 when there is none).
    pub resume: bool,
    /// Override of the scene's checkpoint interval in frames (0 = only at the end).
    pub checkpoint_every: Option<u32>,
    /// Print one JSON line per frame on stdout (no progress display).
    pub log_json: bool,
    /// In a distributed run, write each frame's particles as one PLY part per rank and a
    /// manifest instead of gathering them onto rank 0 (the volume and the preview are built in
    /// parts and written by rank 0; `firn merge` makes the single PLY files), and
    /// checkpoints as part sets ([`crate::checkpoint_parts`]): no particle is gathered.
    pub parts: bool,
    /// Memory budget in bytes, overriding the scene's `sim.max_memory` (`--max-memory`).
    pub max_memory: Option<f64>,
    /// Remove the outputs of another scene from `out` instead of refusing it (`--force`).
    pub force: bool,
    /// When the run started (wall time in `--log-json` lines counts from here).
    pub started: Instant,
}

impl RunOptions {
    /// The options of `firn run [SCENE] --out OUT` with every flag at its default.
    pub fn new(scene: Option<PathBuf>, out: PathBuf) -> Self {
        RunOptions {
            scene,
            out,
            frames: None,
            threads: 0,
            quiet: false,
            resume: false,
            checkpoint_every: None,
            log_json: false,
            parts: false,
            max_memory: None,
            force: false,
            started: Instant::now(),
        }
    }
}

/// Summary of a finished run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Frames written by this run (including frame 0 when it did not resume).
    pub frames_written: u32,
    /// The last frame of the run.
    pub last_frame: u32,
    /// The checkpoint frame the run resumed from, if it did.
    pub resumed_from: Option<u32>,
    /// Steps taken by this run.
    pub steps: u64,
    /// Particles.
    pub particles: usize,
    /// Particle-steps per second over the whole run (simulation only).
    pub particle_steps_per_s: f64,
}

/// Load a scene file, or the built-in default scene.
pub fn load_scene(path: Option<&Path>) -> Result<(Scene, String, PathBuf), SceneError> {
    match path {
        Some(p) => {
            let (scene, src) = Scene::load(p)?;
            Ok((scene, src, p.to_path_buf()))
        }
        None => {
            let p = PathBuf::from("<built-in default scene>");
            let src = firn_scene::DEFAULT_SCENE.to_string();
            Ok((Scene::parse(&src, &p)?, src, p))
        }
    }
}

/// Put the command line's `--frames` and `--max-memory` into the scene, so that the scene's
/// checks and its resource plan see them.
pub fn override_scene(
    scene: &mut Scene,
    frames: Option<u32>,
    max_memory: Option<f64>,
) -> Result<(), RunError> {
    if let Some(f) = frames {
        if f > MAX_FRAMES {
            return Err(RunError::Option {
                option: "--frames",
                value: f.to_string(),
                reason: format!("at most {MAX_FRAMES} frames"),
            });
        }
        scene.sim.frames = Some(toml::Spanned::new(0..0, i64::from(f)));
    }
    if let Some(m) = max_memory {
        scene.sim.max_memory = Some(toml::Spanned::new(0..0, firn_scene::MemorySpec::Float(m)));
    }
    Ok(())
}

/// Give every rank of a distributed run the same memory budget, the least any rank's machine
/// has available (unless the scene or `--max-memory` sets one), so that their resource plans
/// refuse or accept the scene together.
fn shared_budget(scene: &mut Scene, comm: &mut dyn Comm) {
    use firn_mpi::CommExt;
    if scene.sim.max_memory.is_some() {
        return;
    }
    let mine = firn_scene::available_memory().map_or(u64::MAX, |b| b as u64);
    let least = comm
        .all_gather_u64(&[mine])
        .into_iter()
        .filter_map(|v| v.first().copied())
        .min()
        .unwrap_or(u64::MAX);
    if least < u64::MAX {
        scene.sim.max_memory = Some(toml::Spanned::new(
            0..0,
            firn_scene::MemorySpec::Bytes(least),
        ));
    }
}

pub use crate::info::{SceneInfo, info};
pub use firn_scene::MAX_FRAMES;

/// Most worker threads per core `--threads` accepts.
pub const MAX_THREADS_PER_CORE: usize = 4;

/// `threads` when it is at most [`MAX_THREADS_PER_CORE`] times the cores found (0, one
/// worker per core, always is); [`RunError::Threads`] otherwise.
pub fn check_threads(threads: usize) -> Result<usize, RunError> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let max = cores.saturating_mul(MAX_THREADS_PER_CORE);
    if threads > max {
        return Err(RunError::Threads {
            requested: threads,
            cores,
            max,
        });
    }
    Ok(threads)
}

/// A rayon pool with `threads` workers (0 = one per core).
pub fn pool(threads: usize) -> Arc<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if threads > 0 {
        b = b.num_threads(threads);
    }
    // Building a pool fails only if the OS refuses threads; that is not recoverable here.
    Arc::new(b.build().expect("cannot start worker threads"))
}

/// Run a scene to completion, writing `particles_NNNN.ply` and `preview_NNNN.png` per frame.
pub fn run(opts: &RunOptions) -> Result<RunSummary, RunError> {
    run_with(opts, None)
}

/// [`run`] as one rank of a distributed run over `comm` (`None`: one process). Every rank
/// simulates its part of the scene; rank 0 gathers and writes the same files, checkpoints
/// included, as a one-process run, byte for byte; every rank returns the same outcome.
pub fn run_with(opts: &RunOptions, comm: Option<Box<dyn Comm>>) -> Result<RunSummary, RunError> {
    let (mut scene, src, path) = load_scene(opts.scene.as_deref())?;
    override_scene(&mut scene, opts.frames, opts.max_memory)?;
    let mut comm = comm.filter(|c| c.size() > 1);
    let crc = checkpoint::scene_crc(&src);
    // Held until the run returns, an error included.
    let claim = Claim {
        mine: RunManifest::new(&path, crc),
        force: opts.force,
        resume: opts.resume,
    };
    let _lock = lock_out(&opts.out, &claim, comm.as_deref_mut())?;
    if let Some(c) = comm.as_deref_mut() {
        shared_budget(&mut scene, c);
    }
    if comm.as_ref().is_none_or(|c| c.rank() == 0) {
        let plan = match scene.dimension(&src, &path)? {
            2 => scene.plan::<2>(&src, &path),
            _ => scene.plan::<3>(&src, &path),
        };
        for w in plan.iter().flat_map(|p| p.warnings()) {
            eprintln!("warning: {w}");
        }
    }
    let pool = pool(opts.threads);
    // A rank of a distributed run builds only its own particles (see `build_rank`).
    match scene.dimension(&src, &path)? {
        2 => {
            let (b, part) = build_rank::<2>(&scene, &src, &path, &pool, comm.as_deref())?;
            let whole = || {
                scene
                    .build_part::<2>(&src, &path, Arc::clone(&pool), &|_, _| false)
                    .ok()
            };
            run_built(b, opts, crc, comm.map(|c| (c, part)), whole)
        }
        _ => {
            let (b, part) = build_rank::<3>(&scene, &src, &path, &pool, comm.as_deref())?;
            let whole = || {
                scene
                    .build_part::<3>(&src, &path, Arc::clone(&pool), &|_, _| false)
                    .ok()
            };
            run_built(b, opts, crc, comm.map(|c| (c, part)), whole)
        }
    }
}

/// The scene as this process runs it: whole in one process; on a rank of a distributed run,
/// only the particles of its part of the balanced partition, which a first pass over the
/// sampled particles (keeping none) computes identically on every rank without messages.
fn build_rank<const D: usize>(
    scene: &Scene,
    src: &str,
    path: &Path,
    pool: &Arc<rayon::ThreadPool>,
    comm: Option<&dyn Comm>,
) -> Result<(BuiltScene<D>, Partition), RunError>
where
    firn_material::FixedCorotated: firn_material::Snapshot<D>,
{
    let Some(comm) = comm else {
        return Ok((
            scene.build::<D>(src, path, Arc::clone(pool))?,
            Partition::single(),
        ));
    };
    let seen: std::cell::RefCell<Vec<(BlockKey, usize)>> = Default::default();
    let probe = scene.build_part::<D>(src, path, Arc::clone(pool), &|body, key| {
        seen.borrow_mut().push((key, body));
        false
    })?;
    let costs: Vec<u64> = probe
        .sim
        .bodies()
        .iter()
        .map(|b| firn_mpi::partition::cost_per_particle(b.model_name()))
        .collect();
    let weights = firn_mpi::partition::merge_weights(
        seen.into_inner()
            .into_iter()
            .map(|(k, body)| (k, costs[body]))
            .collect(),
    );
    let part =
        Partition::balanced(&weights, comm.size()).map_err(|e| RunError::Plan(e.to_string()))?;
    let rank = comm.rank();
    let b = scene.build_part::<D>(src, path, Arc::clone(pool), &|_, key| {
        part.owner(key) == rank
    })?;
    Ok((b, part))
}

fn sim_error(source: SimError, frame: u32, out: &Path) -> RunError {
    RunError::Sim {
        source,
        last_good_frame: frame,
        out: out.to_path_buf(),
    }
}

fn run_built<const D: usize>(
    mut b: BuiltScene<D>,
    opts: &RunOptions,
    scene_crc: u32,
    comm: Option<(Box<dyn Comm>, Partition)>,
    whole: impl FnOnce() -> Option<BuiltScene<D>>,
) -> Result<RunSummary, RunError> {
    let out = &opts.out;
    let writes = comm.as_ref().is_none_or(|c| c.0.rank() == 0);
    if writes {
        create_dirs(&checkpoint::checkpoint_dir(out))?;
        // Temporary files of a run that was killed mid-write are never outputs: remove them.
        firn_io::remove_stale_temps(out)?;
        firn_io::remove_stale_temps(&checkpoint::checkpoint_dir(out))?;
    }
    let mut comm = comm;
    if let Some((c, _)) = comm.as_mut() {
        // No rank writes before the writer has cleared the stale temporary files.
        c.any(false);
    }
    let frames = opts.frames.unwrap_or(b.frames);
    let every = opts.checkpoint_every.unwrap_or(b.checkpoint_every);
    let layout = FrameLayout::of(&b);
    let resumed = if opts.resume {
        crate::resume::resume(&mut b, out, scene_crc, comm.as_mut().map(|c| &mut *c.0))?
    } else {
        None
    };
    let resumed_from = resumed.as_ref().map(|r| r.0);
    let first = resumed_from.map_or(1, |f| f + 1);
    if let Some(f) = resumed_from.filter(|&f| f >= frames && writes) {
        eprintln!("note: the checkpoint is at frame {f}, at or past frame {frames}: nothing to do");
    }
    // A rank resumed from a checkpoint, whole or in parts, holds its share of the partition
    // it was restored for.
    // With `--parts` nothing is gathered, so rank 0 builds no second copy of the scene.
    let parts = opts.parts;
    let mut stepper = match comm {
        None => Stepper::Serial,
        Some((c, part)) => {
            let part = match resumed {
                None => Some(part),
                Some((_, p)) => p,
            };
            Stepper::distributed(c, &mut b.sim, part, move || (!parts).then(whole).flatten())
                .map_err(|e| sim_error(e, first - 1, out))?
        }
    };
    // Files list particles in binned order: the order a distributed run reproduces.
    let mut on_disk = Written {
        frame: resumed_from,
        checkpoint: resumed_from,
    };
    if resumed_from.is_none() {
        let write = if opts.parts && stepper.is_distributed() {
            write_parts
        } else {
            write_gathered
        };
        let written = write(
            &mut stepper,
            &mut b,
            out,
            0,
            &layout,
            frames == 0,
            scene_crc,
        )
        .map_err(|e| sim_error(e, 0, out))?
        .map(|w| w.map_err(|u| u.error(on_disk, 0, out)));
        let files = agree(&mut stepper, written, 0)?;
        on_disk = on_disk.after(0, frames == 0);
        let total = stepper.total_particles(&b.sim);
        if let Some(files) = files.filter(|_| writes) {
            log_frame(opts, (b.sim.time(), total), 0, 0, 0.0, &files);
        }
    }
    let mut progress = Progress::new(!(opts.quiet || opts.log_json) && writes, first, frames);
    let steps_before = b.sim.steps();
    let mut particle_steps = 0.0;
    let mut sim_seconds = 0.0;
    for frame in first..=frames {
        let t0 = Instant::now();
        let before = b.sim.steps();
        if let Err(source) = stepper.advance_to(&mut b.sim, frame as f64 / b.fps) {
            progress.abandon();
            return Err(sim_error(source, frame - 1, out));
        }
        let dt = t0.elapsed().as_secs_f64();
        sim_seconds += dt;
        let steps = b.sim.steps() - before;
        let total = stepper.total_particles(&b.sim);
        let work = steps as f64 * total as f64;
        particle_steps += work;
        let rate = work / dt.max(1e-9);
        let checkpoint = (every > 0 && frame % every == 0) || frame == frames;
        let write = if opts.parts && stepper.is_distributed() {
            write_parts
        } else {
            write_gathered
        };
        let written = write(
            &mut stepper,
            &mut b,
            out,
            frame,
            &layout,
            checkpoint,
            scene_crc,
        )
        .map_err(|e| sim_error(e, frame - 1, out))?
        .map(|w| w.map_err(|u| u.error(on_disk, frame, out)));
        if let Some(files) = agree(&mut stepper, written, frame)?.filter(|_| writes) {
            log_frame(opts, (b.sim.time(), total), frame, steps, rate, &files);
        }
        on_disk = on_disk.after(frame, checkpoint);
        stepper.rebalance(&mut b.sim);
        progress.frame(&FrameDone {
            frame,
            time: b.sim.time(),
            substeps: steps,
            rate,
        });
    }
    progress.finish();
    Ok(RunSummary {
        frames_written: (frames + 1).saturating_sub(first) + u32::from(resumed_from.is_none()),
        last_frame: frames.max(resumed_from.unwrap_or(0)),
        resumed_from,
        steps: b.sim.steps() - steps_before,
        particles: stepper.total_particles(&b.sim),
        particle_steps_per_s: particle_steps / sim_seconds.max(1e-9),
    })
}

/// The ranks agree on how writing `frame` went (collective): this rank's own error, or
/// [`RunError::Peer`] when another rank failed, or the files this rank wrote.
fn agree<const D: usize>(
    stepper: &mut Stepper<D>,
    written: Option<Result<Vec<PathBuf>, RunError>>,
    frame: u32,
) -> Result<Option<Vec<PathBuf>>, RunError> {
    let failed = stepper.any_failed(written.as_ref().is_some_and(|w| w.is_err()));
    match written {
        Some(Err(e)) => Err(e),
        _ if failed => Err(RunError::Peer { frame }),
        w => Ok(w.and_then(Result::ok)),
    }
}

/// Gather the ranks onto the writer and write frame `frame` (and a checkpoint): the files
/// written, or the write error, on the writer; `None` on the other ranks.
#[allow(clippy::type_complexity)] // a writer-only result inside the collective's result
fn write_gathered<const D: usize>(
    stepper: &mut Stepper<D>,
    b: &mut BuiltScene<D>,
    out: &Path,
    frame: u32,
    layout: &FrameLayout,
    checkpoint: bool,
    scene_crc: u32,
) -> Result<Option<Result<Vec<PathBuf>, Unwritten>>, SimError> {
    let Some(whole) = stepper.gathered(b)? else {
        return Ok(None);
    };
    let write = || -> Result<Vec<PathBuf>, Unwritten> {
        let mut files = write_frame(whole, out, frame, layout).map_err(Unwritten::Frame)?;
        if checkpoint {
            files.push(
                write_checkpoint(&whole.sim, out, frame, scene_crc)
                    .map_err(Unwritten::Checkpoint)?,
            );
        }
        Ok(files)
    };
    Ok(Some(write()))
}

/// `--parts`: every rank writes its PLY part and its checkpoint part, rank 0 the manifests
/// ([`crate::checkpoint_parts`]) and the volume and preview the ranks build in parts
/// ([`crate::volume::write_parts`], [`crate::preview::write_parts`]). No particle is gathered. Every rank gets its own writes'
/// outcome.
#[allow(clippy::type_complexity)] // as write_gathered
fn write_parts<const D: usize>(
    stepper: &mut Stepper<D>,
    b: &mut BuiltScene<D>,
    out: &Path,
    frame: u32,
    layout: &FrameLayout,
    checkpoint: bool,
    scene_crc: u32,
) -> Result<Option<Result<Vec<PathBuf>, Unwritten>>, SimError> {
    let rank = stepper.rank();
    let mut files = Vec::new();
    let part = if b.ply || b.vtk {
        crate::frame::write_part(&mut b.sim, layout, out, frame, rank, (b.ply, b.vtk))
            .map(|p| files.extend(p))
    } else {
        Ok(())
    };
    let volume = match stepper.comm().filter(|_| b.vdb) {
        Some(comm) => crate::volume::write_parts(comm, b, layout, out, frame),
        None => Ok(None),
    };
    let preview = match stepper.comm().filter(|_| b.preview) {
        Some(comm) => crate::preview::write_parts(comm, b, layout, out, frame),
        None => Ok(None),
    };
    let any_part_failed = stepper.any_failed(part.is_err());
    let counts = stepper.all_counts(&b.sim);
    let ranks = counts.len();
    let ck = match stepper.comm().filter(|_| checkpoint) {
        Some(comm) => Some(crate::checkpoint_parts::write(
            comm, &mut b.sim, out, frame, scene_crc,
        )),
        None => None,
    };
    let finish = || -> Result<(), Unwritten> {
        part.map_err(Unwritten::Frame)?;
        if rank == 0 && b.ply && !any_part_failed {
            files.push(
                crate::parts::write_manifest(out, frame, layout.profile, counts)
                    .map_err(Unwritten::Frame)?,
            );
        }
        if rank == 0 && b.vtk && !any_part_failed {
            files.push(
                crate::frame::write_collection(out, layout, (frame, Some(ranks)), b.fps)
                    .map_err(Unwritten::Frame)?,
            );
        }
        files.extend(volume.map_err(Unwritten::Frame)?);
        files.extend(preview.map_err(Unwritten::Frame)?);
        if let Some(ck) = ck {
            files.extend(ck.map_err(Unwritten::Checkpoint)?);
        }
        Ok(())
    };
    let result = finish();
    Ok(Some(result.map(|()| files)))
}

fn write_checkpoint<const D: usize>(
    sim: &Simulation<D>,
    out: &Path,
    frame: u32,
    scene_crc: u32,
) -> Result<PathBuf, RunError> {
    let ck = checkpoint::Checkpoint {
        frame,
        scene_crc,
        state: sim.save_state(),
    };
    Ok(checkpoint::write(out, &ck)?)
}

/// `--log-json`: one line per frame on stdout for render-farm wrappers.
fn log_frame(
    opts: &RunOptions,
    (time, particles): (f64, usize),
    frame: u32,
    substeps: u64,
    particle_steps_per_s: f64,
    files: &[PathBuf],
) {
    if !opts.log_json {
        return;
    }
    let line = serde_json::json!({
        "frame": frame,
        "time": time,
        "substeps": substeps,
        "particles": particles,
        "particle_steps_per_s": particle_steps_per_s,
        "wall_s": opts.started.elapsed().as_secs_f64(),
        "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
    });
    println!("{line}");
}

/// `firn partition`: plan `scene` on `ranks` ranks (see [`crate::plan`]). With
/// `sample_ppc = Some(k)` every body is sampled with `k` particles per cell instead of its
/// own count and each block's particles are scaled back up: the same blocks at a fraction of
/// the memory, so a 100M-particle scene can be planned on a laptop.
pub fn partition(
    path: &Path,
    ranks: usize,
    threads: usize,
    sample_ppc: Option<u32>,
) -> Result<crate::plan::PlanReport, RunError> {
    let (mut scene, src, path) = load_scene(Some(path))?;
    let dim = scene.dimension(&src, &path)?;
    let mut scale = Vec::with_capacity(scene.bodies.len());
    for b in &mut scene.bodies {
        let own = b
            .particles_per_cell
            .as_ref()
            .map_or(1i64 << dim, |p| *p.get_ref());
        match sample_ppc {
            Some(k) => {
                let span = b.particles_per_cell.as_ref().map_or(0..0, |p| p.span());
                b.particles_per_cell = Some(toml::Spanned::new(span, i64::from(k)));
                scale.push(own as f64 / f64::from(k.max(1)));
            }
            None => scale.push(1.0),
        }
    }
    let pool = pool(0);
    let name = path.display().to_string();
    let planned = match dim {
        2 => {
            let mut b = scene.build::<2>(&src, &path, pool)?;
            crate::plan::plan(&name, &mut b.sim, ranks, threads, &scale)
        }
        _ => {
            let mut b = scene.build::<3>(&src, &path, pool)?;
            crate::plan::plan(&name, &mut b.sim, ranks, threads, &scale)
        }
    };
    planned.map_err(|e| RunError::Plan(e.to_string()))
}
