//! How `firn run` advances a scene: in one process, or as one rank of a distributed run that
//! gathers onto rank 0 for output (the same files, byte for byte) or, with `--parts`, writes
//! its own share.

use firn_mpi::gather::gather_to_root;
use firn_mpi::{Comm, CommExt, DistributedHalo, Rebalance};
use firn_scene::BuiltScene;
use firn_sim::{SimError, Simulation};

/// Max over mean load above which a distributed run re-partitions at a frame.
pub const REBALANCE_ABOVE: f64 = 1.2;

/// One process, or one rank with its halo (and on rank 0 the whole scene for output).
pub enum Stepper<const D: usize> {
    /// Everything here.
    Serial,
    /// One rank of several.
    Distributed {
        /// This rank's halo (owns the communicator).
        halo: Box<DistributedHalo<Box<dyn Comm>>>,
        /// Rank 0: a simulation of the whole scene the ranks' particles are gathered into.
        whole: Option<Box<BuiltScene<D>>>,
    },
}

impl<const D: usize> Stepper<D> {
    /// This rank's share of `sim` under `part`, or, with `None`, under the balanced partition
    /// of `sim` (which then holds the whole scene or a whole restored state); `whole` builds
    /// the scene (without particles) that rank 0 gathers into for output.
    pub fn distributed(
        comm: Box<dyn Comm>,
        sim: &mut Simulation<D>,
        part: Option<firn_mpi::Partition>,
        whole: impl FnOnce() -> Option<BuiltScene<D>>,
    ) -> Result<Self, SimError> {
        let rank = comm.rank();
        let policy = Rebalance::Threshold {
            max_imbalance: REBALANCE_ABOVE,
        };
        let halo = match part {
            Some(p) => DistributedHalo::new(comm, p, policy, sim)?,
            None => DistributedHalo::balanced(comm, policy, sim)?,
        };
        Ok(Stepper::Distributed {
            halo: Box::new(halo),
            whole: if rank == 0 {
                whole().map(Box::new)
            } else {
                None
            },
        })
    }

    /// This rank (0 in one process).
    pub fn rank(&self) -> usize {
        match self {
            Stepper::Serial => 0,
            Stepper::Distributed { halo, .. } => halo.partition_rank(),
        }
    }

    /// Whether this process writes files (one process, or rank 0).
    pub fn writes(&self) -> bool {
        self.rank() == 0
    }

    /// Step `sim` to time `t`.
    pub fn advance_to(&mut self, sim: &mut Simulation<D>, t: f64) -> Result<u64, SimError> {
        match self {
            Stepper::Serial => sim.advance_to(t),
            Stepper::Distributed { halo, .. } => sim.advance_to_with(t, halo.as_mut()),
        }
    }

    /// Once per frame: re-partition when the load is out of balance.
    pub fn rebalance(&mut self, sim: &mut Simulation<D>) {
        if let Stepper::Distributed { halo, .. } = self {
            halo.rebalance(sim.bodies_mut(), false);
        }
    }

    /// Particles over all ranks.
    pub fn total_particles(&mut self, sim: &Simulation<D>) -> usize {
        match self {
            Stepper::Serial => sim.num_particles(),
            Stepper::Distributed { halo, .. } => halo
                .comm()
                .all_gather_u64(&[sim.num_particles() as u64])
                .iter()
                .map(|v| v.first().copied().unwrap_or(0) as usize)
                .sum(),
        }
    }

    /// The scene to write files from: `b` itself in one process; on rank 0 of a distributed
    /// run the whole scene, with every rank's particles gathered into it; `None` on the other
    /// ranks. Collective in a distributed run.
    pub fn gathered<'a>(
        &'a mut self,
        b: &'a mut BuiltScene<D>,
    ) -> Result<Option<&'a BuiltScene<D>>, SimError> {
        match self {
            Stepper::Serial => {
                b.sim.sort_particles();
                Ok(Some(b))
            }
            Stepper::Distributed { halo, whole } => {
                gather_to_root(halo.comm(), &mut b.sim, whole.as_mut().map(|w| &mut w.sim))?;
                Ok(whole.as_deref_mut().map(|w| {
                    w.sim.sort_particles();
                    &*w
                }))
            }
        }
    }

    /// The communicator of a distributed run (`None` in one process).
    pub fn comm(&mut self) -> Option<&mut dyn Comm> {
        match self {
            Stepper::Serial => None,
            Stepper::Distributed { halo, .. } => Some(&mut **halo.comm()),
        }
    }

    /// Whether this is one rank of several.
    pub fn is_distributed(&self) -> bool {
        matches!(self, Stepper::Distributed { .. })
    }

    /// Particles per body on every rank (`[rank][body]`). Collective.
    pub fn all_counts(&mut self, sim: &Simulation<D>) -> Vec<Vec<u64>> {
        let mine: Vec<u64> = sim.bodies().iter().map(|b| b.len() as u64).collect();
        match self {
            Stepper::Serial => vec![mine],
            Stepper::Distributed { halo, .. } => halo.comm().all_gather_u64(&mine),
        }
    }

    /// Whether any rank failed (`failed` here): the ranks agree after rank 0 writes a frame.
    /// Collective in a distributed run.
    pub fn any_failed(&mut self, failed: bool) -> bool {
        match self {
            Stepper::Serial => failed,
            Stepper::Distributed { halo, .. } => halo.comm().any(failed),
        }
    }
}
