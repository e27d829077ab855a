//! The TOML schema of a scene (serde). Field docs here are the reference for
//! `docs/scene-format.md`.

use serde::Deserialize;
use toml::Spanned;

/// A whole scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Spatial dimension: 2 (plane strain) or 3.
    pub dim: Spanned<u32>,
    /// The simulation box and grid.
    pub domain: DomainSpec,
    /// Time stepping, transfer and forces.
    #[serde(default)]
    pub sim: SimSpec,
    /// Bodies of material (`[[body]]`).
    #[serde(default, rename = "body")]
    pub bodies: Vec<BodySpec>,
    /// Analytic colliders (`[[collider]]`).
    #[serde(default, rename = "collider")]
    pub colliders: Vec<ColliderSpec>,
    /// Continuous emitters (`[[emitter]]`).
    #[serde(default, rename = "emitter")]
    pub emitters: Vec<EmitterSpec>,
    /// What to write per frame.
    #[serde(default)]
    pub output: OutputSpec,
}

/// `[domain]`: the box (m) and grid spacing (m).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner (m).
    pub min: Spanned<Vec<f64>>,
    /// Upper corner (m).
    pub max: Spanned<Vec<f64>>,
    /// Grid spacing (m).
    pub dx: Spanned<f64>,
    /// Wall condition of every face: "sticky", "slip" or "separate" (default).
    #[serde(default)]
    pub walls: Option<Spanned<String>>,
    /// `[domain.wall_kinds]`: per-face conditions that override `walls`.
    #[serde(default)]
    pub wall_kinds: WallKindsSpec,
    /// Wall thickness in grid nodes (default 3).
    #[serde(default)]
    pub wall_thickness: Option<Spanned<i64>>,
}

/// `[domain.wall_kinds]`: the condition of single faces ("sticky", "slip" or "separate"); a face
/// left out takes `domain.walls`. The `z_*` faces exist only in 3D.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallKindsSpec {
    /// Face at the domain's lower x.
    pub x_min: Option<Spanned<String>>,
    /// Face at the domain's upper x.
    pub x_max: Option<Spanned<String>>,
    /// Face at the domain's lower y.
    pub y_min: Option<Spanned<String>>,
    /// Face at the domain's upper y.
    pub y_max: Option<Spanned<String>>,
    /// Face at the domain's lower z (3D only).
    pub z_min: Option<Spanned<String>>,
    /// Face at the domain's upper z (3D only).
    pub z_max: Option<Spanned<String>>,
}

/// `[sim]`: time stepping and numerics.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSpec {
    /// Frames per second of output (default 24).
    pub fps: Option<Spanned<f64>>,
    /// Number of frames to simulate (default 48).
    pub frames: Option<Spanned<i64>>,
    /// "mls" (default), "apic", "pic" or "flip".
    pub transfer: Option<Spanned<String>>,
    /// FLIP fraction for `transfer = "flip"` (default 0.95).
    pub flip_alpha: Option<Spanned<f64>>,
    /// "quadratic" (default) or "cubic".
    pub kernel: Option<Spanned<String>>,
    /// CFL number (default 0.5).
    pub cfl: Option<Spanned<f64>>,
    /// Gravity (m/s^2), default `-9.8` along y.
    pub gravity: Option<Spanned<Vec<f64>>>,
    /// Fixed time step (s); omitted means adaptive.
    pub dt: Option<Spanned<f64>>,
    /// Runaway speed (m/s) for the divergence guard.
    pub max_speed: Option<Spanned<f64>>,
    /// The divergence guard's floor on the volume ratio `J`, in [0, 1) (0: off).
    pub min_volume_ratio: Option<Spanned<f64>>,
    /// Memory budget: bytes, or a size with a unit (`"512 MiB"`, `"8 GiB"`, `"2 GB"`); a scene
    /// whose resource plan needs more is refused before anything is allocated. Default: the
    /// memory the machine has available.
    pub max_memory: Option<Spanned<MemorySpec>>,
    /// Most steps a run may take (default 1e9): a run that would need more is refused.
    pub max_steps: Option<Spanned<i64>>,
}

