//! The block-sparse background grid of firn and the binning of particles into its blocks.
//!
//! Space is cut into blocks of `4^D` nodes (SPGrid-style tiles, Setaluri et al. 2014). Only
//! blocks that particles touch exist: a hashbrown map takes a block key to a slot in a dense
//! arena whose SoA channels (mass, momentum / velocity, ...) are reused from step to step, so
//! memory and time follow the occupied volume, not the domain.
//!
//! Particles are binned by the block of their stencil's first node ([`Binning`]); a particle in
//! block `B` writes only into blocks `B + {0,1}^D`, so each particle block scatters into a private
//! `8^D`-node tile ([`TILE_SIDE`]) without races, and the grid sums the tiles in a fixed order
//! ([`SparseGrid::gather_tiles`]). That keeps P2G deterministic on any thread count without
//! atomics or `unsafe`.

mod binning;
mod channels;
mod grid;
mod key;
mod tiles;

pub use binning::{Binning, FAR, delta_code, stay_code};
pub use channels::{Channels, TileOrder};
pub use grid::{Ownership, SparseGrid, TileSource, offset};
pub use key::{BLOCK_BITS, BLOCK_SIDE, BlockKey, TILE_SIDE, nodes_per_block, nodes_per_tile};
pub use tiles::{NOT_KEPT, Tiles};
