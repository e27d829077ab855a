//! The `firn` command line: run, render, info, bench, validate, study. Thin: all work lives in the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "firn",
    version,
    about = "Material Point Method simulation of snow, sand, solids and fluids"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scene file (TOML).
    scene: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Number of frames (overrides the scene's sim.frames, 0 ..= 1000000); with --resume,
    /// the frame to continue to.
    #[arg(long, value_parser = parse_frames, allow_negative_numbers = true)]
    frames: Option<u32>,
    /// Worker threads (default: all cores; under mpirun, the cores per local rank).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress display (a bar on a terminal, a line per frame in a log); the closing
    /// summary line is still printed.
    #[arg(long)]
    quiet: bool,
    /// Continue from the newest valid checkpoint in the output directory.
    #[arg(long)]
    resume: bool,
    /// Remove the frames of another scene from the output directory instead of refusing it
    /// (only files firn writes: particles_*, volume_*, preview_*, checkpoints).
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Write a checkpoint every K frames (overrides the scene; 0 = only at the end).
    #[arg(long, value_name = "K")]
    checkpoint_every: Option<u32>,
    /// Print one JSON line per frame on stdout (frame, time, substeps, rate, wall time, files).
    #[arg(long)]
    log_json: bool,
    /// Under mpirun: write each frame as one PLY part per rank plus a manifest, and each
    /// checkpoint as one part per rank, without gathering the particles (the VDB and the
    /// preview are built in parts and written whole by rank 0; `firn merge DIR` joins the PLY parts;
    /// --resume reads a part set at any rank count).
    #[arg(long)]
    parts: bool,
    /// Memory budget ("8GiB", "512 MiB", bytes): a scene whose resource plan needs more is
    /// refused before anything is allocated (default: the scene's sim.max_memory, else the
    /// memory available on this machine).
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    max_memory: Option<f64>,
}

/// `--frames`'s value, by the rule of the scene's `sim.frames`.
fn parse_frames(text: &str) -> Result<u32, String> {
    let max = firn::run::MAX_FRAMES;
    match text.trim().parse::<i64>() {
        Ok(n) if (0..=i64::from(max)).contains(&n) => Ok(n as u32),
        Ok(_) => Err(format!("a run has 0 ..= {max} frames (as sim.frames)")),
        Err(_) => Err(format!("{text:?} is not a frame count: give 0 ..= {max}")),
    }
}