/// `sim.max_memory`: bytes, or a size with a unit.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum MemorySpec {
    /// Bytes.
    Bytes(u64),
    /// Bytes, written as a float (`8e9`).
    Float(f64),
    /// A size with a unit: `"512 MiB"`, `"8GiB"`, `"2 GB"`.
    Text(String),
}

/// `[[body]]`: a shape filled with particles of one material.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// Name used in logs and errors (default `body<N>`).
    pub name: Option<String>,
    /// The material model and its parameters (or give `preset` instead).
    pub material: Option<Spanned<MaterialSpec>>,
    /// A named material preset (see `presets::PRESETS`) instead of `[body.material]`.
    pub preset: Option<Spanned<String>>,
    /// The region the body fills; omitted for a body that only an emitter fills.
    pub shape: Option<Spanned<ShapeSpec>>,
    /// Particles per grid cell (default 2^D).
    pub particles_per_cell: Option<Spanned<i64>>,
    /// "lattice", "jittered" (default) or "random".
    pub sampling: Option<Spanned<String>>,
    /// Random seed of the sampler (default: the body's index in the file).
    pub seed: Option<u64>,
    /// Initial velocity (m/s).
    pub velocity: Option<Spanned<Vec<f64>>>,
    /// Initial rigid spin about the body's centroid (rad/s): a scalar list of 1 value in 2D,
    /// 3 in 3D.
    pub angular_velocity: Option<Spanned<Vec<f64>>>,
}

/// `[body.material]`: the constitutive model, tagged by `model`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum MaterialSpec {
    /// Weakly compressible fluid.
    Fluid {
        /// Bulk modulus K (Pa).
        bulk_modulus: f64,
        /// Tait exponent (default 7).
        gamma: Option<f64>,
        /// Density (kg/m^3).
        density: f64,
        /// Dynamic viscosity mu (Pa s), default 0 (inviscid: the model stores only J).
        viscosity: Option<f64>,
    },
    /// Neo-Hookean elasticity.
    NeoHookean {
        /// Young's modulus E (Pa).
        youngs_modulus: f64,
        /// Poisson's ratio.
        poisson_ratio: f64,
        /// Density (kg/m^3).
        density: f64,
    },
    /// Fixed-corotated elasticity.
    FixedCorotated {
        /// Young's modulus E (Pa).
        youngs_modulus: f64,
        /// Poisson's ratio.
        poisson_ratio: f64,
        /// Density (kg/m^3).
        density: f64,
    },
    /// Stomakhin et al. 2013 snow; every field defaults to the paper's values.
    Snow {
        /// Young's modulus E0 (Pa), default 1.4e5.
        youngs_modulus: Option<f64>,
        /// Poisson's ratio, default 0.2.
        poisson_ratio: Option<f64>,
        /// Density (kg/m^3), default 400.
        density: Option<f64>,
        /// Critical compression theta_c, default 2.5e-2.
        critical_compression: Option<f64>,
        /// Critical stretch theta_s, default 7.5e-3.
        critical_stretch: Option<f64>,
        /// Hardening coefficient xi, default 10.
        hardening: Option<f64>,
        /// Bounds [h_min, h_max] of the hardening factor exp(xi (1 - J_P)), default none (the
        /// paper); Taichi's snow examples use [0.1, 5].
        hardening_range: Option<[f64; 2]>,
        /// Spread of a per-particle hardness `h = exp(a n(x) - a^2 / 2)` scaling E0 (a smooth
        /// Gaussian random field `n` of unit variance; mean hardness 1), default 0 (uniform).
        hardness_variation: Option<f64>,
        /// Correlation length of that field (m); required when `hardness_variation > 0`.
        hardness_length: Option<f64>,
        /// Seed of that field (default: the body's sampler seed).
        hardness_seed: Option<u64>,
    },
    /// Von Mises (J2) plasticity with linear isotropic hardening (metals).
    VonMises {
        /// Young's modulus E (Pa).
        youngs_modulus: f64,
        /// Poisson's ratio.
        poisson_ratio: f64,
        /// Density (kg/m^3).
        density: f64,
        /// Initial yield stress (Pa).
        yield_stress: f64,
        /// Linear hardening modulus H (Pa), default 0 (perfect plasticity).
        hardening_modulus: Option<f64>,
    },
    /// Brittle fracture by damage (spectral split, crack-band softening on the grid spacing).
    Fracture {
        /// Young's modulus E (Pa).
        youngs_modulus: f64,
        /// Poisson's ratio.
        poisson_ratio: f64,
        /// Density (kg/m^3).
        density: f64,
        /// Tensile strength f_t (Pa): damage starts at the strain f_t / E.
        tensile_strength: f64,
        /// Fracture energy G_f (J/m^2) dissipated per unit crack area.
        fracture_energy: f64,
    },
    /// Klar et al. 2016 Drucker-Prager sand; every field defaults to the paper's values.
    Sand {
        /// Young's modulus E (Pa), default 3.537e5.
        youngs_modulus: Option<f64>,
        /// Poisson's ratio, default 0.3.
        poisson_ratio: Option<f64>,
        /// Density (kg/m^3), default 2200.
        density: Option<f64>,
        /// Friction-angle hardening [h0 deg, h1 deg, h2, h3 deg], default [35, 9, 0.2, 10].
        friction_hardening: Option<[f64; 4]>,
        /// Cohesion (Pa): the isotropic tension the cone's apex carries, default 0 (dry sand).
        cohesion: Option<f64>,
        /// Tampubolon et al. 2017's volume correction (default false): sand pulled apart
        /// compacts back to its density instead of keeping the gained volume.
        volume_correction: Option<bool>,
        /// `[body.material.inertial]`: rate-dependent friction (mu(I), Jop et al. 2006), off
        /// by default.
        inertial: Option<InertialSpec>,
        /// How the friction angle sets the cone: `"compression"` (Klar 2016, default) or
        /// `"plane-strain"` (the same flow friction in 2D and 3D).
        cone: Option<ConeSpec>,
    },
}

