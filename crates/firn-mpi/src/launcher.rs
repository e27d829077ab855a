//! What a launcher (`mpirun`, `mpiexec`, `srun`) tells a process in its environment; always
//! built, so a binary without MPI can refuse to run as N copies of one rank.

/// Environment variables in which launchers announce the number of ranks they started, most
/// specific first: Open MPI, MPICH/Intel MPI (Hydra, PMI-1/2), PMIx (Slurm, PRRTE), MVAPICH2.
pub const LAUNCHER_SIZE_VARS: [&str; 4] = [
    "OMPI_COMM_WORLD_SIZE",
    "PMI_SIZE",
    "PMIX_SIZE",
    "MV2_COMM_WORLD_SIZE",
];

/// The launcher's announced size and the variable that announced it, if any.
pub(crate) fn launcher_env() -> Option<(&'static str, usize)> {
    LAUNCHER_SIZE_VARS.iter().find_map(|&var| {
        let n = std::env::var(var).ok()?.trim().parse::<usize>().ok()?;
        (n > 0).then_some((var, n))
    })
}

/// The number of ranks a launcher announced in this process's environment (the first of
/// [`LAUNCHER_SIZE_VARS`] that holds a positive integer), `None` when no launcher started it.
pub fn launched_size() -> Option<usize> {
    launcher_env().map(|(_, n)| n)
}

/// Environment variables in which launchers announce the ranks started on this node.
pub const LOCAL_SIZE_VARS: [&str; 3] = [
    "OMPI_COMM_WORLD_LOCAL_SIZE",
    "MPI_LOCALNRANKS",
    "MV2_COMM_WORLD_LOCAL_SIZE",
];

/// Worker threads for this rank: `requested` when it is not 0, else this machine's cores
/// divided by the ranks a launcher started on it (all cores without a launcher).
pub fn threads_per_rank(requested: usize) -> usize {
    if requested > 0 {
        return requested;
    }
    let local = LOCAL_SIZE_VARS
        .iter()
        .find_map(|v| std::env::var(v).ok()?.trim().parse::<usize>().ok())
        .filter(|&n| n > 0);
    match local {
        Some(n) => {
            let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
            (cores / n).max(1)
        }
        None => 0,
    }
}
