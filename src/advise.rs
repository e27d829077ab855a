//! `firn study advise SCENE --tolerance 2%`: the cheapest numerical settings the `pareto`
//! study measured to meet a tolerance, for each body of a kind it covers, combined into one
//! set for the scene and written as an adjusted copy of the scene file; and the error the
//! study expects of a scene's own settings (`firn info`).

use crate::run::load_scene;
use firn_scene::{ResourcePlan, SceneError};
use firn_study::advise::{
    Advice, Settings, advise, equivalent_ppc, expected_error, length_scale, problem_for,
};
use firn_study::{Point, StudyError, pareto_evidence, read_points_json};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What can stop `firn study advise`.
#[derive(Debug, thiserror::Error)]
pub enum AdviseError {
    /// The scene is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The study's evidence could not be read, or it cannot meet the tolerance.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// No body of the scene is of a kind a study covers.
    #[error(
        "{scene}: no study covers its bodies' materials ({models}); `firn study advise` knows \
         elastic (fixed-corotated, neo-hookean), sand, fluid and snow bodies"
    )]
    NotCovered {
        /// The scene file.
        scene: PathBuf,
        /// The models of its bodies.
        models: String,
    },
    /// The adjusted scene could not be made from the scene's text.
    #[error("{}: cannot edit the scene file: {reason}", path.display())]
    Edit {
        /// The scene file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The adjusted scene could not be written.
    #[error(transparent)]
    Write(#[from] firn_io::IoError),
}

/// The advice for one body.
#[derive(Clone, Debug, Serialize)]
pub struct BodyAdvice {
    /// The body's name.
    pub body: String,
    /// Its model.
    pub model: String,
    /// Its length scale in its problem's terms (m).
    pub length: f64,
    /// What the study proposes for it alone.
    pub advice: Advice,
    /// The error the study expects of it at the scene's combined proposal.
    pub combined_error: Option<f64>,
}

/// The advice for a scene.
#[derive(Clone, Debug, Serialize)]
pub struct SceneAdvice {
    /// The scene file.
    pub scene: String,
    /// The tolerance (relative).
    pub tolerance: f64,
    /// Where the study's points came from.
    pub evidence: String,
    /// The bodies a study covers.
    pub bodies: Vec<BodyAdvice>,
    /// Bodies no study covers, by name.
    pub uncovered: Vec<String>,
    /// The proposed grid spacing (m): the finest any body needs, made to divide the domain.
    pub dx: f64,
    /// The proposed kernel, transfer and CFL number: those of the body that needs the finest dx.
    pub kernel: String,
    /// The proposed transfer.
    pub transfer: String,
    /// The proposed CFL number.
    pub cfl: f64,
    /// The adjusted scene written.
    pub written: PathBuf,
}

/// The grid spacings no coarser than `target` that divide the domain, whose `cells` along
/// each axis at `dx0` are whole, coarsest first: `dx0 k` for each whole `k <= target / dx0`
/// that divides every axis's cells (down to `dx0` itself), or only `dx0 / k` for the smallest
/// whole `k >= dx0 / target` when `target` is finer than `dx0`.
fn grid_dx(dx0: f64, cells: &[u64], target: f64) -> Vec<f64> {
    if target >= dx0 {
        (1..=(target / dx0).floor() as u64)
            .rev()
            .filter(|k| cells.iter().all(|n| n % k == 0))
            .map(|k| dx0 * k as f64)
            .collect()
    } else {
        vec![dx0 / (dx0 / target).ceil()]
    }
}

/// Whether `text` is a scene that builds (a coarser grid can bring a body within a stencil of
/// the domain's edge).
fn builds(text: &str, path: &Path, dim: usize) -> Result<(), SceneError> {
    let scene = firn_scene::Scene::parse(text, path)?;
    let pool = crate::run::pool(1);
    match dim {
        2 => scene.build::<2>(text, path, pool).map(drop),
        _ => scene.build::<3>(text, path, pool).map(drop),
    }
}

/// The evidence: `points.json` of a `pareto` run in `from`, or the points committed with firn.
fn evidence(from: Option<&Path>) -> Result<(Vec<Point>, String), StudyError> {
    match from {
        Some(dir) => {
            let path = dir.join("points.json");
            let bytes = std::fs::read(&path).map_err(|source| StudyError::Read {
                path: path.clone(),
                source,
            })?;
            Ok((read_points_json(&bytes, &path)?, path.display().to_string()))
        }
        None => Ok((
            pareto_evidence()?,
            "the pareto study committed with firn (docs/img/pareto/points.json)".into(),
        )),
    }
}

/// A body's own settings in its problem's terms: its particles per cell in `dim` dimensions
/// as the 2D study counts them at the same spacing (8 in 3D is the study's 4).
fn own_settings(plan: &ResourcePlan, ppc: u32, length: f64, dim: usize) -> Settings {
    let n = &plan.numerics;
    Settings {
        cells: length / n.dx,
        ppc: equivalent_ppc(ppc, dim, 2).unwrap_or(ppc),
        kernel: n.kernel.clone(),
        transfer: n.transfer.clone(),
        cfl: n.cfl,
    }
}

/// The error the committed `pareto` study expects of each covered body of a scene with
/// `plan`, at its own settings: `(body, problem, measure, error)`; empty when the evidence
/// cannot be read or no body is covered.
pub fn expected_errors(plan: &ResourcePlan) -> Vec<(String, String, String, f64)> {
    let Ok(points) = pareto_evidence() else {
        return Vec::new();
    };
    plan.bodies
        .iter()
        .filter(|b| !b.extent.is_empty())
        .filter_map(|b| {
            let problem = problem_for(&b.model)?;
            let length = length_scale(&problem, &b.extent, &plan.numerics.gravity);
            let own = own_settings(plan, b.ppc, length, b.extent.len());
            let e = expected_error(&points, &problem, &own)?;
            Some((b.name.clone(), problem.name.into(), problem.error.into(), e))
        })
        .collect()
}

/// Advises settings for the scene at `path` that meet `tolerance`, from the study points in
/// `from` (or the committed ones), and writes the adjusted scene to `out` (default:
/// `STEM.advised.toml` beside the scene).
pub fn advise_scene(
    path: &Path,
    tolerance: f64,
    from: Option<&Path>,
    out: Option<&Path>,
) -> Result<SceneAdvice, AdviseError> {
    let (scene, src, path) = load_scene(Some(path))?;
    let dim = scene.dimension(&src, &path)?;
    let plan = match dim {
        2 => scene.plan::<2>(&src, &path)?,
        _ => scene.plan::<3>(&src, &path)?,
    };
    let (points, source) = evidence(from)?;
    let mut bodies = Vec::new();
    let mut uncovered = Vec::new();
    for b in &plan.bodies {
        let problem = match problem_for(&b.model) {
            Some(p) if !b.extent.is_empty() => p,
            _ => {
                uncovered.push(format!("{} ({})", b.name, b.model));
                continue;
            }
        };
        let length = length_scale(&problem, &b.extent, &plan.numerics.gravity);
        let own = own_settings(&plan, b.ppc, length, dim);
        let advice = advise(&points, &problem, &own, dim, tolerance)?;
        bodies.push(BodyAdvice {
            body: b.name.clone(),
            model: b.model.clone(),
            length,
            advice,
            combined_error: None,
        });
    }
    let finest = bodies
        .iter()
        .map(|b| (b.length / b.advice.proposed.cells, b))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .ok_or_else(|| AdviseError::NotCovered {
            scene: path.clone(),
            models: uncovered.join(", "),
        })?;
    let lead = &finest.1.advice.proposed;
    let (kernel, transfer, cfl) = (lead.kernel.clone(), lead.transfer.clone(), lead.cfl);
    // The study's 2D counts at the scene's dimension (its 4 per cell is 8 in 3D).
    let ppc: Vec<(String, u32)> = bodies
        .iter()
        .map(|b| {
            let p = b.advice.proposed.ppc;
            (b.body.clone(), equivalent_ppc(p, 2, dim).unwrap_or(p))
        })
        .collect();
    // The coarsest spacing that divides the domain and keeps the scene buildable.
    let n = &plan.numerics;
    let mut chosen = None;
    let mut refusal = None;
    for dx in grid_dx(n.dx, &n.cells, finest.0) {
        let text = edit_scene(&src, &path, dx, &kernel, &transfer, cfl, &ppc)?;
        match builds(&text, &path, dim) {
            Ok(()) => {
                chosen = Some((dx, text));
                break;
            }
            Err(e) => refusal = Some(e),
        }
    }
    let (dx, text) = match (chosen, refusal) {
        (Some(c), _) => c,
        (None, Some(e)) => return Err(e.into()),
        (None, None) => {
            return Err(AdviseError::Edit {
                path,
                reason: "no grid spacing divides the domain".into(),
            });
        }
    };
    for b in &mut bodies {
        let at = Settings {
            cells: b.length / dx,
            ppc: b.advice.proposed.ppc,
            kernel: kernel.clone(),
            transfer: transfer.clone(),
            cfl,
        };
        let problem = problem_for(&b.model).ok_or_else(|| AdviseError::NotCovered {
            scene: path.clone(),
            models: b.model.clone(),
        })?;
        b.combined_error = expected_error(&points, &problem, &at);
    }
    let written = out.map_or_else(|| path.with_extension("advised.toml"), Path::to_path_buf);
    firn_io::write_atomic(&written, text.as_bytes())?;
    Ok(SceneAdvice {
        scene: path.display().to_string(),
        tolerance,
        evidence: source,
        bodies,
        uncovered,
        dx,
        kernel,
        transfer,
        cfl,
        written,
    })
}

/// The scene's text with its dx, kernel, transfer and CFL number, and the named bodies'
/// particles per cell, replaced (comments and layout kept).
fn edit_scene(
    src: &str,
    path: &Path,
    dx: f64,
    kernel: &str,
    transfer: &str,
    cfl: f64,
    ppc: &[(String, u32)],
) -> Result<String, AdviseError> {
    use toml_edit::{DocumentMut, Item, Table};
    let edit = |reason: String| AdviseError::Edit {
        path: path.to_path_buf(),
        reason,
    };
    // A changed value says what it was, in place of its old comment.
    fn set(item: &mut Item, new: toml_edit::Value) {
        let old = item.as_value().map(|v| {
            let mut bare = v.clone();
            bare.decor_mut().clear();
            bare.to_string()
        });
        if old.as_deref() == Some(new.to_string().as_str()) {
            return;
        }
        *item = toml_edit::Item::Value(new);
        if let (Some(old), Some(v)) = (old, item.as_value_mut()) {
            v.decor_mut()
                .set_suffix(format!("  # was {old} (firn study advise)"));
        }
    }
    let mut doc: DocumentMut = src.parse().map_err(|e| edit(format!("{e}")))?;
    set(&mut doc["domain"]["dx"], dx.into());
    if !doc.contains_table("sim") {
        doc["sim"] = Item::Table(Table::new());
    }
    let sim = &mut doc["sim"];
    set(&mut sim["kernel"], kernel.into());
    set(&mut sim["transfer"], transfer.into());
    set(&mut sim["cfl"], cfl.into());
    if transfer == "flip" {
        set(
            &mut sim["flip_alpha"],
            f64::from(firn_study::pareto::FLIP_ALPHA).into(),
        );
    }
    let bodies = doc
        .get_mut("body")
        .and_then(Item::as_array_of_tables_mut)
        .ok_or_else(|| edit("no [[body]] tables".into()))?;
    for body in bodies.iter_mut() {
        let name = body.get("name").and_then(Item::as_str).map(str::to_string);
        if let Some((_, n)) = ppc.iter().find(|(b, _)| Some(b) == name.as_ref()) {
            set(&mut body["particles_per_cell"], i64::from(*n).into());
        }
    }
    Ok(doc.to_string())
}

impl std::fmt::Display for SceneAdvice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pct = |e: f64| format!("{:.2}%", 100.0 * e);
        let opt = |e: Option<f64>| e.map_or("not measured for these settings".into(), pct);
        writeln!(
            f,
            "scene      {}\ntolerance  {}\nevidence   {}",
            self.scene,
            pct(self.tolerance),
            self.evidence
        )?;
        for b in &self.bodies {
            let a = &b.advice;
            writeln!(
                f,
                "body       {} ({}): like the study's {} ({} error), length scale {:.4} m",
                b.body, b.model, a.problem, a.measure, b.length
            )?;
            if let Some(p) = problem_for(&b.model).filter(|p| !p.caveat.is_empty()) {
                writeln!(f, "  caveat   {}", p.caveat)?;
            }
            writeln!(
                f,
                "  own      {:.1} cells, {} ppc, {} {}, cfl {}: expected error {}",
                a.own.cells,
                a.own.ppc,
                a.own.kernel,
                a.own.transfer,
                a.own.cfl,
                opt(a.own_error)
            )?;
            match &a.evidence {
                None => writeln!(f, "  proposed its own settings (they meet the tolerance)")?,
                Some(p) => writeln!(
                    f,
                    "  proposed {} cells, {} ppc, {} {}, cfl {}: measured {} error {} \
                     ({} particle-steps, {:.2} s); modelled cost {:.3e} times its own",
                    p.cells,
                    p.ppc,
                    p.kernel,
                    p.transfer,
                    p.cfl,
                    a.measure,
                    opt(p.error(&a.measure)),
                    p.particle_steps,
                    p.wall_s,
                    a.cost_ratio
                )?,
            }
            writeln!(
                f,
                "  at the scene's settings below: expected error {}",
                opt(b.combined_error)
            )?;
        }
        for u in &self.uncovered {
            writeln!(
                f,
                "not covered {u}: no study measures this material; left as it is"
            )?;
        }
        write!(
            f,
            "settings   dx {} m, {} {}, cfl {}\nwrote      {}",
            self.dx,
            self.kernel,
            self.transfer,
            self.cfl,
            self.written.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::grid_dx;

    #[test]
    fn the_proposed_dx_divides_the_domain_and_is_no_coarser_than_asked() {
        let dx0 = 1.0 / 128.0;
        assert_eq!(grid_dx(dx0, &[256, 128], 0.0178), [dx0 * 2.0, dx0]);
        assert_eq!(grid_dx(dx0, &[256, 96], 0.04), [dx0 * 4.0, dx0 * 2.0, dx0]);
        assert_eq!(grid_dx(dx0, &[255, 128], 0.0178), [dx0]);
        assert_eq!(grid_dx(dx0, &[256, 128], 0.003), [1.0 / 384.0]);
        assert_eq!(grid_dx(dx0, &[256, 128], dx0), [dx0]);
    }
}
