//! Scene files for firn: a TOML description of the domain, bodies, colliders and output, the
//! particle samplers that fill shapes, and the builder that turns a scene into a running
//! [`firn_sim::Simulation`].
//!
//! The format is documented in `docs/scene-format.md`. Every error names the file, the line and
//! column, and the field; unknown fields are refused, so a typo never passes silently.

mod bodies;
mod build;
mod ctx;
mod emitters;
mod error;
mod field;
mod format;
mod locate;
mod mesh;
mod model;
mod output;
mod presets;
mod resources;
mod sampler;
mod settings;

pub use build::BuiltScene;
pub use error::SceneError;
pub use field::RandomField;
pub use format::{
    BodySpec, ColliderShapeSpec, ColliderSpec, ConeSpec, DomainSpec, EmitterSpec, InertialSpec,
    MaterialSpec, MemorySpec, OutputSpec, Scene, ShapeSpec, SimSpec, WallKindsSpec,
};
pub use mesh::{MAX_MESH_BYTES, TriangleMesh};
pub use output::{PlyField, Profile};
pub use presets::{PRESETS, preset};
pub use resources::{
    BodyUse, BudgetSource, DEFAULT_MAX_STEPS, EmitterUse, ResourcePlan, SceneNumerics,
    available_memory, fmt_bytes, parse_bytes,
};
pub use sampler::{Sampling, Shape, sample};

/// The most frames a scene may have (`sim.frames`, and `firn run --frames`).
pub const MAX_FRAMES: u32 = 1_000_000;

/// The built-in default scene of `firn run`: a snowball thrown down at a wall breaks on impact.
pub const DEFAULT_SCENE: &str = include_str!("default_scene.toml");
