//! Domain decomposition for firn.
//!
//! Ranks own contiguous ranges of block keys along the Morton curve ([`Partition`]); every
//! particle lives on the owner of its particle block. [`DistributedHalo`] plugs into
//! [`firn_sim::Simulation::step_with`]: ghost P2G sums go up the rank order and are folded by
//! their owners in the one-process order, velocities come back down, particles migrate with an
//! order-preserving merge, and faults and the time step are agreed with a max reduction. The
//! result is the same bits as a one-process run, for any rank count and partition.
//!
//! Transports implement [`Comm`]: [`local`] (ranks as threads, always built) and, with the
//! cargo feature `mpi`, `mpi_comm` over rsmpi.

mod comm;
pub mod gather;
mod halo;
pub mod launcher;
pub mod local;
pub mod partition;
mod wire;

pub use comm::{Comm, CommExt, Traffic};
pub use halo::{DistributedHalo, HaloStats, Rebalance};
pub use local::LocalComm;
pub use partition::{Partition, PartitionError};
#[cfg(feature = "mpi")]
pub mod mpi_comm;
