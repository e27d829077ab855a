//! One point of a study: its settings, what it measured and what it cost, and its CSV form.

use crate::StudyError;
use firn_validate::{Numerics, RunCost};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A run of one problem at one set of numerical settings. The settings and costs are the same
/// fields for every study; the errors are named per problem (`period`, `runout`, ...). In
/// `points.json` the errors are a map; in `points.csv` each error is a column `NAME_error`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// The study that ran it.
    pub study: String,
    /// The problem (e.g. `vibrating-bar`).
    pub problem: String,
    /// Which setting this point's series varies (`dx`, `ppc`, `cfl`, ...).
    pub sweep: String,
    /// The material model (`fixed-corotated`, `sand`, ...).
    pub material: String,
    /// Grid spacing (m).
    pub dx: f64,
    /// Cells across the problem's length scale (the bar's length, the column's height, ...).
    pub cells: f64,
    /// Particles per cell.
    pub ppc: u32,
    /// Interpolation kernel (`quadratic`, `cubic`).
    pub kernel: String,
    /// Transfer scheme (`mls`, `apic`, `pic`, `flip`; a study may add FLIP's fraction to the
    /// name, e.g. `flip-1`, where it compares fractions).
    pub transfer: String,
    /// FLIP's fraction of a FLIP run (0 = PIC, 1 = pure FLIP); none for the other transfers
    /// (and in files written before the column existed).
    #[serde(default)]
    pub flip_alpha: Option<f64>,
    /// CFL number of the adaptive time step.
    pub cfl: f64,
    /// The measured errors by name, each relative to the problem's reference unless its
    /// problem says otherwise; an error that could not be measured is absent.
    pub errors: BTreeMap<String, f64>,
    /// `ok`, or what ended the run early (the guard's message, an energy growth, ...).
    pub outcome: String,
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

/// The outcome of a run that completed.
pub const OK: &str = "ok";

impl Point {
    /// The settings in words, for messages and progress lines.
    pub fn settings(&self) -> String {
        settings_text(self.dx, self.ppc, &self.kernel, &self.transfer, self.cfl)
    }

    /// The error called `name`, if it was measured.
    pub fn error(&self, name: &str) -> Option<f64> {
        self.errors.get(name).copied()
    }

    /// Whether the run completed.
    pub fn completed(&self) -> bool {
        self.outcome == OK
    }
}

/// One run of a problem at its settings, before it has run: what every point of it records.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Run<'a> {
    /// The study.
    pub study: &'a str,
    /// The problem.
    pub problem: &'a str,
    /// The setting its series varies.
    pub sweep: &'a str,
    /// The material model.
    pub material: &'a str,
    /// The numerical settings.
    pub num: Numerics,
    /// Cells across the problem's length scale.
    pub cells: f64,
}

impl Run<'_> {
    /// The settings in words.
    pub fn settings(&self) -> String {
        let n = &self.num;
        settings_text(
            wide(n.dx),
            n.ppc,
            &n.kernel.to_string(),
            &n.transfer.to_string(),
            wide(n.cfl),
        )
    }

    /// The failure of this run's simulation, as a study error.
    pub fn failed(&self, source: firn_validate::ValidateError) -> StudyError {
        StudyError::Point {
            problem: self.problem.into(),
            settings: self.settings(),
            source: Box::new(source),
        }
    }

    /// The point of this run, which measured `errors`, ended with `outcome`, took `wall_s`
    /// and cost `cost`.
    pub fn point(
        &self,
        errors: BTreeMap<String, f64>,
        outcome: &str,
        wall_s: f64,
        cost: RunCost,
    ) -> Point {
        let n = &self.num;
        Point {
            study: self.study.into(),
            problem: self.problem.into(),
            sweep: self.sweep.into(),
            material: self.material.into(),
            dx: wide(n.dx),
            cells: self.cells,
            ppc: n.ppc,
            kernel: n.kernel.to_string(),
            transfer: n.transfer.to_string(),
            flip_alpha: flip_alpha(n.transfer),
            cfl: wide(n.cfl),
            errors,
            outcome: outcome.into(),
            wall_s,
            particles: cost.particles as u64,
            substeps: cost.steps,
            particle_steps: cost.particles as u64 * cost.steps,
            peak_memory_bytes: cost.heap_bytes as u64,
        }
    }
}

/// Settings in words: `dx 0.25 m, 4 ppc, quadratic, mls, cfl 0.5`.
pub(crate) fn settings_text(dx: f64, ppc: u32, kernel: &str, transfer: &str, cfl: f64) -> String {
    format!("dx {dx} m, {ppc} ppc, {kernel}, {transfer}, cfl {cfl}")
}

/// FLIP's fraction of `transfer`, as written in the points; none unless it is FLIP.
pub(crate) fn flip_alpha(transfer: firn_sim::Transfer) -> Option<f64> {
    match transfer {
        firn_sim::Transfer::Flip { alpha } => Some(wide(alpha)),
        _ => None,
    }
}

