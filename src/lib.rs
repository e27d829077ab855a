//! firn: Material Point Method simulation of snow, sand, elastic solids and fluids.
//!
//! This facade re-exports the crates of the workspace and holds the drivers behind the `firn`
//! command line: [`run`] (simulate a scene and write frames), [`render`] (contact sheets and
//! animations of a run's previews), [`bench`] (throughput cases) and
//! the verification cases of [`validate`].
//!
//! ```no_run
//! use firn::prelude::*;
//! let pool = std::sync::Arc::new(rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap());
//! let scene = Scene::parse(firn::scene::DEFAULT_SCENE, "default.toml".as_ref()).unwrap();
//! let mut built = scene.build::<3>(firn::scene::DEFAULT_SCENE, "default.toml".as_ref(), pool).unwrap();
//! built.sim.advance_to(1.0 / 24.0).unwrap();
//! ```

pub mod bench;
pub mod checkpoint;
mod frame;
pub mod launch;
pub mod lock;
pub mod out_dir;
pub mod parts;
pub mod plan;
pub mod render;
pub mod run;
pub mod stepper;

pub use firn_grid as grid;
pub use firn_io as io;
pub use firn_material as material;
pub use firn_math as math;
pub use firn_mpi as mpi;
pub use firn_scene as scene;
pub use firn_sim as sim;
pub use firn_validate as validate;

/// The types most programs need.
pub mod prelude {
    pub use firn_material::{Constitutive, FixedCorotated, Fluid, NeoHookean};
    pub use firn_math::{KernelKind, Matrix, Real, Vector};
    pub use firn_scene::{Sampling, Scene, Shape, sample};
    pub use firn_sim::{
        AnyBody, Body, BodyDyn, Collider, ColliderShape, ContactKind, SimConfig, SimError,
        Simulation, Transfer, WallKind, Walls,
    };
}