/// `--max-memory`'s value.
fn parse_size(text: &str) -> Result<f64, String> {
    firn_scene::parse_bytes(text)
        .ok_or_else(|| format!("{text:?} is not a size: give bytes or a unit, e.g. 8GiB, 512MiB"))
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scene (the built-in default scene when none is given) and write frames.
    Run(RunArgs),
    /// Join the per-rank PLY parts of a `--parts` run into `particles_NNNN.ply` files,
    /// identical to a one-process run's.
    Merge {
        /// Output directory of the run.
        dir: PathBuf,
        /// Keep the parts and manifests.
        #[arg(long)]
        keep_parts: bool,
    },
    /// Turn a run's previews into one contact sheet PNG, or (--animate) an animated PNG.
    Render {
        /// Output directory of a run (holds preview_NNNN.png).
        dir: PathBuf,
        /// Frames on the sheet, evenly spaced from first to last.
        #[arg(long, default_value_t = 16)]
        count: usize,
        /// Sheet columns.
        #[arg(long, default_value_t = 4)]
        columns: u32,
        /// Width of each frame on the sheet (pixels).
        #[arg(long, default_value_t = 320)]
        width: u32,
        /// Write an animation (APNG) of every frame instead of a contact sheet.
        #[arg(long)]
        animate: bool,
        /// Frames per second of the animation.
        #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u16).range(1..))]
        fps: u16,
        /// Output file (default DIR/contact_sheet.png, or DIR/animation.png with --animate).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Validate a scene and summarise it.
    Info {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Memory budget to plan against (as `firn run --max-memory`).
        #[arg(long, value_name = "SIZE", value_parser = parse_size)]
        max_memory: Option<f64>,
    },
    /// Plan a distributed run without simulating: the partition of a scene for N ranks, its
    /// load balance, ghost blocks, peers and halo bytes per step, and the time they cost.
    Partition {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Ranks.
        #[arg(long)]
        ranks: usize,
        /// Worker threads per rank assumed for the compute time.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Sample every body with K particles per cell and scale the counts back (plans a
        /// huge scene in a fraction of its memory).
        #[arg(long, value_name = "K")]
        sample_ppc: Option<u32>,
        /// Print JSON (every rank's figures).
        #[arg(long)]
        json: bool,
    },
    /// Time a named case and print one JSON line; or, with --sweep, time a series of cases
    /// (each in its own process) and chart throughput and memory against particle count.
    Bench {
        /// Case name (fluid-131k, fluid-1m, corotated-131k, corotated-1m, ...).
        #[arg(long, required_unless_present_any = ["sweep", "versus"])]
        case: Option<String>,
        /// Run the sweep: the cases named with --cases, or fluid and fixed-corotated from 131k
        /// to 64M particles; writes sweep.csv, sweep.json and two charts into --out.
        #[arg(long, conflicts_with = "case")]
        sweep: bool,
        /// The sweep's cases, comma-separated.
        #[arg(long, value_delimiter = ',', requires = "sweep")]
        cases: Vec<String>,
        /// The sweep's output directory.
        #[arg(long, default_value = "bench-sweep", requires = "sweep")]
        out: PathBuf,
        /// Timed steps.
        #[arg(long, default_value_t = 20)]
        steps: u32,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// The MLS-MPM path: `vector` (particles in batches of 8 lanes, scattered and gathered
        /// on 8-lane vectors) or `scalar` (one particle at a time, the 4-lane reference), to
        /// time one against the other (with --scaling and --versus too).
        #[arg(long, default_value = "vector", value_parser = ["vector", "scalar"])]
        lanes: String,
        /// Under mpirun: `on` overlaps each halo exchange with the work that needs nothing
        /// from it, `off` waits for the messages first (same bits), to time one against the
        /// other.
        #[arg(long, default_value = "on", value_parser = ["on", "off"])]
        overlap: String,
        /// Time thread scaling in one process: the timed steps alternate between A and B
        /// worker threads (same bits either way); prints each one's median step time and the
        /// median of the paired ratios. `--steps` counts the pairs.
        #[arg(long, value_delimiter = ',', num_args = 1, value_name = "A,B", conflicts_with_all = ["sweep", "threads"])]
        scaling: Vec<usize>,
        /// Time cases against each other in one process: every case is built, then the timed
        /// steps go round them, one step of each per round in a turning order; prints each
        /// one's median step time and the median of its per-round throughput over the first
        /// case's. `--steps` counts the rounds.
        #[arg(long, value_delimiter = ',', num_args = 1, value_name = "A,B,...", conflicts_with_all = ["case", "sweep", "scaling"])]
        versus: Vec<String>,
        /// Print JSON (the only format; accepted for scripts).
        #[arg(long)]
        json: bool,
    },
    /// Run verification cases against analytic and published references.
    Validate {
        /// Cases to run, by name; every case when none is named or with --all.
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(firn::validate::CASES))]
        cases: Vec<String>,
        /// Run every case.
        #[arg(long)]
        all: bool,
        /// Print JSON lines.
        #[arg(long)]
        json: bool,
        /// Worker threads (default: all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Run a study of numerical settings on problems with known answers and write its points
    /// (CSV, JSON), charts (PNG, SVG) and summary.md; or, as `firn study advise SCENE
    /// --tolerance 2%`, propose the cheapest settings a study measured to meet a tolerance.
    Study(StudyArgs),
}

