//! Studies of firn's numerical settings. A study is a named sweep of settings (dx, particles
//! per cell, kernel, transfer, CFL) over problems with known answers: every point records its
//! settings, its errors, its wall time, particle-steps, substeps and peak memory. `firn study`
//! runs one and writes `points.csv`, `points.json`, charts and heatmaps (PNG and SVG) and
//! `summary.md`.

mod chart;
pub mod convergence;
mod error;
mod fit;
mod heatmap;
mod point;
pub mod stability;

pub use chart::{Chart, FONT_PATH, Scale, Series, Style, write_chart};
pub use error::StudyError;
pub use fit::fitted_order;
pub use heatmap::{Heatmap, write_heatmap};
pub use point::{OK, Point, points_csv, read_points_csv};

use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A study's name and what it measures.
#[derive(Clone, Copy, Debug)]
pub struct StudyInfo {
    /// Name on the command line.
    pub name: &'static str,
    /// One line on what it measures.
    pub about: &'static str,
}

/// Every study, in the order `firn study --list` prints them.
pub const STUDIES: &[StudyInfo] = &[
    StudyInfo {
        name: convergence::NAME,
        about: "vibrating bar: error against dx for quadratic and cubic kernels, MLS, APIC and \
                PIC; fitted orders; error against particles per cell and CFL at one dx",
    },
    StudyInfo {
        name: stability::NAME,
        about: "where explicit MPM fails: the largest stable CFL number per transfer, kernel and \
                material (bisection on a dropped block); fixed dt, FLIP noise, particles per cell",
    },
];

/// The names of [`STUDIES`].
pub fn study_names() -> Vec<&'static str> {
    STUDIES.iter().map(|s| s.name).collect()
}

/// How to run a study.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The reduced sweep (seconds to a minute), as the tests run it.
    pub quick: bool,
    /// The worker threads of every point.
    pub pool: Arc<rayon::ThreadPool>,
}

/// A finished point, as reported while a study runs.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// Points finished, this one included.
    pub done: usize,
    /// Points of the study.
    pub total: usize,
    /// The point.
    pub point: &'a Point,
}

/// What a study produced, before it is written.
pub struct StudyReport {
    /// The study's name.
    pub study: String,
    /// Every point, in the order run.
    pub points: Vec<Point>,
    /// The one-line JSON summary for scripts (`firn study --json`).
    pub summary: String,
    /// `summary.md`.
    pub markdown: String,
    /// The x-y charts.
    pub charts: Vec<Chart>,
    /// The heatmaps.
    pub heatmaps: Vec<Heatmap>,
}

/// Runs the study called `name`, reporting each finished point to `progress`.
pub fn run_study(
    name: &str,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<StudyReport, StudyError> {
    match name {
        convergence::NAME => convergence::run(opts, progress),
        stability::NAME => stability::run(opts, progress),
        other => Err(StudyError::UnknownStudy(other.to_string())),
    }
}

/// Writes `report` into `dir` (created if missing), every file atomically: `points.csv`,
/// `points.json`, each chart and heatmap as PNG and SVG, and `summary.md`. Returns the paths
/// written.
pub fn write_outputs(report: &StudyReport, dir: &Path) -> Result<Vec<PathBuf>, StudyError> {
    std::fs::create_dir_all(dir).map_err(|source| StudyError::OutDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let csv_path = dir.join("points.csv");
    firn_io::write_atomic(&csv_path, &points_csv(&report.points, &csv_path)?)?;
    let json_path = dir.join("points.json");
    let json = serde_json::to_vec_pretty(&report.points).map_err(|source| StudyError::Json {
        path: json_path.clone(),
        source,
    })?;
    firn_io::write_atomic(&json_path, &json)?;
    let mut written = vec![csv_path, json_path];
    for chart in &report.charts {
        written.extend(write_chart(dir, chart)?);
    }
    for heatmap in &report.heatmaps {
        written.extend(write_heatmap(dir, heatmap)?);
    }
    let md = dir.join("summary.md");
    firn_io::write_atomic(&md, report.markdown.as_bytes())?;
    written.push(md);
    Ok(written)
}
