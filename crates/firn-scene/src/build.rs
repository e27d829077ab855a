//! From a parsed [`Scene`] to a [`Simulation`], validating every value on the way.

use crate::error::SceneError;
use crate::field::RandomField;
use crate::format::{BodySpec, ColliderShapeSpec, ConeSpec, MaterialSpec, Scene, ShapeSpec};
use crate::sampler::{Sampling, Shape, sample};
use firn_material::{
    Cone, CorrectedSand, FixedCorotated, Fluid, Fracture, Inertial, MaterialError, NeoHookean,
    Sand, Snapshot, Snow, VariedSnow, ViscousFluid, VonMises,
};
use firn_math::{KernelKind, Real, Vector};
use firn_sim::{
    AnyBody, Body, Collider, ColliderShape, ContactKind, Emitter, InsideTest, SimConfig,
    Simulation, Transfer, WallKind, Walls,
};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;
use toml::Spanned;

/// A scene built for dimension `D`: the simulation plus what the driver needs to run it.
pub struct BuiltScene<const D: usize> {
    /// The simulation, ready to step.
    pub sim: Simulation<D>,
    /// Frames per second of output.
    pub fps: f64,
    /// Frames to simulate.
    pub frames: u32,
    /// Write PLY particles per frame.
    pub ply: bool,
    /// Write PNG previews per frame.
    pub preview: bool,
    /// Preview size (pixels).
    pub preview_size: [u32; 2],
    /// Write VDB volumes per frame.
    pub vdb: bool,
    /// VDB voxel size (m).
    pub voxel_size: Real,
    /// Per-particle scalars written as extra VDB float grids.
    pub vdb_extras: Vec<String>,
    /// Checkpoint every this many frames (0 = only at the end).
    pub checkpoint_every: u32,
}

/// Turns spans into file:line:column errors.
struct Ctx<'a> {
    path: &'a Path,
    src: &'a str,
}