/// `firn study`.
#[derive(clap::Args)]
struct StudyArgs {
    /// Study to run (see --list), or `advise` to propose settings for SCENE.
    #[arg(required_unless_present = "list",
          value_parser = clap::builder::PossibleValuesParser::new(study_commands()))]
    name: Option<String>,
    /// With `advise`: the scene to propose settings for.
    #[arg(required_if_eq("name", "advise"))]
    scene: Option<PathBuf>,
    /// With `advise`: the largest acceptable error, a percentage (`2%`) or a fraction (`0.02`).
    #[arg(long, value_parser = parse_tolerance, required_if_eq("name", "advise"))]
    tolerance: Option<f64>,
    /// With `advise`: a `firn study pareto` output directory to take the evidence from
    /// (default: the study committed with firn).
    #[arg(long, value_name = "DIR")]
    from: Option<PathBuf>,
    /// List the studies and exit.
    #[arg(long)]
    list: bool,
    /// The reduced sweep (seconds to a minute).
    #[arg(long)]
    quick: bool,
    /// Output directory (default: study_NAME); with `advise`, the adjusted scene file
    /// (default: SCENE with the extension `.advised.toml`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Print one JSON summary line on stdout (for convergence, the fitted orders).
    #[arg(long)]
    json: bool,
}

/// The names `firn study` takes: every study, and `advise`.
fn study_commands() -> Vec<&'static str> {
    let mut names = firn::study::study_names();
    names.push("advise");
    names
}

/// A tolerance: `2%` or `0.02`, a positive finite fraction.
fn parse_tolerance(text: &str) -> Result<f64, String> {
    let (number, scale) = match text.trim().strip_suffix('%') {
        Some(n) => (n, 0.01),
        None => (text.trim(), 1.0),
    };
    let x: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number or a percentage"))?;
    let t = x * scale;
    if t > 0.0 && t.is_finite() {
        Ok(t)
    } else {
        Err(format!("`{text}`: the tolerance must be positive"))
    }
}

