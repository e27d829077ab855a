//! Constitutive models of firn.
//!
//! A model says which per-particle state it needs ([`Constitutive::State`]: a fluid stores only
//! its volume ratio `J`, an elastic solid its deformation gradient `F`; plastic models add their
//! own), how that state advances under a velocity gradient (including any return mapping), and the
//! Kirchhoff stress `tau = P F^T` it produces. The stepper is generic over the model, so the inner
//! loops are monomorphised per material with no branches on the material kind.

mod energy;
#[cfg(test)]
mod energy_tests;
mod error;
mod fixed_corotated;
mod fluid;
mod fracture;
mod hencky;
mod lame;
mod model;
mod neo_hookean;
mod plastic_lanes;
mod sand;
mod snapshot;
mod snow;
mod viscous;
mod von_mises;

pub use error::MaterialError;
pub use fixed_corotated::{Corotated3, FixedCorotated};
pub use fluid::Fluid;
pub use fracture::{Fracture, FractureState};
pub use hencky::{Projected, hencky_strain, volumetric_strain};
pub use lame::Lame;
pub use model::{Constitutive, Failure};
pub use neo_hookean::NeoHookean;
pub use sand::{Cone, CorrectedSand, CorrectedSandState, Inertial, Sand, SandState};
pub use snapshot::{Column, DAMAGE, JP, PLASTIC_STRAIN, Snapshot};
pub use snow::{Snow, SnowState, VariedSnow, VariedSnowState};
pub use viscous::{ViscousFluid, ViscousState};
pub use von_mises::{VonMises, VonMisesState};