impl Ctx<'_> {
    fn invalid(
        &self,
        span: Range<usize>,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> SceneError {
        let upto = &self.src[..span.start.min(self.src.len())];
        let line = upto.matches('\n').count() + 1;
        let column = upto.len() - upto.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
        SceneError::Invalid {
            path: self.path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn vector<const D: usize>(
        &self,
        v: &Spanned<Vec<f64>>,
        field: &str,
    ) -> Result<Vector<D>, SceneError> {
        self.vector_at(v.get_ref(), v.span(), field)
    }

    /// The corners of a box shape (`f("shape.min")`, `f("shape.max")`), refused unless `max`
    /// exceeds `min` on every axis.
    fn box_corners<const D: usize>(
        &self,
        (min, max): (&[f64], &[f64]),
        span: Range<usize>,
        f: &dyn Fn(&str) -> String,
    ) -> Result<(Vector<D>, Vector<D>), SceneError> {
        let lo = self.vector_at::<D>(min, span.clone(), &f("shape.min"))?;
        let hi = self.vector_at::<D>(max, span.clone(), &f("shape.max"))?;
        if (0..D).any(|a| hi[a] <= lo[a]) {
            return Err(self.invalid(
                span,
                &f("shape.max"),
                format!("{max:?}"),
                "must exceed shape.min on every axis",
            ));
        }
        Ok((lo, hi))
    }

    fn vector_at<const D: usize>(
        &self,
        vals: &[f64],
        span: Range<usize>,
        field: &str,
    ) -> Result<Vector<D>, SceneError> {
        if vals.len() != D {
            return Err(self.invalid(
                span,
                field,
                format!("{vals:?}"),
                format!("needs {D} components for dim = {D}"),
            ));
        }
        if vals.iter().any(|x| !x.is_finite()) {
            return Err(self.invalid(
                span,
                field,
                format!("{vals:?}"),
                "components must be finite",
            ));
        }
        Ok(Vector::<D>::from_iterator(vals.iter().map(|&x| x as Real)))
    }

    /// An optional value that must lie in `range` (inclusive), or `default` when absent.
    fn ranged<T>(
        &self,
        v: &Option<Spanned<T>>,
        field: &str,
        range: std::ops::RangeInclusive<T>,
        default: T,
    ) -> Result<T, SceneError>
    where
        T: Copy + PartialOrd + std::fmt::Display,
    {
        let Some(v) = v else { return Ok(default) };
        let x = *v.get_ref();
        if range.contains(&x) {
            Ok(x)
        } else {
            Err(self.invalid(
                v.span(),
                field,
                x,
                format!("must be {} ..= {}", range.start(), range.end()),
            ))
        }
    }

    fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<Real, SceneError> {
        self.positive_at(*v.get_ref(), v.span(), field)
    }

    fn positive_at(&self, x: f64, span: Range<usize>, field: &str) -> Result<Real, SceneError> {
        // Checked after narrowing too: 1e-50 or 1e39 are not usable single-precision values.
        let y = x as Real;
        if x.is_finite() && x > 0.0 && y.is_finite() && y > 0.0 {
            Ok(y)
        } else {
            Err(self.invalid(
                span,
                field,
                x,
                "must be a finite value > 0 in single precision (1.2e-38 .. 3.4e38)",
            ))
        }
    }

    fn choice_at<T: Copy>(
        &self,
        v: Option<&str>,
        span: Range<usize>,
        field: &str,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T, SceneError> {
        let Some(v) = v else { return Ok(default) };
        options
            .iter()
            .find(|(name, _)| *name == v)
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                self.invalid(
                    span,
                    field,
                    format!("{v:?}"),
                    format!("expected one of {names:?}"),
                )
            })
    }

    fn choice<T: Copy>(
        &self,
        v: &Option<Spanned<String>>,
        field: &str,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T, SceneError> {
        let Some(v) = v else { return Ok(default) };
        options
            .iter()
            .find(|(name, _)| *name == v.get_ref())
            .map(|(_, t)| *t)
            .ok_or_else(|| {
                let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                self.invalid(
                    v.span(),
                    field,
                    format!("{:?}", v.get_ref()),
                    format!("expected one of {names:?}"),
                )
            })
    }

    fn material_err(&self, span: Range<usize>, field: &str, e: MaterialError) -> SceneError {
        match e {
            MaterialError::OutOfRange {
                name,
                value,
                expected,
            } => self.invalid(
                span,
                &format!("{field}.{name}"),
                value,
                format!("expected {expected}"),
            ),
            other => self.invalid(span, field, "", other.to_string()),
        }
    }
}

impl Scene {
    /// Parse a scene from TOML text; `path` is used in error messages.
    pub fn parse(src: &str, path: &Path) -> Result<Scene, SceneError> {
        toml::from_str(src).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }

    /// Read and parse a scene file.
    pub fn load(path: &Path) -> Result<(Scene, String), SceneError> {
        let src = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Ok((Scene::parse(&src, path)?, src))
    }

    /// The spatial dimension, checked to be 2 or 3.
    pub fn dimension(&self, src: &str, path: &Path) -> Result<usize, SceneError> {
        let d = *self.dim.get_ref();
        if d == 2 || d == 3 {
            Ok(d as usize)
        } else {
            Err(Ctx { path, src }.invalid(self.dim.span(), "dim", d, "must be 2 or 3"))
        }
    }

    /// Validate and build the simulation in dimension `D` (which must equal `dim`), on `pool`.
    pub fn build<const D: usize>(
        &self,
        src: &str,
        path: &Path,
        pool: Arc<rayon::ThreadPool>,
    ) -> Result<BuiltScene<D>, SceneError>
    where
        FixedCorotated: Snapshot<D>,
    {
        self.build_part(src, path, pool, &|_, _| true)
    }

    /// As [`Scene::build`], keeping only the sampled particles for which `keep(body index,
    /// particle block key)` holds: one rank of a distributed run builds just its own
    /// particles, so its memory follows its share of the scene. The particles keep the ids
    /// and the simulation the next id, initial speed and checks of the whole scene, so the
    /// ranks together start exactly as one process would; every particle is checked, kept or
    /// not, and errors are the whole scene's.
    pub fn build_part<const D: usize>(
        &self,
        src: &str,
        path: &Path,
        pool: Arc<rayon::ThreadPool>,
        keep: &dyn Fn(usize, firn_grid::BlockKey) -> bool,
    ) -> Result<BuiltScene<D>, SceneError>
    where
        FixedCorotated: Snapshot<D>,
    {
        let cx = Ctx { path, src };
        if self.dimension(src, path)? != D {
            return Err(cx.invalid(
                self.dim.span(),
                "dim",
                self.dim.get_ref(),
                format!("this build is for dim = {D}"),
            ));
        }
        let dom = &self.domain;
        let min = cx.vector::<D>(&dom.min, "domain.min")?;
        let max = cx.vector::<D>(&dom.max, "domain.max")?;
        if (0..D).any(|a| max[a] <= min[a]) {
            return Err(cx.invalid(
                dom.max.span(),
                "domain.max",
                format!("{:?}", dom.max.get_ref()),
                "must exceed domain.min on every axis",
            ));
        }
        let dx = cx.positive(&dom.dx, "domain.dx")?;
        for a in 0..D {
            let cells = (max[a] - min[a]) as f64 / dx as f64;
            if (cells - cells.round()).abs() > 1e-3 * cells.max(1.0) {
                return Err(cx.invalid(
                    dom.max.span(),
                    "domain.max",
                    format!("{:?}", dom.max.get_ref()),
                    format!(
                        "the extent along axis {a} is {cells:.3} cells of dx; make it a whole number"
                    ),
                ));
            }
            if cells > (1u64 << 20) as f64 {
                return Err(cx.invalid(
                    dom.dx.span(),
                    "domain.dx",
                    dx,
                    format!(
                        "{cells:.0} cells along axis {a}; at most 2^20 (single-precision positions \
                         and block keys)"
                    ),
                ));
            }
        }
        let wall_options = [
            ("sticky", WallKind::Sticky),
            ("slip", WallKind::Slip),
            ("separate", WallKind::Separate),
        ];
        let walls_kind = cx.choice(
            &dom.walls,
            "domain.walls",
            &wall_options,
            WallKind::Separate,
        )?;
        let k = &dom.wall_kinds;
        let mut faces = [[None; 2]; 3];
        for (axis, name, face) in [
            (0, "x_min", &k.x_min),
            (0, "x_max", &k.x_max),
            (1, "y_min", &k.y_min),
            (1, "y_max", &k.y_max),
            (2, "z_min", &k.z_min),
            (2, "z_max", &k.z_max),
        ] {
            let Some(v) = face else { continue };
            let field = format!("domain.wall_kinds.{name}");
            if axis >= D {
                return Err(cx.invalid(
                    v.span(),
                    &field,
                    format!("{:?}", v.get_ref()),
                    format!("a {D}D scene has no z faces"),
                ));
            }
            faces[axis][name.ends_with("max") as usize] =
                Some(cx.choice(face, &field, &wall_options, walls_kind)?);
        }
        // At least the quadratic stencil's width: thinner walls let material reach the grid edge.
        let thickness = cx.ranged(&dom.wall_thickness, "domain.wall_thickness", 3..=64, 3)? as u32;
        let s = &self.sim;
        let fps = match &s.fps {
            Some(f) => cx.positive(f, "sim.fps")? as f64,
            None => 24.0,
        };
        let frames = cx.ranged(&s.frames, "sim.frames", 0..=1_000_000, 48)? as u32;
        let kernel = cx.choice(
            &s.kernel,
            "sim.kernel",
            &[
                ("quadratic", KernelKind::Quadratic),
                ("cubic", KernelKind::Cubic),
            ],
            KernelKind::Quadratic,
        )?;
        let flip_alpha = cx.ranged(&s.flip_alpha, "sim.flip_alpha", 0.0..=1.0, 0.95)? as Real;
        let transfer = cx.choice(
            &s.transfer,
            "sim.transfer",
            &[
                ("mls", Transfer::Mls),
                ("apic", Transfer::Apic),
                ("pic", Transfer::Pic),
                ("flip", Transfer::Flip { alpha: flip_alpha }),
            ],
            Transfer::Mls,
        )?;
        let cfl = match &s.cfl {
            Some(c) => {
                let v = *c.get_ref();
                if !(v > 0.0 && v <= 1.0) {
                    return Err(cx.invalid(c.span(), "sim.cfl", v, "must be in (0, 1]"));
                }
                v as Real
            }
            None => 0.5,
        };
        let gravity = match &s.gravity {
            Some(g) => cx.vector::<D>(g, "sim.gravity")?,
            None => {
                let mut g = Vector::<D>::zeros();
                g[1] = -9.8;
                g
            }
        };
        let fixed_dt = match &s.dt {
            Some(d) => Some(cx.positive(d, "sim.dt")? as f64),
            None => None,
        };
        let max_speed = match &s.max_speed {
            Some(m) => Some(cx.positive(m, "sim.max_speed")?),
            None => None,
        };
        let min_volume_ratio = match &s.min_volume_ratio {
            Some(m) => {
                let v = *m.get_ref();
                if !(0.0..1.0).contains(&v) {
                    return Err(cx.invalid(
                        m.span(),
                        "sim.min_volume_ratio",
                        v,
                        "must be in [0, 1) (0 turns the floor off)",
                    ));
                }
                v as Real
            }
            None => firn_sim::DEFAULT_MIN_VOLUME_RATIO,
        };
        let mut colliders = Vec::new();
        for (i, c) in self.colliders.iter().enumerate() {
            let f = |name: &str| format!("collider[{i}].{name}");
            let sp = c.shape.span();
            let shape = match c.shape.get_ref() {
                ColliderShapeSpec::Plane { point, normal } => {
                    let n = cx.vector_at::<D>(normal, sp.clone(), &f("shape.normal"))?;
                    if n.norm() == 0.0 {
                        return Err(cx.invalid(
                            sp,
                            &f("shape.normal"),
                            format!("{normal:?}"),
                            "must not be zero",
                        ));
                    }
                    ColliderShape::Plane {
                        point: arr(cx.vector_at::<D>(point, sp.clone(), &f("shape.point"))?),
                        normal: arr(n.normalize()),
                    }
                }
                ColliderShapeSpec::Box { min, max } => {
                    let (lo, hi) = cx.box_corners::<D>((min, max), sp.clone(), &f)?;
                    ColliderShape::Box {
                        min: arr(lo),
                        max: arr(hi),
                    }
                }
                ColliderShapeSpec::Sphere { centre, radius } => ColliderShape::Sphere {
                    centre: arr(cx.vector_at::<D>(centre, sp.clone(), &f("shape.centre"))?),
                    radius: cx.positive_at(*radius, sp.clone(), &f("shape.radius"))?,
                },
            };
            let kind = cx.choice(
                &c.contact,
                &f("contact"),
                &[
                    ("sticky", ContactKind::Sticky),
                    ("slip", ContactKind::Slip),
                    ("separate", ContactKind::Separate),
                ],
                ContactKind::Separate,
            )?;
            let friction = cx.ranged(&c.friction, &f("friction"), 0.0..=1e3, 0.0)? as Real;
            let velocity = match &c.velocity {
                Some(v) => arr(cx.vector::<D>(v, &f("velocity"))?),
                None => [0.0; D],
            };
            colliders.push(Collider {
                shape,
                kind,
                friction,
                velocity,
            });
        }
        let mut cells = [0i32; D];
        for a in 0..D {
            cells[a] = ((max[a] - min[a]) / dx).round() as i32;
        }
        let place = Placement {
            origin: min,
            dx,
            cells,
            kernel,
            keep,
        };
        let mut bodies: Vec<AnyBody<D>> = Vec::new();
        let (mut next_id, mut initial_speed, mut outside) = (0u64, 0.0 as Real, None);
        for (i, b) in self.bodies.iter().enumerate() {
            let (mut body, sampled) = build_body::<D>(&cx, i, b, dx, &min, &max, &place)?;
            body.set_ids(
                sampled
                    .kept
                    .iter()
                    .map(|&k| (next_id + k as u64) as u32)
                    .collect(),
            );
            next_id += sampled.full as u64;
            initial_speed = initial_speed.max(sampled.max_speed);
            outside = outside.or(sampled.outside);
            if next_id > u32::MAX as u64 {
                return Err(SceneError::Sim {
                    path: path.to_path_buf(),
                    source: firn_sim::SimError::Config {
                        field: "body",
                        value: format!("`{}` ({} particles)", body.name(), sampled.full),
                        reason: format!(
                            "the bodies hold more than {} particles, the most that get \
                             distinct ids",
                            u32::MAX
                        ),
                    },
                });
            }
            bodies.push(body);
        }
        let mut emitters = Vec::new();
        for (k, e) in self.emitters.iter().enumerate() {
            let f = |name: &str| format!("emitter[{k}].{name}");
            let Some(body) = bodies.iter().position(|b| b.name() == e.body.get_ref()) else {
                let names: Vec<&str> = bodies.iter().map(|b| b.name()).collect();
                return Err(cx.invalid(
                    e.body.span(),
                    &f("body"),
                    format!("{:?}", e.body.get_ref()),
                    format!("no such body; bodies are {names:?}"),
                ));
            };
            let (lo, hi, inside) = match (&e.min, &e.max, &e.shape) {
                (Some(emin), Some(emax), None) => {
                    let lo = cx.vector::<D>(emin, &f("min"))?;
                    let hi = cx.vector::<D>(emax, &f("max"))?;
                    if (0..D).any(|a| hi[a] <= lo[a]) {
                        return Err(cx.invalid(
                            emax.span(),
                            &f("max"),
                            format!("{:?}", emax.get_ref()),
                            "the source box must exceed min on every axis",
                        ));
                    }
                    (lo, hi, None)
                }
                (None, None, Some(spec)) => {
                    let shape = build_shape::<D>(&cx, spec.get_ref(), spec.span(), &f)?;
                    let (lo, hi) = shape.bounds();
                    let inside: InsideTest<D> = Arc::new(move |x: &Vector<D>| shape.contains(x));
                    (lo, hi, Some(inside))
                }
                _ => {
                    return Err(cx.invalid(
                        e.body.span(),
                        &f("shape"),
                        "min/max/shape",
                        "give the source as a box (`min` and `max`) or as `[emitter.shape]`, \
                         not both and not neither",
                    ));
                }
            };
            if (0..D).any(|a| lo[a] < min[a] || hi[a] > max[a]) {
                let span = e
                    .shape
                    .as_ref()
                    .map(|s| s.span())
                    .or(e.max.as_ref().map(|m| m.span()))
                    .unwrap_or(e.body.span());
                return Err(cx.invalid(
                    span,
                    &f(if e.shape.is_some() { "shape" } else { "max" }),
                    format!("bounds {:?} .. {:?}", lo.as_slice(), hi.as_slice()),
                    "the source must lie inside the domain",
                ));
            }
            let flow = cx.positive(&e.flow_rate, &f("flow_rate"))? as f64;
            let start = e.start.as_ref().map(|s| *s.get_ref()).unwrap_or(0.0);
            let stop = e
                .stop
                .as_ref()
                .map(|s| *s.get_ref())
                .unwrap_or(f64::INFINITY);
            if !(start >= 0.0 && stop > start) {
                let span = e
                    .stop
                    .as_ref()
                    .or(e.start.as_ref())
                    .map(|s| s.span())
                    .unwrap_or(e.body.span());
                return Err(cx.invalid(span, &f("stop"), stop, "needs 0 <= start < stop"));
            }
            emitters.push(Emitter {
                body,
                min: arr(lo),
                max: arr(hi),
                inside,
                velocity: match &e.velocity {
                    Some(v) => arr(cx.vector::<D>(v, &f("velocity"))?),
                    None => [0.0; D],
                },
                rate: flow / bodies[body].particle_volume() as f64,
                start,
                stop,
                seed: 0x5EED ^ k as u64,
            });
        }
        let config = SimConfig {
            domain_min: arr(min),
            domain_max: arr(max),
            dx,
            gravity: arr(gravity),
            transfer,
            kernel,
            cfl,
            fixed_dt,
            walls: Walls {
                kind: walls_kind,
                faces,
                thickness,
            },
            colliders,
            emitters,
            max_speed,
            min_volume_ratio,
        };
        // As `Simulation::new`: the configuration first, then the first particle of the whole
        // scene that starts too close to the boundary (kept here or not).
        let sim = config
            .check()
            .and_then(|()| outside.map_or(Ok(()), Err))
            .and_then(|()| {
                Simulation::with_ids(config, bodies, pool, next_id as u32, initial_speed)
            })
            .map_err(|source| SceneError::Sim {
                path: path.to_path_buf(),
                source,
            })?;
        let preview_size = self
            .output
            .preview_size
            .as_ref()
            .map(|p| *p.get_ref())
            .unwrap_or([640, 480]);
        if preview_size.iter().any(|&p| !(16..=8192).contains(&p)) {
            let span = self
                .output
                .preview_size
                .as_ref()
                .map(|p| p.span())
                .unwrap_or(0..0);
            return Err(cx.invalid(
                span,
                "output.preview_size",
                format!("{preview_size:?}"),
                "each side must be 16 ..= 8192 pixels",
            ));
        }
        let voxel_size = match &self.output.voxel_size {
            Some(v) => cx.positive(v, "output.voxel_size")?,
            None => dx,
        };
        let cells = (0..D)
            .map(|a| ((max[a] - min[a]) / voxel_size) as f64)
            .fold(1.0, |p, n| p * n.max(1.0));
        if cells > 1e12 {
            let span = self
                .output
                .voxel_size
                .as_ref()
                .map(|v| v.span())
                .unwrap_or(0..0);
            return Err(cx.invalid(
                span,
                "output.voxel_size",
                voxel_size,
                format!(
                    "gives {cells:.1e} voxels over the domain; use at most 1e12 (a coarser voxel)"
                ),
            ));
        }
        let vdb_extras = match &self.output.vdb_extras {
            None => Vec::new(),
            Some(list) => {
                let known = sim.output_columns();
                for name in list.get_ref() {
                    if name != "J" && !known.iter().any(|c| c.name == name) {
                        let names: Vec<&str> = std::iter::once("J")
                            .chain(known.iter().map(|c| c.name))
                            .collect();
                        return Err(cx.invalid(
                            list.span(),
                            "output.vdb_extras",
                            name,
                            format!("is not a per-particle scalar of this scene's materials (known: {})", names.join(", ")),
                        ));
                    }
                }
                list.get_ref().clone()
            }
        };
        let checkpoint_every = cx.ranged(
            &self.output.checkpoint_every,
            "output.checkpoint_every",
            0..=1_000_000,
            10,
        )? as u32;
        Ok(BuiltScene {
            sim,
            fps,
            frames,
            ply: self.output.ply,
            preview: self.output.preview,
            preview_size,
            vdb: self.output.vdb,
            voxel_size,
            vdb_extras,
            checkpoint_every,
        })
    }
}

fn arr<const D: usize>(v: Vector<D>) -> [Real; D] {
    let mut a = [0.0; D];
    a.copy_from_slice(v.as_slice());
    a
}

/// Which sampled particles a build keeps, and the domain every particle is checked against.
struct Placement<'a, const D: usize> {
    origin: Vector<D>,
    dx: Real,
    cells: [i32; D],
    kernel: KernelKind,
    keep: &'a dyn Fn(usize, firn_grid::BlockKey) -> bool,
}

/// What a body's sampling held before the build kept its part.
struct Sampled {
    /// Particles sampled.
    full: usize,
    /// Indices (in sampling order) of the particles kept.
    kept: Vec<u32>,
    /// Fastest initial speed over all sampled particles (m/s).
    max_speed: Real,
    /// The first sampled particle whose stencil would start off the grid.
    outside: Option<firn_sim::SimError>,
}

#[allow(clippy::too_many_arguments)] // the body, its domain and the placement
fn build_body<const D: usize>(
    cx: &Ctx<'_>,
    i: usize,
    b: &BodySpec,
    dx: Real,
    dmin: &Vector<D>,
    dmax: &Vector<D>,
    place: &Placement<'_, D>,
) -> Result<(AnyBody<D>, Sampled), SceneError>
where
    FixedCorotated: Snapshot<D>,
{
    let f = |name: &str| format!("body[{i}].{name}");
    let name = b.name.clone().unwrap_or_else(|| format!("body{i}"));
    // A body without a shape starts empty (an emitter fills it).
    let body_span = b
        .material
        .as_ref()
        .map(|m| m.span())
        .or(b.preset.as_ref().map(|p| p.span()))
        .unwrap_or(0..0);
    let sp = b.shape.as_ref().map(|s| s.span()).unwrap_or(body_span);
    let shape = match b.shape.as_ref() {
        None => None,
        Some(spec) => Some(build_shape::<D>(cx, spec.get_ref(), sp.clone(), &f)?),
    };
    if let Some(shape) = &shape {
        let (lo, hi) = shape.bounds();
        if (0..D).any(|a| lo[a] < dmin[a] || hi[a] > dmax[a]) {
            return Err(cx.invalid(
                sp,
                &f("shape"),
                format!("bounds {:?} .. {:?}", lo.as_slice(), hi.as_slice()),
                "the body must lie inside the domain",
            ));
        }
    }
    let ppc = cx.ranged(
        &b.particles_per_cell,
        &f("particles_per_cell"),
        1..=1000,
        1 << D,
    )? as u32;
    let sampling = cx.choice(
        &b.sampling,
        &f("sampling"),
        &[
            ("lattice", Sampling::Lattice),
            ("jittered", Sampling::Jittered),
            ("random", Sampling::Random),
        ],
        Sampling::Jittered,
    )?;
    if sampling != Sampling::Random {
        let per_axis = (ppc as f64).powf(1.0 / D as f64).round() as u32;
        if per_axis.pow(D as u32) != ppc {
            let span = b
                .particles_per_cell
                .as_ref()
                .map(|p| p.span())
                .unwrap_or(sp.clone());
            return Err(cx.invalid(
                span,
                &f("particles_per_cell"),
                ppc,
                format!(
                    "lattice and jittered sampling need a perfect {} (e.g. {}); use sampling = \"random\" for other counts",
                    if D == 2 { "square" } else { "cube" },
                    if D == 2 { "1, 4, 9, 16" } else { "1, 8, 27, 64" }
                ),
            ));
        }
    }
    let (x, volume) = match &shape {
        Some(shape) => sample(shape, dx, ppc, sampling, b.seed.unwrap_or(i as u64)),
        None => (Vec::new(), dx.powi(D as i32) / ppc as Real),
    };
    if x.is_empty() && shape.is_some() {
        return Err(cx.invalid(
            sp,
            &f("shape"),
            "",
            "the shape is too small to hold any particle at this dx",
        ));
    }
    let v0 = match &b.velocity {
        Some(v) => cx.vector::<D>(v, &f("velocity"))?,
        None => Vector::<D>::zeros(),
    };
    let centroid = x.iter().fold(Vector::<D>::zeros(), |s, p| s + p) / (x.len().max(1)) as Real;
    let omega = match &b.angular_velocity {
        Some(w) => {
            let need = if D == 2 { 1 } else { 3 };
            if w.get_ref().len() != need {
                return Err(cx.invalid(
                    w.span(),
                    &f("angular_velocity"),
                    format!("{:?}", w.get_ref()),
                    format!("needs {need} components for dim = {D}"),
                ));
            }
            if w.get_ref().iter().any(|c| !c.is_finite()) {
                return Err(cx.invalid(
                    w.span(),
                    &f("angular_velocity"),
                    format!("{:?}", w.get_ref()),
                    "components must be finite",
                ));
            }
            w.get_ref().iter().map(|&c| c as Real).collect::<Vec<_>>()
        }
        None => vec![0.0; if D == 2 { 1 } else { 3 }],
    };
    let v: Vec<Vector<D>> = x
        .iter()
        .map(|p| {
            let r = p - centroid;
            let mut v = v0;
            if D == 2 {
                v[0] -= omega[0] * r[1];
                v[1] += omega[0] * r[0];
            } else {
                v[0] += omega[1] * r[2] - omega[2] * r[1];
                v[1] += omega[2] * r[0] - omega[0] * r[2];
                v[2] += omega[0] * r[1] - omega[1] * r[0];
            }
            v
        })
        .collect();
    // Check every sampled particle, then keep this build's part.
    let mut sampled = Sampled {
        full: x.len(),
        kept: Vec::new(),
        max_speed: v.iter().map(|v| v.norm()).fold(0.0, Real::max),
        outside: None,
    };
    for (k, p) in x.iter().enumerate() {
        let at = (name.as_str(), k);
        if let Err(e) = place_check(place, at, p) {
            sampled.outside = Some(e);
            break;
        }
    }
    let keys: Vec<bool> = x
        .iter()
        .map(|p| {
            (place.keep)(
                i,
                firn_sim::place::particle_key(&place.origin, place.dx, place.kernel, p),
            )
        })
        .collect();
    sampled.kept = (0..x.len() as u32).filter(|&k| keys[k as usize]).collect();
    // What a model derives from all of the body's particles (snow's largest hardness) reads
    // `all_x`: the whole sample when only a part is kept.
    let (x, v, all_x): (Vec<Vector<D>>, Vec<Vector<D>>, Option<Vec<Vector<D>>>) =
        if sampled.kept.len() == x.len() {
            (x, v, None)
        } else {
            let (kx, kv) = sampled
                .kept
                .iter()
                .map(|&k| (x[k as usize], v[k as usize]))
                .unzip();
            (kx, kv, Some(x))
        };
    let (material, ms) = match (&b.material, &b.preset) {
        (Some(m), None) => (*m.get_ref(), m.span()),
        (None, Some(p)) => match crate::presets::preset(p.get_ref()) {
            Some(m) => (m, p.span()),
            None => {
                return Err(cx.invalid(
                    p.span(),
                    &f("preset"),
                    format!("{:?}", p.get_ref()),
                    format!("expected one of {:?}", crate::presets::PRESETS),
                ));
            }
        },
        (Some(m), Some(_)) => {
            return Err(cx.invalid(
                m.span(),
                &f("material"),
                "",
                "give either [body.material] or preset, not both",
            ));
        }
        (None, None) => {
            return Err(cx.invalid(
                sp,
                &f("material"),
                "",
                "missing: give [body.material] or a preset",
            ));
        }
    };
    let merr = |e: MaterialError| cx.material_err(ms.clone(), &f("material"), e);
    let body: AnyBody<D> = match material {
        MaterialSpec::Fluid {
            bulk_modulus,
            gamma,
            density,
            viscosity,
        } => {
            let m = Fluid::new(
                bulk_modulus as Real,
                gamma.unwrap_or(7.0) as Real,
                density as Real,
            )
            .map_err(merr)?;
            match viscosity {
                // Only a viscous fluid stores its viscous stress; water keeps only J.
                Some(mu) if mu != 0.0 => {
                    let m = ViscousFluid::new(m, mu as Real, dx).map_err(merr)?;
                    Box::new(Body::new(name, m, x, v, volume))
                }
                _ => Box::new(Body::new(name, m, x, v, volume)),
            }
        }
        MaterialSpec::NeoHookean {
            youngs_modulus,
            poisson_ratio,
            density,
        } => {
            let m = NeoHookean::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
            )
            .map_err(merr)?;
            Box::new(Body::new(name, m, x, v, volume))
        }
        MaterialSpec::FixedCorotated {
            youngs_modulus,
            poisson_ratio,
            density,
        } => {
            let m = FixedCorotated::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
            )
            .map_err(merr)?;
            Box::new(Body::new(name, m, x, v, volume))
        }
        MaterialSpec::Snow {
            youngs_modulus,
            poisson_ratio,
            density,
            critical_compression,
            critical_stretch,
            hardening,
            hardening_range,
            hardness_variation,
            hardness_length,
            hardness_seed,
        } => {
            let p = Snow::stomakhin_2013();
            let m = Snow::new(
                youngs_modulus.map(|x| x as Real).unwrap_or(1.4e5),
                poisson_ratio.map(|x| x as Real).unwrap_or(0.2),
                density.map(|x| x as Real).unwrap_or(p.density),
                critical_compression.map(|x| x as Real).unwrap_or(p.theta_c),
                critical_stretch.map(|x| x as Real).unwrap_or(p.theta_s),
                hardening.map(|x| x as Real).unwrap_or(p.hardening),
            )
            .map_err(merr)?;
            let m = match hardening_range {
                Some([lo, hi]) => m
                    .with_hardening_range(lo as Real, hi as Real)
                    .map_err(merr)?,
                None => m,
            };
            let spread = hardness_variation.unwrap_or(0.0);
            if !(0.0..=2.0).contains(&spread) {
                return Err(cx.invalid(
                    ms,
                    &f("material.hardness_variation"),
                    spread,
                    "must be 0 ..= 2 (the standard deviation of ln h)",
                ));
            }
            if spread == 0.0 {
                // Uniform snow stores no hardness.
                return Ok((Box::new(Body::new(name, m, x, v, volume)), sampled));
            }
            let Some(length) = hardness_length else {
                return Err(cx.invalid(
                    ms,
                    &f("material.hardness_length"),
                    "",
                    "missing: give the correlation length (m) of the hardness field",
                ));
            };
            let length = cx.positive_at(length, ms.clone(), &f("material.hardness_length"))?;
            let seed = hardness_seed.unwrap_or(b.seed.unwrap_or(i as u64));
            let field = RandomField::<D>::new(length, seed);
            // Log-normal, mean 1: h = exp(a n - a^2 / 2).
            let a = spread as Real;
            let h = |p: &Vector<D>| (a * field.at(p) - 0.5 * a * a).exp();
            let hardness: Vec<Real> = x.iter().map(h).collect();
            let max = all_x
                .as_deref()
                .unwrap_or(&x)
                .iter()
                .map(h)
                .fold(1.0, Real::max);
            let m = VariedSnow::new(m, max).map_err(merr)?;
            let states = hardness
                .iter()
                .map(|&h| m.rest_state_with::<D>(h))
                .collect::<Result<Vec<_>, _>>()
                .map_err(merr)?;
            Box::new(Body::with_states(name, m, x, v, volume, states))
        }
        MaterialSpec::VonMises {
            youngs_modulus,
            poisson_ratio,
            density,
            yield_stress,
            hardening_modulus,
        } => {
            let m = VonMises::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
                yield_stress as Real,
                hardening_modulus.unwrap_or(0.0) as Real,
            )
            .map_err(merr)?;
            Box::new(Body::new(name, m, x, v, volume))
        }
        MaterialSpec::Fracture {
            youngs_modulus,
            poisson_ratio,
            density,
            tensile_strength,
            fracture_energy,
        } => {
            // The crack band is one grid cell wide: softening is regularised on dx.
            let m = Fracture::new(
                youngs_modulus as Real,
                poisson_ratio as Real,
                density as Real,
                tensile_strength as Real,
                fracture_energy as Real,
                dx,
            )
            .map_err(merr)?;
            Box::new(Body::new(name, m, x, v, volume))
        }
        MaterialSpec::Sand {
            youngs_modulus,
            poisson_ratio,
            density,
            friction_hardening,
            cohesion,
            volume_correction,
            inertial,
            cone,
        } => {
            let p = Sand::klar_2016();
            let mut m = Sand::new(
                youngs_modulus.map(|x| x as Real).unwrap_or(3.537e5),
                poisson_ratio.map(|x| x as Real).unwrap_or(0.3),
                density.map(|x| x as Real).unwrap_or(p.density),
                friction_hardening
                    .map(|h| h.map(|x| x as Real))
                    .unwrap_or(p.hardening),
                cohesion.unwrap_or(0.0) as Real,
            )
            .map_err(merr)?;
            if cone == Some(ConeSpec::PlaneStrain) {
                m.cone = Cone::PlaneStrain;
            }
            if let Some(r) = inertial {
                let r = Inertial::new(
                    r.grain_diameter as Real,
                    r.delta_mu.unwrap_or(0.26) as Real,
                    r.i0.unwrap_or(0.279) as Real,
                )
                .map_err(|e| cx.material_err(ms.clone(), &f("material.inertial"), e))?;
                m = m.with_inertial(r);
            }
            if volume_correction.unwrap_or(false) {
                Box::new(Body::new(name, CorrectedSand(m), x, v, volume))
            } else {
                Box::new(Body::new(name, m, x, v, volume))
            }
        }
    };
    Ok((body, sampled))
}

