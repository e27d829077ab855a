//! The numerical settings a study varies, and what a run of a problem cost: shared by every
//! parameterised problem (the vibrating bar, the column collapse, the dam break).

use firn_math::{KernelKind, Real};
use firn_sim::{SimConfig, Simulation, Transfer};

/// The numerical settings of one run; the physics of the problem is fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Numerics {
    /// Grid spacing (m).
    pub dx: Real,
    /// Particles per cell (a square lattice: 1, 4, 9, 16).
    pub ppc: u32,
    /// Interpolation kernel.
    pub kernel: KernelKind,
    /// Transfer scheme.
    pub transfer: Transfer,
    /// CFL number of the adaptive time step.
    pub cfl: Real,
}

impl Numerics {
    /// firn's defaults at `dx`: 4 particles per cell, quadratic kernel, MLS, CFL 0.5.
    pub fn at(dx: Real) -> Numerics {
        Numerics {
            dx,
            ppc: 4,
            kernel: KernelKind::Quadratic,
            transfer: Transfer::Mls,
            cfl: 0.5,
        }
    }

    /// `cfg` with these settings' kernel, transfer and CFL number (its dx is set by the
    /// problem, which lays its geometry out on the grid).
    pub fn configure<const D: usize>(&self, cfg: &mut SimConfig<D>) {
        cfg.kernel = self.kernel;
        cfg.transfer = self.transfer;
        cfg.cfl = self.cfl;
    }
}

/// What a run cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunCost {
    /// Particles.
    pub particles: usize,
    /// Time steps taken.
    pub steps: u64,
    /// Largest heap footprint of the simulation seen (bytes): after the first step, when the
    /// grid and binning are allocated, and at the end.
    pub heap_bytes: usize,
}

impl RunCost {
    /// The cost of `sim` so far, with `heap_bytes` the largest of `seen` and its footprint now.
    pub fn of<const D: usize>(sim: &Simulation<D>, seen: usize) -> RunCost {
        RunCost {
            particles: sim.num_particles(),
            steps: sim.steps(),
            heap_bytes: seen.max(sim.heap_bytes()),
        }
    }
}