/// A report as one JSON line, or the error.
fn print_json<R: serde::Serialize, E: std::fmt::Display>(result: Result<R, E>) -> ExitCode {
    match result {
        Ok(r) => {
            println!("{}", serde_json::to_string(&r).unwrap_or_default());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `firn bench --lanes`'s value (clap accepts only `vector` and `scalar`).
fn lanes_of(lanes: &str) -> firn_sim::Lanes {
    if lanes == "scalar" {
        firn_sim::Lanes::Scalar
    } else {
        firn_sim::Lanes::Vector
    }
}

/// The communicator of a distributed run (`None` in one process), or the exit status of a
/// launch that must not go on (the error is printed).
fn world() -> Result<Option<Box<dyn firn::mpi::Comm>>, ExitCode> {
    firn::launch::world().map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // No subcommand is `firn run` with every flag at its clap default (one source of defaults).
    let command = match cli.command {
        Some(c) => c,
        None => match Cli::parse_from(["firn", "run"]).command {
            Some(c) => c,
            None => unreachable!("`firn run` parses to the run subcommand"),
        },
    };
    // Every subcommand that starts worker threads: refuse a count that would swamp the machine.
    let threads = match &command {
        Command::Run(a) => Some(a.threads),
        Command::Bench { threads, .. }
        | Command::Validate { threads, .. }
        | Command::Study(StudyArgs { threads, .. }) => Some(*threads),
        _ => None,
    };
    if let Some(Err(e)) = threads.map(firn::run::check_threads) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    match command {
        Command::Run(a) => {
            // Under mpirun: one rank of a distributed run (rank 0 writes and reports).
            let comm = match world() {
                Ok(c) => c,
                Err(code) => return code,
            };
            let rank = comm.as_ref().map_or(0, |c| c.rank());
            let opts = firn::run::RunOptions {
                scene: a.scene,
                out: a.out.clone(),
                frames: a.frames,
                threads: firn::mpi::launcher::threads_per_rank(a.threads),
                quiet: a.quiet,
                resume: a.resume,
                checkpoint_every: a.checkpoint_every,
                log_json: a.log_json,
                parts: a.parts,
                max_memory: a.max_memory,
                force: a.force,
                started: std::time::Instant::now(),
            };
            match firn::run::run_with(&opts, comm) {
                Ok(s) => {
                    if rank == 0 {
                        eprintln!(
                            "wrote {} frames of {} particles to {} ({} steps, {:.2}M particle-steps/s)",
                            s.frames_written,
                            s.particles,
                            a.out.display(),
                            s.steps,
                            s.particle_steps_per_s / 1e6
                        );
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    if rank == 0 {
                        eprintln!("error: {e}");
                    }
                    ExitCode::FAILURE
                }
            }
        }
        Command::Merge { dir, keep_parts } => match firn::parts::merge(&dir, keep_parts) {
            Ok(s) => {
                eprintln!("merged {} frames into {}", s.frames.len(), dir.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Render {
            dir,
            count,
            columns,
            width,
            animate,
            fps,
            out,
        } => {
            let name = if animate {
                "animation.png"
            } else {
                "contact_sheet.png"
            };
            let out = out.unwrap_or_else(|| dir.join(name));
            let done = if animate {
                firn::render::animate(&dir, &out, fps)
            } else {
                firn::render::render(&dir, &out, count, columns, width)
            };
            match done {
                Ok(n) => {
                    eprintln!("wrote {} ({n} frames)", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Info {
            scene,
            json,
            max_memory,
        } => match firn::run::info(&scene, max_memory) {
            Ok(info) => {
                if json {
                    println!("{}", serde_json::to_string(&info).unwrap_or_default());
                } else {
                    println!("{info}");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Partition {
            scene,
            ranks,
            threads,
            sample_ppc,
            json,
        } => match firn::run::partition(&scene, ranks, threads, sample_ppc) {
            Ok(p) => {
                if json {
                    println!("{}", serde_json::to_string(&p).unwrap_or_default());
                } else {
                    print!("{p}");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Bench {
            sweep: true,
            cases,
            out,
            steps,
            threads,
            ..
        } => {
            let cases: Vec<String> = if cases.is_empty() {
                firn::sweep::SWEEP_CASES
                    .iter()
                    .map(|s| s.to_string())
                    .collect()
            } else {
                cases
            };
            if let Some(bad) = cases
                .iter()
                .find(|c| !firn::bench::CASES.contains(&c.as_str()))
            {
                eprintln!(
                    "error: unknown bench case `{bad}` in --cases; known cases: {}",
                    firn::bench::CASES.join(", ")
                );
                return ExitCode::from(2);
            }
            let exe = match std::env::current_exe() {
                Ok(e) => e,
                Err(e) => {
                    eprintln!("error: cannot find the firn executable to run the cases: {e}");
                    return ExitCode::FAILURE;
                }
            };
            let done = |r: &firn::bench::BenchReport| {
                eprintln!(
                    "{}: {:.2}M particle-steps/s, {:.0} bytes/particle",
                    r.case,
                    r.particle_steps_per_s / 1e6,
                    firn::sweep::bytes_per_particle(r)
                )
            };
            match firn::sweep::run_sweep(&exe, &cases, steps, threads, &out, done) {
                Ok(_) => {
                    println!("wrote {}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Bench {
            steps,
            threads,
            lanes,
            versus,
            ..
        } if !versus.is_empty() => {
            if versus.len() < 2 {
                eprintln!("error: --versus takes two or more cases, as `snow-1m,sand-1m`");
                return ExitCode::from(2);
            }
            print_json(firn::versus::run_versus(
                &versus,
                steps,
                threads,
                lanes_of(&lanes),
            ))
        }
        Command::Bench {
            case: Some(case),
            steps,
            lanes,
            scaling,
            ..
        } if !scaling.is_empty() => {
            let [a, b] = scaling[..] else {
                eprintln!("error: --scaling takes two thread counts, as `1,2`");
                return ExitCode::from(2);
            };
            if let Some(Err(e)) = [a, b]
                .map(firn::run::check_threads)
                .into_iter()
                .find(Result::is_err)
            {
                eprintln!("error: --scaling: {e}");
                return ExitCode::from(2);
            }
            print_json(firn::scaling::run_scaling(
                &case,
                steps,
                [a, b],
                lanes_of(&lanes),
            ))
        }
        Command::Bench {
            case,
            steps,
            threads,
            lanes,
            overlap,
            ..
        } => {
            let knobs = firn::bench::Knobs {
                lanes: lanes_of(&lanes),
                overlap: overlap == "on",
            };
            let case = case.unwrap_or_default();
            // Under mpirun: every rank times its part; rank 0 prints the whole job's line.
            let comm = match world() {
                Ok(c) => c,
                Err(code) => return code,
            };
            let rank = comm.as_ref().map_or(0, |c| c.rank());
            let threads = firn::mpi::launcher::threads_per_rank(threads);
            match firn::bench::run_case_with(&case, steps, threads, knobs, comm) {
                Ok(r) => {
                    if rank == 0 {
                        println!("{}", serde_json::to_string(&r).unwrap_or_default());
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Validate {
            cases,
            all,
            json,
            threads,
        } => {
            let pool = firn::run::pool(threads);
            let names: Vec<String> = if cases.is_empty() || all {
                firn::validate::CASES
                    .iter()
                    .map(|s| s.to_string())
                    .collect()
            } else {
                cases
            };
            let (mut passed, mut failed) = (0, 0);
            let count = names.len();
            for name in names {
                match firn::validate::run_case(&name, pool.clone()) {
                    Ok(r) => {
                        if r.pass {
                            passed += 1;
                        } else {
                            failed += 1;
                        }
                        if json {
                            println!("{}", serde_json::to_string(&r).unwrap_or_default());
                        } else {
                            println!("{r}");
                        }
                    }
                    Err(e) => {
                        failed += 1;
                        eprintln!("error: {name}: {e}");
                    }
                }
            }
            if count > 1 {
                // JSON lines on stdout stay one report each: the closing count goes to stderr.
                let summary = format!("{passed} passed, {failed} failed");
                if json {
                    eprintln!("{summary}");
                } else {
                    println!("{summary}");
                }
            }
            if failed == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Command::Study(a) => study(a),
    }
}

/// `firn study advise`: prints the advice (or its JSON line) and writes the adjusted scene.
fn advise(a: &StudyArgs) -> ExitCode {
    let (Some(scene), Some(tolerance)) = (&a.scene, a.tolerance) else {
        eprintln!("error: `firn study advise` needs SCENE and --tolerance");
        return ExitCode::from(2);
    };
    match firn::advise::advise_scene(scene, tolerance, a.from.as_deref(), a.out.as_deref()) {
        Ok(advice) => {
            if a.json {
                match serde_json::to_string(&advice) {
                    Ok(line) => println!("{line}"),
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            } else {
                println!("{advice}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `firn study`.
fn study(a: StudyArgs) -> ExitCode {
    if a.name.as_deref() == Some("advise") && !a.list {
        return advise(&a);
    }
    if a.scene.is_some() || a.tolerance.is_some() || a.from.is_some() {
        eprintln!("error: SCENE, --tolerance and --from belong to `firn study advise`");
        return ExitCode::from(2);
    }
    let StudyArgs {
        name,
        list,
        quick,
        out,
        threads,
        json,
        ..
    } = a;
    let name = match name {
        Some(n) if !list => n,
        _ => {
            for s in firn::study::STUDIES {
                println!("{:<12} {}", s.name, s.about);
            }
            return ExitCode::SUCCESS;
        }
    };
    let out = out.unwrap_or_else(|| PathBuf::from(format!("study_{name}")));
    match firn::study::run_and_write(&name, quick, &out, threads) {
        Ok((report, files)) => {
            if json {
                println!("{}", report.summary);
            }
            eprintln!(
                "wrote {} points of study {name} to {} ({} files)",
                report.points.len(),
                out.display(),
                files.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
