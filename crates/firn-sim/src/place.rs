//! Where a particle belongs, computed from the domain alone (before any simulation exists):
//! its particle block, and whether its kernel stencil starts on the grid. A scene builder that
//! keeps only one rank's particles uses these on every sampled particle.

use crate::body::block_of;
use crate::error::SimError;
use firn_grid::BlockKey;
use firn_math::{KernelKind, Real, Vector};

/// The key of the particle block of a particle at `x` (the block of its stencil's first
/// node), in a domain whose node 0 is at `origin`, `dx` apart.
pub fn particle_key<const D: usize>(
    origin: &Vector<D>,
    dx: Real,
    kernel: KernelKind,
    x: &Vector<D>,
) -> BlockKey {
    BlockKey::from_coord(block_of(x, origin, 1.0 / dx, kernel))
}

/// Particle `i` of body `name` at `x` must start with its whole stencil on the domain's nodes
/// `0 ..= cells`: the error [`crate::Simulation::new`] gives otherwise.
pub fn check_start<const D: usize>(
    origin: &Vector<D>,
    dx: Real,
    cells: [i32; D],
    kernel: KernelKind,
    (name, i): (&str, usize),
    x: &Vector<D>,
) -> Result<(), SimError> {
    let reach = (kernel.width() as Real - 1.0) * 0.5;
    let xg = (x - origin) * (1.0 / dx);
    if (0..D).any(|a| !(xg[a] >= reach && xg[a] <= cells[a] as Real - reach)) {
        return Err(SimError::Config {
            field: "body",
            value: format!("`{name}` particle {i} at {:?}", x.as_slice()),
            reason: format!(
                "starts within {reach} cells of the domain boundary, where its kernel stencil \
                 would leave the grid; move the body inward"
            ),
        });
    }
    Ok(())
}