/// `cone` of a `sand` body: which Drucker-Prager cone a friction angle means.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ConeSpec {
    /// Klar 2016's cone through Mohr-Coulomb's triaxial-compression corners.
    Compression,
    /// The cone that flows like Mohr-Coulomb in plane strain, alike in 2D and 3D.
    PlaneStrain,
}

/// `[body.material.inertial]`: the mu(I) rheology of dense granular flow on a `sand` body.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertialSpec {
    /// Grain diameter d (m), > 0.
    pub grain_diameter: f64,
    /// Friction rise at large inertial number, `mu_2 - mu_s` (>= 0), default 0.26.
    pub delta_mu: Option<f64>,
    /// Inertial number of half the rise, `I_0` (> 0), default 0.279.
    pub i0: Option<f64>,
}

/// `[body.shape]`: the region a body fills, tagged by `type`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// Axis-aligned box.
    Box {
        /// Lower corner (m).
        min: Vec<f64>,
        /// Upper corner (m).
        max: Vec<f64>,
    },
    /// Sphere (disc in 2D).
    Sphere {
        /// Centre (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
    },
    /// Inside of a closed triangle mesh from an OBJ file (3D only).
    Mesh {
        /// OBJ file, relative to the scene file's folder.
        path: String,
        /// Uniform scale applied to the vertices (default 1).
        scale: Option<f64>,
        /// Translation applied after scaling (m), default zero.
        offset: Option<Vec<f64>>,
    },
    /// Cylinder (3D only).
    Cylinder {
        /// Centre of the axis segment (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
        /// Half of the length along the axis (m).
        half_height: f64,
        /// Axis: "x", "y" (default) or "z".
        axis: Option<String>,
    },
}

