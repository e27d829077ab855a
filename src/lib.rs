//! firn: Material Point Method simulation of snow, sand, elastic solids and fluids.
//!
//! This facade re-exports the crates of the workspace, each as a module with its own pages, and
//! holds the drivers behind the `firn` command line: [`run`](mod@run) (simulate a scene and
//! write frames), [`render`](mod@render) (contact sheets and animations of a run's previews),
//! [`bench`](mod@bench) (throughput cases) and the verification cases of
//! [`validate`](mod@validate).
//!
//! | module | what | start at |
//! |---|---|---|
//! | [`sim`] | the stepper: bodies, grid transfers, colliders, walls, emitters | [`sim::Simulation`], [`sim::Body`], [`sim::SimConfig`] |
//! | [`material`] | constitutive models | [`material::Snow`], [`material::Sand`], [`material::Fracture`], [`material::Fluid`], [`material::Constitutive`] |
//! | [`scene`] | TOML scenes, shapes and samplers | [`scene::Scene`], [`scene::sample`] |
//! | [`io`] | OpenVDB, PLY and PNG writers, atomic writes | [`io::write_vdb`], [`io::write_ply`], [`io::write_atomic`] |
//! | [`grid`] | the block-sparse grid and particle binning | [`grid::SparseGrid`] |
//! | [`math`] | kernels, SVD, the `Vector`/`Matrix` aliases | [`math::Vector`], [`math::KernelKind`] |
//! | [`mpi`] | domain decomposition: transports, partition, halo | [`mpi::Comm`] |
//! | [`validate`](mod@validate) | verification cases against analytic and published results | [`validate::run_case`] |
//! | [`study`] | studies of numerical settings: error against dx, cost, fitted orders | [`study::run_study`] |
//!
//! [`prelude`] holds what most programs need, [`rayon`] included (the caller owns the thread
//! pool). A whole scene from its TOML text:
//!
//! ```no_run
//! use firn::prelude::*;
//! use std::sync::Arc;
//!
//! let pool = Arc::new(ThreadPoolBuilder::new().num_threads(2).build().unwrap());
//! let scene = Scene::parse(firn::scene::DEFAULT_SCENE, "default.toml".as_ref()).unwrap();
//! let mut built = scene.build::<3>(firn::scene::DEFAULT_SCENE, "default.toml".as_ref(), pool).unwrap();
//! built.sim.advance_to(1.0 / 24.0).unwrap();
//! ```
//!
//! Signatures on the re-exported pages spell nalgebra's types out (`Matrix<f32, Const<D>,
//! Const<1>, ArrayStorage<f32, D, 1>>` is [`math::Vector<D>`]): rustdoc drops type aliases
//! from items inlined across crates (rust-lang/rust#15823). `cargo doc --workspace --no-deps`
//! documents each crate on its own, with the aliases as written.

pub mod advise;
pub mod bench;
pub mod checkpoint;
pub mod checkpoint_parts;
pub mod claim;
mod frame;
mod info;
pub mod launch;
pub mod lock;
pub mod out_dir;
pub mod parts;
pub mod plan;
mod preview;
mod progress;
pub mod render;
mod resume;
mod resume_whole;
pub mod run;
pub mod scaling;
pub mod stepper;
pub mod study;
pub mod sweep;
pub mod versus;
mod volume;

#[doc(inline)]
pub use firn_grid as grid;
#[doc(inline)]
pub use firn_io as io;
#[doc(inline)]
pub use firn_material as material;
#[doc(inline)]
pub use firn_math as math;
#[doc(inline)]
pub use firn_mpi as mpi;
#[doc(inline)]
pub use firn_scene as scene;
#[doc(inline)]
pub use firn_sim as sim;
#[doc(inline)]
pub use firn_validate as validate;

pub use rayon;

/// The types most programs need.
pub mod prelude {
    pub use firn_material::{
        Constitutive, FixedCorotated, Fluid, Fracture, NeoHookean, Sand, Snow, VonMises,
    };
    pub use firn_math::{KernelKind, Matrix, Real, Vector};
    pub use firn_scene::{Sampling, Scene, Shape, sample};
    pub use firn_sim::{
        AnyBody, Body, BodyDyn, Collider, ColliderShape, ContactKind, SimConfig, SimError,
        Simulation, Transfer, WallKind, Walls,
    };
    pub use rayon::{ThreadPool, ThreadPoolBuilder};
}

/// The README's Rust snippets, compiled and run as doc tests so they stay true to the API.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
