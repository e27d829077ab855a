//! `firn info`: a scene's resource plan and its build, summarised for a person or a script.

use crate::run::{RunError, load_scene, override_scene, pool};
use firn_scene::BuiltScene;
use std::path::Path;

/// What `firn info` reports about a scene.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneInfo {
    /// Scene file.
    pub scene: String,
    /// Dimension.
    pub dim: usize,
    /// Bodies: (name, model, particles).
    pub bodies: Vec<(String, String, usize)>,
    /// Total particles.
    pub particles: usize,
    /// Active grid blocks of the initial state.
    pub active_blocks: usize,
    /// Measured memory of particles, grid and scratch after the build (bytes).
    pub estimated_bytes: usize,
    /// Stable time step of the initial state (s).
    pub stable_dt: f64,
    /// Fastest wave speed (m/s).
    pub wave_speed: f32,
    /// Frames and fps.
    pub frames: u32,
    /// Frames per second.
    pub fps: f64,
    /// The resource plan made from the scene before building it.
    pub plan: firn_scene::ResourcePlan,
    /// The run's wall time, estimated from a few timed steps of the built scene.
    pub estimate: Option<Estimate>,
    /// The error the committed `pareto` study expects of each body it covers, at the scene's
    /// settings: `(body, problem, measure, relative error)`.
    pub expected_errors: Vec<(String, String, String, f64)>,
}

/// The wall time of a whole run, estimated by timing a few steps of the scene as built: the
/// least number of steps of the plan times the particles at the end of the run, at the
/// throughput measured on this machine. A lower bound, roughly: the run may take more steps
/// (material faster than its wave speed) and its particles spread over more blocks.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Estimate {
    /// Worker threads the steps were timed on (a run's default: one per core).
    pub threads: usize,
    /// Steps timed (after one untimed warm-up step).
    pub steps: u32,
    /// Particle-steps per second measured.
    pub particle_steps_per_s: f64,
    /// Estimated wall time of the simulation (s), output writing not included.
    pub wall_s: f64,
}

/// Most steps [`estimate`] times, and the wall time it stops after (s).
const ESTIMATE_STEPS: u32 = 10;
const ESTIMATE_WALL_S: f64 = 0.2;

/// Time up to [`ESTIMATE_STEPS`] steps of `sim` (after a warm-up step), stopping early after
/// [`ESTIMATE_WALL_S`]; `None` without particles or when a step fails.
fn estimate<const D: usize>(
    sim: &mut firn_sim::Simulation<D>,
    plan: &firn_scene::ResourcePlan,
    threads: usize,
) -> Option<Estimate> {
    let particles = sim.num_particles();
    if particles == 0 || plan.particle_steps <= 0.0 {
        return None;
    }
    let dt = sim.stable_dt().min(plan.max_dt);
    sim.step(dt).ok()?;
    let start = std::time::Instant::now();
    let mut steps = 0;
    while steps < ESTIMATE_STEPS && (steps == 0 || start.elapsed().as_secs_f64() < ESTIMATE_WALL_S)
    {
        let dt = sim.stable_dt().min(plan.max_dt);
        sim.step(dt).ok()?;
        steps += 1;
    }
    let rate = f64::from(steps) * particles as f64 / start.elapsed().as_secs_f64().max(1e-9);
    Some(Estimate {
        threads,
        steps,
        particle_steps_per_s: rate,
        wall_s: plan.particle_steps / rate,
    })
}

