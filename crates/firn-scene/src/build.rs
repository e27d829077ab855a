//! From a parsed [`Scene`] to a [`Simulation`], validating every value on the way: the
//! settings, the bodies and emitters (without particles), the output, then the resource plan,
//! and only then the particles.

use crate::bodies::{Placement, Prepared, prepare, sample_body};
use crate::ctx::Ctx;
use crate::emitters::{EmitterPlan, prepare_emitters};
use crate::error::SceneError;
use crate::format::{ColliderShapeSpec, Scene, ShapeSpec};
use crate::output::{OutputSettings, PlyField, Profile, output};
use crate::resources::{ResourcePlan, check_fields, plan};
use crate::sampler::Shape;
use crate::settings::{Settings, settings};
use firn_material::{FixedCorotated, Snapshot};
use firn_math::{Real, Vector};
use firn_sim::{AnyBody, Collider, ColliderShape, ContactKind, SimConfig, Simulation};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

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
    /// What colours the previews: `None` by body, else the field `speed` or a per-particle
    /// scalar (`J` or a column of the scene's models).
    pub preview_colour: Option<String>,
    /// Write VDB volumes per frame.
    pub vdb: bool,
    /// VDB voxel size (m).
    pub voxel_size: Real,
    /// Per-particle scalars written as extra VDB float grids.
    pub vdb_extras: Vec<String>,
    /// Checkpoint every this many frames (0 = only at the end).
    pub checkpoint_every: u32,
    /// Write VTK (`.vtu` per frame, the `.pvd` collection).
    pub vtk: bool,
    /// Opt-in PLY columns, in the scene's order.
    pub ply_fields: Vec<PlyField>,
    /// Naming conventions of the files.
    pub profile: Profile,
}

/// A scene read and checked, before any particle is sampled.
struct Checked<const D: usize> {
    set: Settings<D>,
    bodies: Vec<Prepared<D>>,
    emitters: Vec<EmitterPlan<D>>,
    output: OutputSettings,
    plan: ResourcePlan,
}

impl Scene {
    /// Parse a scene from TOML text; `path` is used in error messages.
    pub fn parse(src: &str, path: &Path) -> Result<Scene, SceneError> {
        toml::from_str(src).map_err(|e| SceneError::Parse {
            path: path.to_path_buf(),
            field: e
                .span()
                .and_then(|sp| crate::locate::field_at(src, sp.start)),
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

    /// The resources the scene needs in dimension `D` (which must equal `dim`), from the file
    /// alone: every value is checked as [`Scene::build`] checks it, meshes are read, and
    /// nothing is sampled. [`Scene::build`] refuses a scene whose plan exceeds the memory
    /// budget or the step limit; this returns the plan either way.
    pub fn plan<const D: usize>(&self, src: &str, path: &Path) -> Result<ResourcePlan, SceneError>
    where
        FixedCorotated: Snapshot<D>,
    {
        Ok(self.check::<D>(&Ctx { path, src })?.plan)
    }

    fn check<const D: usize>(&self, cx: &Ctx<'_>) -> Result<Checked<D>, SceneError>
    where
        FixedCorotated: Snapshot<D>,
    {
        if self.dimension(cx.src, cx.path)? != D {
            return Err(cx.invalid(
                self.dim.span(),
                "dim",
                self.dim.get_ref(),
                format!("this build is for dim = {D}"),
            ));
        }
        let set = settings::<D>(self, cx)?;
        check_fields(self, cx)?;
        let bodies = self
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| prepare::<D>(cx, i, b, &set))
            .collect::<Result<Vec<_>, _>>()?;
        let emitters = prepare_emitters(cx, self, &bodies, &set)?;
        let output = output(cx, self, &set, &bodies)?;
        let plan = plan(self, &set, &bodies, &emitters, &output);
        Ok(Checked {
            set,
            bodies,
            emitters,
            output,
            plan,
        })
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
        let Checked {
            set,
            bodies: prepared,
            emitters: planned,
            output: out,
            plan,
        } = self.check::<D>(&cx)?;
        plan.check(&cx, self, &prepared, &planned)?;
        let colliders = colliders::<D>(self, &cx)?;
        let place = Placement {
            origin: set.min,
            dx: set.dx,
            cells: set.cells,
            kernel: set.kernel,
            keep,
        };
        let volumes: Vec<Real> = prepared.iter().map(|b| b.particle_volume(set.dx)).collect();
        let mut bodies: Vec<AnyBody<D>> = Vec::new();
        let (mut next_id, mut initial_speed, mut outside) = (0u64, 0.0 as Real, None);
        for p in prepared {
            let (mut body, sampled) = sample_body::<D>(&cx, p, &place)?;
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
        let emitters = planned
            .into_iter()
            .enumerate()
            .map(|(k, e)| {
                let v = volumes[e.body];
                e.into_emitter(k, v)
            })
            .collect();
        let config = SimConfig {
            domain_min: arr(set.min),
            domain_max: arr(set.max),
            dx: set.dx,
            gravity: arr(set.gravity),
            transfer: set.transfer,
            kernel: set.kernel,
            cfl: set.cfl,
            fixed_dt: set.fixed_dt,
            walls: set.walls,
            colliders,
            emitters,
            max_speed: set.max_speed,
            min_volume_ratio: set.min_volume_ratio,
            lanes: firn_sim::Lanes::default(),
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
        Ok(BuiltScene {
            sim,
            fps: set.fps,
            frames: set.frames,
            ply: out.ply,
            preview: out.preview,
            preview_size: out.preview_size,
            preview_colour: out.preview_colour,
            vdb: out.vdb,
            voxel_size: out.voxel_size,
            vdb_extras: out.vdb_extras,
            checkpoint_every: out.checkpoint_every,
            vtk: out.vtk,
            ply_fields: out.ply_fields,
            profile: out.profile,
        })
    }
}

/// The `[[collider]]`s.
fn colliders<const D: usize>(scene: &Scene, cx: &Ctx<'_>) -> Result<Vec<Collider<D>>, SceneError> {
    let mut colliders = Vec::new();
    for (i, c) in scene.colliders.iter().enumerate() {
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
                ("clamped", ContactKind::Clamped),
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
    Ok(colliders)
}

pub(crate) fn arr<const D: usize>(v: Vector<D>) -> [Real; D] {
    let mut a = [0.0; D];
    a.copy_from_slice(v.as_slice());
    a
}

/// The shape `spec` of a body or emitter; `f` turns a field name (`shape.min`) into its full
/// path (`body[0].shape.min`) for errors, which point at `sp`.
pub(crate) fn build_shape<const D: usize>(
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