fn place_check<const D: usize>(
    place: &Placement<'_, D>,
    at: (&str, usize),
    x: &Vector<D>,
) -> Result<(), firn_sim::SimError> {
    firn_sim::place::check_start(&place.origin, place.dx, place.cells, place.kernel, at, x)
}

/// The shape `spec` of a body or emitter; `f` turns a field name (`shape.min`) into its full
/// path (`body[0].shape.min`) for errors, which point at `sp`.
fn build_shape<const D: usize>(
    cx: &Ctx<'_>,
    spec: &ShapeSpec,
    sp: Range<usize>,
    f: &dyn Fn(&str) -> String,
) -> Result<Shape<D>, SceneError> {
    Ok(match spec {
        ShapeSpec::Box { min, max } => {
            let (lo, hi) = cx.box_corners::<D>((min, max), sp, f)?;
            Shape::Box { min: lo, max: hi }
        }
        ShapeSpec::Sphere { centre, radius } => Shape::Sphere {
            centre: cx.vector_at::<D>(centre, sp.clone(), &f("shape.centre"))?,
            radius: cx.positive_at(*radius, sp.clone(), &f("shape.radius"))?,
        },
        ShapeSpec::Mesh {
            path,
            scale,
            offset,
        } => {
            if D != 3 {
                return Err(cx.invalid(sp, &f("shape.type"), "\"mesh\"", "meshes need dim = 3"));
            }
            let scale = match scale {
                Some(s) => cx.positive_at(*s, sp.clone(), &f("shape.scale"))?,
                None => 1.0,
            };
            let off = match offset {
                Some(o) => cx.vector_at::<3>(o, sp.clone(), &f("shape.offset"))?,
                None => firn_math::Vector3::zeros(),
            };
            let file = cx.path.parent().unwrap_or(Path::new(".")).join(path);
            let mesh = crate::mesh::TriangleMesh::load(&file, scale, off).map_err(|e| {
                cx.invalid(
                    sp.clone(),
                    &f("shape.path"),
                    format!("{:?}", file.display().to_string()),
                    format!("cannot read the mesh: {e}"),
                )
            })?;
            Shape::Mesh(std::sync::Arc::new(mesh))
        }
        ShapeSpec::Cylinder {
            centre,
            radius,
            half_height,
            axis,
        } => {
            if D != 3 {
                return Err(cx.invalid(
                    sp,
                    &f("shape.type"),
                    "\"cylinder\"",
                    "cylinders need dim = 3; use a box in 2D",
                ));
            }
            Shape::Cylinder {
                centre: cx.vector_at::<D>(centre, sp.clone(), &f("shape.centre"))?,
                radius: cx.positive_at(*radius, sp.clone(), &f("shape.radius"))?,
                half_height: cx.positive_at(*half_height, sp.clone(), &f("shape.half_height"))?,
                axis: cx.choice_at(
                    axis.as_deref(),
                    sp.clone(),
                    &f("shape.axis"),
                    &[("x", 0), ("y", 1), ("z", 2)],
                    1,
                )?,
            }
        }
    })
}