impl std::fmt::Display for SceneInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use firn_math::{Approx, Num};
        use firn_scene::fmt_bytes;
        let p = &self.plan;
        writeln!(f, "scene         {}", self.scene)?;
        writeln!(f, "dimension     {}", self.dim)?;
        for ((name, model, n), u) in self.bodies.iter().zip(&p.bodies) {
            write!(f, "body          {name}: {model}, {n} particles")?;
            if u.emitted > 0.0 {
                write!(f, " + about {} emitted", Approx(u.emitted))?;
            }
            writeln!(f)?;
        }
        for (k, e) in p.emitters.iter().enumerate() {
            let unit = if self.dim == 2 { "m^2/s" } else { "m^3/s" };
            write!(
                f,
                "emitter {k:<5} fills `{}`: {} {unit} from {} s to ",
                e.body,
                Approx(e.flow),
                Num(e.start)
            )?;
            if e.stop.is_finite() && e.stop <= p.duration {
                write!(f, "{} s", Num(e.stop))?;
            } else {
                write!(f, "the end of the run ({} s)", Num(e.end))?;
            }
            writeln!(
                f,
                ", about {} particles ({})",
                Approx(e.particles),
                fmt_bytes(e.bytes)
            )?;
        }
        if p.emitters.is_empty() {
            writeln!(f, "particles     {}", self.particles)?;
        } else {
            let end = p.emitters.iter().map(|e| e.end).fold(0.0, f64::max);
            writeln!(
                f,
                "particles     {} now, about {} once the emitters stop at {} s",
                self.particles,
                Approx(p.particles),
                Num(end)
            )?;
        }
        writeln!(f, "active blocks {}", self.active_blocks)?;
        writeln!(
            f,
            "memory        {} now; planned for the whole run {} of {} ({})",
            fmt_bytes(self.estimated_bytes as f64),
            fmt_bytes(p.total_bytes),
            p.budget_bytes.map_or("no limit".to_string(), |b| format!(
                "{} {}",
                fmt_bytes(b),
                match p.budget_source {
                    firn_scene::BudgetSource::Scene => "allowed (sim.max_memory)",
                    _ => "available",
                }
            )),
            p.breakdown()
        )?;
        writeln!(
            f,
            "wave speed    {} m/s",
            Approx(f64::from(self.wave_speed))
        )?;
        match p.fixed_dt {
            Some(dt) => writeln!(f, "time step     fixed dt {} s", Num(dt))?,
            None => writeln!(
                f,
                "time step     adaptive, stable dt {} s now",
                Approx(self.stable_dt)
            )?,
        }
        writeln!(
            f,
            "steps         at least {} ({} particle-steps) for {} s simulated; limit {}",
            Approx(p.min_steps),
            Approx(p.particle_steps),
            Approx(p.duration),
            Approx(p.max_steps)
        )?;
        if let Some(e) = &self.estimate {
            writeln!(
                f,
                "run time      at least about {} on {} threads ({}M particle-steps/s measured \
                 over {} steps of this scene; output writing not counted)",
                crate::progress::clock(std::time::Duration::from_secs_f64(e.wall_s.min(1e9))),
                e.threads,
                Approx(e.particle_steps_per_s / 1e6),
                e.steps
            )?;
        }
        for (body, problem, measure, e) in &self.expected_errors {
            writeln!(
                f,
                "accuracy      {body}: expected {measure} error {:.2}% (like the {problem} of \
                 `firn study pareto`, at this body's cells, particles per cell and scheme)",
                100.0 * e
            )?;
            let caveat = firn_study::pareto::PROBLEMS
                .iter()
                .find(|p| p.name == problem && !p.caveat.is_empty());
            if let Some(p) = caveat {
                writeln!(f, "              {}", p.caveat)?;
            }
        }
        for w in p.warnings() {
            writeln!(f, "warning       {w}")?;
        }
        write!(f, "frames        {} at {} fps", self.frames, Num(self.fps))
    }
}

/// Validate a scene file and summarise it (`firn info`): its resource plan (refused over
/// the memory budget `max_memory`, bytes, or the scene's, or the machine's), then the build.
pub fn info(path: &Path, max_memory: Option<f64>) -> Result<SceneInfo, RunError> {
    let (mut scene, src, path) = load_scene(Some(path))?;
    override_scene(&mut scene, None, max_memory)?;
    // The threads a run takes by default: the estimate times its steps on them.
    let pool = pool(0);
    let threads = pool.current_num_threads();
    match scene.dimension(&src, &path)? {
        2 => {
            let plan = scene.plan::<2>(&src, &path)?;
            let b = scene.build::<2>(&src, &path, pool)?;
            Ok(info_built(b, &path, plan, threads))
        }
        _ => {
            let plan = scene.plan::<3>(&src, &path)?;
            let b = scene.build::<3>(&src, &path, pool)?;
            Ok(info_built(b, &path, plan, threads))
        }
    }
}

fn info_built<const D: usize>(
    mut b: BuiltScene<D>,
    path: &Path,
    plan: firn_scene::ResourcePlan,
    threads: usize,
) -> SceneInfo {
    let blocks = b.sim.bin();
    let tile_bytes = b.sim.config().transfer.channels(D).count() * firn_grid::nodes_per_tile(D) * 4;
    let particle_blocks: usize = b
        .sim
        .bodies()
        .iter()
        .map(|x| x.particle_blocks().len())
        .sum();
    SceneInfo {
        scene: path.display().to_string(),
        dim: D,
        bodies: b
            .sim
            .bodies()
            .iter()
            .map(|x| (x.name().to_string(), x.model_name().to_string(), x.len()))
            .collect(),
        particles: b.sim.num_particles(),
        active_blocks: blocks,
        estimated_bytes: b.sim.heap_bytes()
            + firn_sim::waves::tiles_held(particle_blocks, threads) * tile_bytes,
        stable_dt: b.sim.stable_dt(),
        wave_speed: b.sim.wave_speed(),
        frames: b.frames,
        fps: b.fps,
        estimate: estimate(&mut b.sim, &plan, threads),
        expected_errors: crate::advise::expected_errors(&plan),
        plan,
    }
}
