//! The MPM stepper of firn.
//!
//! One [`Simulation::step`] is: P2G (each particle block scatters mass and momentum into its
//! private tile; [`firn_grid::SparseGrid::fold_wave`] sums tiles into the sparse grid, a wave of
//! blocks at a time, [`waves`]), the
//! grid update (momentum to velocity, gravity, domain walls, colliders), and G2P (gather velocity
//! and its gradient, update the material state with its return mapping, advect, re-bin). The
//! transfer scheme ([`Transfer`]: MLS-MPM, APIC, PIC, FLIP blend) and kernel are chosen per scene.
//!
//! Bodies ([`Body`]) hold their particles as flat arrays and the exact state of their material;
//! they share the grid, which is how materials interact. Every parallel loop writes disjoint data
//! and reduces in a fixed order, so a scene gives the same bits on any thread count.
//!
//! Parallelism is explicit: the caller hands a [`rayon::ThreadPool`] to [`Simulation::new`].

mod batch;
mod body;
mod clamp;
mod collider;
mod config;
mod diagnostics;
mod emitter;
mod error;
mod fast;
mod grid_update;
pub mod halo;
mod kept;
mod lanes;
pub mod migrate;
mod overlap;
mod permute;
pub mod place;
mod report;
mod simulation;
mod slots;
pub mod snapshot;
mod state;
mod stencil;
mod step;
#[cfg(test)]
mod test_rng;
pub mod transfer;
pub mod waves;

pub use body::{AnyBody, Body, BodyDyn, ParticleTensor};
pub use collider::{Collider, ColliderShape, ContactKind};
pub use config::{DEFAULT_MIN_VOLUME_RATIO, Face, Lanes, SimConfig, Transfer, WallKind, Walls};
pub use diagnostics::Diagnostics;
pub use emitter::{EmissionTooLarge, Emitter, InsideTest, MAX_EMITTED_PER_STEP};
pub use error::SimError;
pub use halo::{Candidate, Halo, Serial};
pub use migrate::{Part, PartSrc};
pub use simulation::{Simulation, StepStats};
pub use snapshot::{StateReader, StateWriter};