/// `[[collider]]`: an analytic obstacle.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColliderSpec {
    /// Geometry (`[collider.shape]`).
    pub shape: Spanned<ColliderShapeSpec>,
    /// "sticky", "slip", "separate" (default) or "clamped" (sticky at second order in dx).
    pub contact: Option<Spanned<String>>,
    /// Coulomb friction coefficient (default 0).
    pub friction: Option<Spanned<f64>>,
    /// Constant velocity (m/s), default at rest.
    pub velocity: Option<Spanned<Vec<f64>>>,
}

/// Collider geometry, tagged by `type`.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ColliderShapeSpec {
    /// Half-space below a plane.
    Plane {
        /// A point on the plane (m).
        point: Vec<f64>,
        /// Normal pointing out of the solid (normalised on load).
        normal: Vec<f64>,
    },
    /// Solid box.
    Box {
        /// Lower corner (m).
        min: Vec<f64>,
        /// Upper corner (m).
        max: Vec<f64>,
    },
    /// Solid sphere.
    Sphere {
        /// Centre (m).
        centre: Vec<f64>,
        /// Radius (m).
        radius: f64,
    },
}

/// `[[emitter]]`: a source region (a box `min`/`max`, or `[emitter.shape]`) pouring
/// particles of a body.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterSpec {
    /// Name of the body that receives the particles.
    pub body: Spanned<String>,
    /// Source box lower corner (m).
    pub min: Option<Spanned<Vec<f64>>>,
    /// Source box upper corner (m).
    pub max: Option<Spanned<Vec<f64>>>,
    /// Source shape (box, sphere, cylinder or mesh), instead of `min`/`max`.
    pub shape: Option<Spanned<ShapeSpec>>,
    /// Emitted volume per second (m^3/s; m^2/s in 2D).
    pub flow_rate: Spanned<f64>,
    /// Velocity of the emitted material (m/s), default at rest.
    pub velocity: Option<Spanned<Vec<f64>>>,
    /// Start time (s), default 0.
    pub start: Option<Spanned<f64>>,
    /// Stop time (s), default never.
    pub stop: Option<Spanned<f64>>,
}

/// `[output]`: what `firn run` writes per frame.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write `particles_NNNN.ply` (default true).
    #[serde(default = "yes")]
    pub ply: bool,
    /// Write `preview_NNNN.png` (default true).
    #[serde(default = "yes")]
    pub preview: bool,
    /// Preview size in pixels (default [640, 480]).
    #[serde(default)]
    pub preview_size: Option<Spanned<[u32; 2]>>,
    /// What colours the previews: "body" (default) or a field, "speed" or a per-particle
    /// scalar of the scene's models ("J", "jp", "damage", "plastic_strain").
    #[serde(default)]
    pub preview_colour: Option<Spanned<String>>,
    /// Write `volume_NNNN.vdb` (density, velocity, surface level set; default true).
    #[serde(default = "yes")]
    pub vdb: bool,
    /// VDB voxel size (m, default the grid spacing dx).
    #[serde(default)]
    pub voxel_size: Option<Spanned<f64>>,
    /// Extra per-particle scalars written as VDB float grids, e.g. ["damage", "jp"].
    #[serde(default)]
    pub vdb_extras: Option<Spanned<Vec<String>>>,
    /// Write a checkpoint every this many frames (default 10; 0 = only at the end of the run).
    #[serde(default)]
    pub checkpoint_every: Option<Spanned<i64>>,
    /// Write `particles_NNNN.vtu` and the `particles.pvd` collection for ParaView (default
    /// false).
    #[serde(default)]
    pub vtk: bool,
    /// Opt-in PLY columns: any of "stress", "strain", "pressure", "von_mises_stress", "speed"
    /// (default none).
    #[serde(default)]
    pub ply_fields: Option<Spanned<Vec<String>>>,
    /// Naming conventions of the files: "firn" (default) or "houdini".
    #[serde(default)]
    pub profile: Option<Spanned<String>>,
}

fn yes() -> bool {
    true
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            ply: true,
            preview: true,
            preview_size: None,
            preview_colour: None,
            vdb: true,
            voxel_size: None,
            vdb_extras: None,
            checkpoint_every: None,
            vtk: false,
            ply_fields: None,
            profile: None,
        }
    }
}