/// The `f64` whose shortest decimal is the `f32`'s (`0.1f32` becomes `0.1`, not
/// `0.10000000149011612`), so the files show the settings as they were given.
pub(crate) fn wide(x: firn_math::Real) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// The finite errors of `named`, as a point's error map (JSON has no NaN; an error that is not
/// finite was not measured).
pub(crate) fn errors<const N: usize>(named: [(&str, f64); N]) -> BTreeMap<String, f64> {
    named
        .into_iter()
        .filter(|(_, e)| e.is_finite())
        .map(|(n, e)| (n.to_string(), e))
        .collect()
}

/// The fixed columns of `points.csv`, before the error columns.
const COLUMNS: [&str; 17] = [
    "study",
    "problem",
    "sweep",
    "material",
    "dx",
    "cells",
    "ppc",
    "kernel",
    "transfer",
    "flip_alpha",
    "cfl",
    "outcome",
    "wall_s",
    "particles",
    "substeps",
    "particle_steps",
    "peak_memory_bytes",
];
/// The suffix of an error column.
const ERROR_SUFFIX: &str = "_error";

fn row(p: &Point) -> [String; 17] {
    [
        p.study.clone(),
        p.problem.clone(),
        p.sweep.clone(),
        p.material.clone(),
        p.dx.to_string(),
        p.cells.to_string(),
        p.ppc.to_string(),
        p.kernel.clone(),
        p.transfer.clone(),
        p.flip_alpha.map_or(String::new(), |a| a.to_string()),
        p.cfl.to_string(),
        p.outcome.clone(),
        p.wall_s.to_string(),
        p.particles.to_string(),
        p.substeps.to_string(),
        p.particle_steps.to_string(),
        p.peak_memory_bytes.to_string(),
    ]
}

/// `points` as CSV: the fixed columns, then one `NAME_error` column per error any point
/// measured (in name order), empty where a point did not. Numbers are written as their
/// shortest round-trip decimals, so [`read_points_csv`] gives back the same bits.
pub fn points_csv(points: &[Point], path: &Path) -> Result<Vec<u8>, StudyError> {
    let failed = |source| StudyError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let names: std::collections::BTreeSet<&str> = points
        .iter()
        .flat_map(|p| p.errors.keys().map(String::as_str))
        .collect();
    let mut w = csv::Writer::from_writer(Vec::new());
    let header = COLUMNS
        .iter()
        .map(|c| c.to_string())
        .chain(names.iter().map(|n| format!("{n}{ERROR_SUFFIX}")));
    w.write_record(header).map_err(failed)?;
    for p in points {
        let errors = names
            .iter()
            .map(|n| p.error(n).map_or(String::new(), |e| e.to_string()));
        w.write_record(row(p).into_iter().chain(errors))
            .map_err(failed)?;
    }
    w.into_inner()
        .map_err(|e| failed(csv::Error::from(e.into_error())))
}

/// Reads a `points.csv` written by [`points_csv`].
pub fn read_points_csv(bytes: &[u8], path: &Path) -> Result<Vec<Point>, StudyError> {
    let bad = |line: u64, reason: String| StudyError::CsvRead {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut r = csv::Reader::from_reader(bytes);
    let header = r.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    if header.len() < COLUMNS.len() || header.iter().zip(COLUMNS).any(|(h, c)| h != c) {
        return Err(bad(
            1,
            format!("the header must start {}", COLUMNS.join(",")),
        ));
    }
    let mut names = Vec::new();
    for h in header.iter().skip(COLUMNS.len()) {
        let name = h
            .strip_suffix(ERROR_SUFFIX)
            .ok_or_else(|| bad(1, format!("column `{h}` is not a `NAME{ERROR_SUFFIX}`")))?;
        names.push(name.to_string());
    }
    let mut points = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let line = i as u64 + 2;
        let rec = rec.map_err(|e| bad(line, e.to_string()))?;
        let field = |k: usize| rec.get(k).unwrap_or_default();
        fn num<T: std::str::FromStr>(s: &str, col: &str) -> Result<T, String> {
            s.parse()
                .map_err(|_| format!("column `{col}`: `{s}` is not a number"))
        }
        let n = |k: usize| num::<f64>(field(k), COLUMNS[k]).map_err(|e| bad(line, e));
        let u = |k: usize| num::<u64>(field(k), COLUMNS[k]).map_err(|e| bad(line, e));
        let mut errors = BTreeMap::new();
        for (j, name) in names.iter().enumerate() {
            let s = field(COLUMNS.len() + j);
            if !s.is_empty() {
                let col = format!("{name}{ERROR_SUFFIX}");
                errors.insert(name.clone(), num(s, &col).map_err(|e| bad(line, e))?);
            }
        }
        points.push(Point {
            study: field(0).into(),
            problem: field(1).into(),
            sweep: field(2).into(),
            material: field(3).into(),
            dx: n(4)?,
            cells: n(5)?,
            ppc: num(field(6), COLUMNS[6]).map_err(|e| bad(line, e))?,
            kernel: field(7).into(),
            transfer: field(8).into(),
            flip_alpha: match field(9) {
                "" => None,
                a => Some(n(9).map_err(|_| bad(line, format!("column `flip_alpha`: `{a}`")))?),
            },
            cfl: n(10)?,
            errors,
            outcome: field(11).into(),
            wall_s: n(12)?,
            particles: u(13)?,
            substeps: u(14)?,
            particle_steps: u(15)?,
            peak_memory_bytes: u(16)?,
        });
    }
    Ok(points)
}
