//! One point of a study: its settings, what it measured and what it cost.

use serde::{Deserialize, Serialize};

/// A run of one problem at one set of numerical settings. A flat record: the same fields are
/// the columns of `points.csv` and the keys of `points.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// The study that ran it.
    pub study: String,
    /// The problem (e.g. `vibrating-bar`).
    pub problem: String,
    /// Which setting this point's series varies (`dx`, `ppc`, `cfl`).
    pub sweep: String,
    /// Grid spacing (m).
    pub dx: f64,
    /// Cells across the problem's length scale (the bar's length over dx).
    pub cells: f64,
    /// Particles per cell.
    pub ppc: u32,
    /// Interpolation kernel (`quadratic`, `cubic`).
    pub kernel: String,
    /// Transfer scheme (`mls`, `apic`, `pic`).
    pub transfer: String,
    /// CFL number of the adaptive time step.
    pub cfl: f64,
    /// Relative error of the period of the first mode; empty if it could not be measured.
    pub period_error: Option<f64>,
    /// Relative error of the amplitude of the first mode.
    pub amplitude_error: Option<f64>,
    /// RMS error of the centre-of-mass velocity history, relative to its amplitude.
    pub history_error: Option<f64>,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// Particles.
    pub particles: u64,
    /// Time steps (substeps) taken.
    pub substeps: u64,
    /// Particles times steps: the work of the run.
    pub particle_steps: u64,
    /// Largest heap footprint of the simulation during the run (bytes).
    pub peak_memory_bytes: u64,
}

impl Point {
    /// The settings in words, for messages and progress lines.
    pub fn settings(&self) -> String {
        settings_text(self.dx, self.ppc, &self.kernel, &self.transfer, self.cfl)
    }
}

/// Settings in words: `dx 0.25 m, 4 ppc, quadratic, mls, cfl 0.5`.
pub(crate) fn settings_text(dx: f64, ppc: u32, kernel: &str, transfer: &str, cfl: f64) -> String {
    format!("dx {dx} m, {ppc} ppc, {kernel}, {transfer}, cfl {cfl}")
}

/// The `f64` whose shortest decimal is the `f32`'s (`0.1f32` becomes `0.1`, not
/// `0.10000000149011612`), so the files show the settings as they were given.
pub(crate) fn wide(x: firn_math::Real) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// `Some(x)` for a finite `x`, `None` otherwise (so the CSV and JSON agree: JSON has no NaN).
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}
