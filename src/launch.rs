//! Starting as one rank of a distributed run: the communicator a launcher (`mpirun`) set up,
//! or none for a plain one-process run.

use firn_mpi::Comm;

/// Why this process cannot take part in the run its launcher started.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LaunchError {
    /// A launcher started several ranks but this binary has no MPI: each copy would run the
    /// whole scene alone and write the same files.
    #[error(
        "started by a launcher as one of {0} ranks, but this firn was built without MPI; \
         rebuild with `cargo build --release --features mpi` (needs libopenmpi-dev and \
         libclang-dev) or run without mpirun"
    )]
    NoMpi(usize),
    /// The MPI transport refused to start (e.g. another MPI's launcher).
    #[cfg(feature = "mpi")]
    #[error(transparent)]
    Mpi(#[from] firn_mpi::mpi_comm::LaunchError),
}

/// The world communicator when a launcher started this process with more than one rank,
/// `None` for a one-process run (also under `mpirun -n 1`). With the `mpi` feature it also
/// makes a panic on any rank end the whole job.
pub fn world() -> Result<Option<Box<dyn Comm>>, LaunchError> {
    #[cfg(feature = "mpi")]
    {
        firn_mpi::mpi_comm::install_abort_on_panic();
        Ok(firn_mpi::mpi_comm::init()?
            .filter(|c| c.size() > 1)
            .map(|c| Box::new(c) as Box<dyn Comm>))
    }
    #[cfg(not(feature = "mpi"))]
    match firn_mpi::launcher::launched_size() {
        Some(n) if n > 1 => Err(LaunchError::NoMpi(n)),
        _ => Ok(None),
    }
}
