//! `firn bench --sweep`: throughput and memory against particle count.
//!
//! Each case runs in its own `firn bench --case` process, because peak resident memory is a
//! per-process figure: a case run after a larger one in the same process would report the
//! larger one's peak. The reports are written to `DIR/sweep.csv` and `DIR/sweep.json`, and
//! charted as `sweep_throughput.{png,svg}` (particle-steps/s against particles) and
//! `sweep_memory.{png,svg}` (peak resident bytes per particle against particles).

use crate::bench::BenchReport;
use firn_study::{Chart, Scale, Series, Style, write_chart};
use plotters::prelude::{RGBColor, SeriesLabelPosition};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The cases `firn bench --sweep` runs when none are named: the fluid and fixed-corotated
/// cubes from 131k to 64M particles (dx = 1/64 to 1/512).
pub const SWEEP_CASES: &[&str] = &[
    "fluid-131k",
    "fluid-1m",
    "fluid-8m",
    "fluid-64m",
    "corotated-131k",
    "corotated-1m",
    "corotated-8m",
];

/// Why a sweep stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// The bench process could not be started.
    #[error("could not start `{exe}` for case {case}: {source}")]
    Spawn {
        /// The executable.
        exe: PathBuf,
        /// The case.
        case: String,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A case exited with an error.
    #[error("case {case} failed ({status}): {stderr}")]
    Case {
        /// The case.
        case: String,
        /// Its exit status.
        status: std::process::ExitStatus,
        /// The last line it wrote to stderr.
        stderr: String,
    },
    /// A case printed no report line.
    #[error("case {case} printed no JSON report (stdout: {stdout:?})")]
    Report {
        /// The case.
        case: String,
        /// What it printed.
        stdout: String,
    },
    /// An output file could not be written.
    #[error("could not write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: firn_io::IoError,
    },
    /// The output directory could not be created.
    #[error("could not create {path}: {source}")]
    Dir {
        /// The directory.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A chart could not be drawn.
    #[error(transparent)]
    Chart(#[from] firn_study::StudyError),
}

/// Run `cases` one process each (`exe bench --case C --steps STEPS --threads THREADS`),
/// calling `done` after each, and write the table and charts into `out` (created if missing).
pub fn run_sweep(
    exe: &Path,
    cases: &[String],
    steps: u32,
    threads: usize,
    out: &Path,
    mut done: impl FnMut(&BenchReport),
) -> Result<Vec<BenchReport>, SweepError> {
    let mut reports = Vec::with_capacity(cases.len());
    for case in cases {
        let run = Command::new(exe)
            .args(["bench", "--case", case, "--steps", &steps.to_string()])
            .args(["--threads", &threads.to_string()])
            .output()
            .map_err(|source| SweepError::Spawn {
                exe: exe.to_path_buf(),
                case: case.clone(),
                source,
            })?;
        let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
        if !run.status.success() {
            let stderr = String::from_utf8_lossy(&run.stderr);
            return Err(SweepError::Case {
                case: case.clone(),
                status: run.status,
                stderr: stderr.lines().last().unwrap_or("").to_string(),
            });
        }
        let report = stdout
            .lines()
            .rev()
            .find_map(|l| serde_json::from_str::<BenchReport>(l).ok())
            .ok_or_else(|| SweepError::Report {
                case: case.clone(),
                stdout: stdout.clone(),
            })?;
        done(&report);
        reports.push(report);
    }
    write_sweep(out, &reports)?;
    Ok(reports)
}

/// Peak resident bytes per particle of a report.
pub fn bytes_per_particle(r: &BenchReport) -> f64 {
    r.peak_rss_bytes as f64 / r.particles.max(1) as f64
}

/// The CSV table of a sweep: one row per case.
pub fn sweep_csv(reports: &[BenchReport]) -> String {
    let mut s = String::from(
        "case,material,particles,dx,active_blocks,threads,start_s,ms_per_step,\
         particle_steps_per_s,peak_rss_bytes,sim_heap_bytes,bytes_per_particle\n",
    );
    for r in reports {
        s.push_str(&format!(
            "{},{},{},{},{},{},{:.2},{:.3},{:.0},{},{},{:.1}\n",
            r.case,
            r.material,
            r.particles,
            r.dx,
            r.active_blocks,
            r.threads,
            r.start_s,
            r.ms_per_step,
            r.particle_steps_per_s,
            r.peak_rss_bytes,
            r.sim_heap_bytes,
            bytes_per_particle(r)
        ));
    }
    s
}

fn write(path: PathBuf, bytes: &[u8]) -> Result<(), SweepError> {
    firn_io::write_atomic(&path, bytes).map_err(|source| SweepError::Write { path, source })
}

/// Write `sweep.csv`, `sweep.json` and the two charts of `reports` into `out`.
pub fn write_sweep(out: &Path, reports: &[BenchReport]) -> Result<(), SweepError> {
    std::fs::create_dir_all(out).map_err(|source| SweepError::Dir {
        path: out.to_path_buf(),
        source,
    })?;
    write(out.join("sweep.csv"), sweep_csv(reports).as_bytes())?;
    let json = serde_json::to_vec_pretty(reports).unwrap_or_default();
    write(out.join("sweep.json"), &json)?;
    let mut materials: Vec<&str> = reports.iter().map(|r| r.material.as_str()).collect();
    materials.dedup();
    let series = |y: &dyn Fn(&BenchReport) -> f64| -> Vec<Series> {
        materials
            .iter()
            .enumerate()
            .map(|(k, m)| Series {
                label: m.to_string(),
                points: reports
                    .iter()
                    .filter(|r| r.material == *m)
                    .map(|r| (r.particles as f64, y(r)))
                    .collect(),
                colour: PALETTE[k % PALETTE.len()],
                style: Style::Line,
                labels: Vec::new(),
            })
            .collect()
    };
    let threads = reports.first().map_or(0, |r| r.threads);
    write_chart(
        out,
        &Chart {
            stem: "sweep_throughput".into(),
            title: format!("Throughput against particle count ({threads} threads)"),
            x_desc: "particles".into(),
            y_desc: "particle-steps/s (millions)".into(),
            x_scale: Scale::Log,
            y_scale: Scale::Linear,
            series: series(&|r| r.particle_steps_per_s / 1e6),
            legend: SeriesLabelPosition::LowerLeft,
        },
    )?;
    write_chart(
        out,
        &Chart {
            stem: "sweep_memory".into(),
            title: "Peak resident memory per particle".into(),
            x_desc: "particles".into(),
            y_desc: "peak RSS / particles (bytes)".into(),
            x_scale: Scale::Log,
            y_scale: Scale::Linear,
            series: series(&bytes_per_particle),
            legend: SeriesLabelPosition::UpperRight,
        },
    )?;
    Ok(())
}

/// Series colours: blue, orange, green, purple.
const PALETTE: [RGBColor; 4] = [
    RGBColor(30, 100, 220),
    RGBColor(230, 120, 20),
    RGBColor(40, 160, 60),
    RGBColor(150, 60, 200),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn report(case: &str, material: &str, particles: usize, rate: f64, rss: u64) -> BenchReport {
        BenchReport {
            case: case.into(),
            dim: 3,
            material: material.into(),
            particles,
            dx: 0.01,
            active_blocks: 10,
            threads: 2,
            steps: 3,
            start_s: 0.5,
            ms_per_step: particles as f64 / rate * 1e3,
            particle_steps_per_s: rate,
            peak_rss_bytes: rss,
            sim_heap_bytes: rss as usize / 2,
            ranks: 1,
            per_rank: None,
            imbalance: 1.0,
        }
    }

    #[test]
    fn a_sweep_writes_its_table_and_both_charts() {
        let scratch = tempfile::Builder::new()
            .prefix("firn-sweep-")
            .tempdir()
            .unwrap();
        let dir = scratch.path().join("sweep");
        let reports = vec![
            report("fluid-131k", "fluid", 131_072, 1.2e7, 25 << 20),
            report("fluid-1m", "fluid", 1 << 20, 1.1e7, 180 << 20),
            report("corotated-1m", "fixed-corotated", 1 << 20, 9e6, 280 << 20),
        ];
        write_sweep(&dir, &reports).unwrap();
        let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
        assert_eq!(csv.lines().count(), 4);
        let row: Vec<&str> = csv.lines().nth(2).unwrap().split(',').collect();
        assert_eq!(row[0], "fluid-1m");
        assert_eq!(row[6], "0.50", "{csv}");
        assert_eq!(row[11], "180.0", "{csv}");
        for stem in ["sweep_throughput", "sweep_memory"] {
            for ext in ["png", "svg"] {
                let f = dir.join(format!("{stem}.{ext}"));
                assert!(
                    std::fs::metadata(&f).unwrap().len() > 1000,
                    "{}",
                    f.display()
                );
            }
        }
        let back: Vec<BenchReport> =
            serde_json::from_slice(&std::fs::read(dir.join("sweep.json")).unwrap()).unwrap();
        assert_eq!(back, reports);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
