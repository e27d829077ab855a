//! Settings of a simulation (what a scene file's `[domain]` and `[sim]` sections become).

use crate::collider::Collider;
use firn_math::{KernelKind, Real};

/// Particle-grid transfer scheme.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Transfer {
    /// MLS-MPM (Hu et al. 2018): APIC transfer with the stress folded into the affine term.
    #[default]
    Mls,
    /// APIC (Jiang et al. 2015) with kernel-gradient forces.
    Apic,
    /// PIC: no affine term; dissipative, for comparison.
    Pic,
    /// FLIP/PIC blend with FLIP fraction `alpha` in [0, 1] (Zhu and Bridson 2005).
    Flip {
        /// Fraction of the FLIP update (0 = PIC, 1 = pure FLIP).
        alpha: Real,
    },
}

impl std::fmt::Display for Transfer {
    /// The name in scene files (`sim.transfer`; a FLIP blend's fraction is `sim.flip_alpha`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Transfer::Mls => "mls",
            Transfer::Apic => "apic",
            Transfer::Pic => "pic",
            Transfer::Flip { .. } => "flip",
        })
    }
}

impl Transfer {
    /// The grid's channels in dimension `d`: mass and momentum, plus (FLIP) the stress force
    /// kept apart so the grid can form the velocity before forces.
    pub fn channels(self, d: usize) -> firn_grid::Channels {
        firn_grid::Channels::new(d, matches!(self, Transfer::Flip { .. }))
    }

    /// Whether particles carry the affine velocity matrix `C`.
    pub fn is_affine(self) -> bool {
        matches!(self, Transfer::Mls | Transfer::Apic)
    }
}

/// Which kernels run the MLS-MPM scatter (P2G) and gather (G2P) of the fast path.
///
/// Both compute the same sums; they differ in rounding, not in method. APIC, PIC and FLIP use
/// the generic node loop either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Lanes {
    /// Particles in batches of 8 on `f32x8` lanes (`batch.rs`), scattered and gathered on
    /// 8-lane vectors over pairs of nodes with all their channels (`lanes.rs`).
    #[default]
    Vector,
    /// One particle at a time, 4-lane rows, one channel at a time (`fast.rs`): the reference
    /// the tests compare the vector path against.
    Scalar,
}

/// How the domain walls treat grid velocities.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WallKind {
    /// Velocity set to zero.
    Sticky,
    /// Normal velocity set to zero; tangential kept.
    Slip,
    /// Normal velocity into the wall set to zero; material may leave the wall.
    #[default]
    Separate,
    /// Sticky at second order in dx: the plane on the layer's innermost node is held at rest,
    /// and the layer's nodes behind it take the mirror images of those in front (as a clamped
    /// collider plane, `clamp.rs`).
    Clamped,
}

impl std::fmt::Display for WallKind {
    /// The name in scene files.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WallKind::Sticky => "sticky",
            WallKind::Slip => "slip",
            WallKind::Separate => "separate",
            WallKind::Clamped => "clamped",
        })
    }
}

/// A face of the domain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    /// The lower face normal to x.
    XMin,
    /// The upper face normal to x.
    XMax,
    /// The lower face normal to y.
    YMin,
    /// The upper face normal to y.
    YMax,
    /// The lower face normal to z (3D).
    ZMin,
    /// The upper face normal to z (3D).
    ZMax,
}

impl Face {
    /// The face normal to `axis` (0, 1, 2; higher counts as z), the upper one if `upper`.
    pub fn of(axis: usize, upper: bool) -> Face {
        match (axis, upper) {
            (0, false) => Face::XMin,
            (0, true) => Face::XMax,
            (1, false) => Face::YMin,
            (1, true) => Face::YMax,
            (_, false) => Face::ZMin,
            (_, true) => Face::ZMax,
        }
    }
}

impl std::fmt::Display for Face {
    /// The name in scene files (`[domain.wall_kinds]`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Face::XMin => "x_min",
            Face::XMax => "x_max",
            Face::YMin => "y_min",
            Face::YMax => "y_max",
            Face::ZMin => "z_min",
            Face::ZMax => "z_max",
        })
    }
}

/// Domain walls: a layer of `thickness` nodes inside each face of the domain, each face with its
/// own boundary condition (`kind` unless `faces` overrides it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walls {
    /// Boundary condition of every face that `faces` leaves at `None`.
    pub kind: WallKind,
    /// Per-face conditions, `faces[axis][0]` at the lower face and `faces[axis][1]` at the upper
    /// one; `None` takes `kind` (axis 2 is unused in 2D).
    pub faces: [[Option<WallKind>; 2]; 3],
    /// Wall layer thickness in nodes (at least 3, the quadratic stencil's width; 3 by default).
    pub thickness: u32,
}

impl Walls {
    /// The condition of the face normal to `axis`, the upper one if `upper`.
    #[inline(always)]
    pub fn face(&self, axis: usize, upper: bool) -> WallKind {
        self.faces[axis][upper as usize].unwrap_or(self.kind)
    }
}

impl Default for Walls {
    fn default() -> Self {
        Walls {
            kind: WallKind::Separate,
            faces: [[None; 2]; 3],
            thickness: 3,
        }
    }
}

/// Everything the stepper needs besides the bodies.
#[derive(Clone, Debug)]
pub struct SimConfig<const D: usize> {
    /// Lower corner of the domain (m).
    pub domain_min: [Real; D],
    /// Upper corner of the domain (m).
    pub domain_max: [Real; D],
    /// Grid spacing (m).
    pub dx: Real,
    /// Gravity (m/s^2).
    pub gravity: [Real; D],
    /// Transfer scheme.
    pub transfer: Transfer,
    /// Interpolation kernel.
    pub kernel: KernelKind,
    /// CFL number of the adaptive step: `dt = cfl dx / (c + |v|max)`.
    pub cfl: Real,
    /// A fixed time step (s) instead of the adaptive one; refused above the stable limit.
    pub fixed_dt: Option<f64>,
    /// Domain walls.
    pub walls: Walls,
    /// Analytic colliders.
    pub colliders: Vec<Collider<D>>,
    /// Continuous emitters (pouring sources).
    pub emitters: Vec<crate::emitter::Emitter<D>>,
    /// Speed (m/s) above which the divergence guard calls a particle runaway; `None` picks
    /// 100 times the fastest physical speed scale of the scene.
    pub max_speed: Option<Real>,
    /// The divergence guard's floor on non-physical compression: a particle whose volume ratio
    /// `J` falls below it stops the run ([`firn_material::Failure::Collapsed`]). In `[0, 1)`;
    /// 0 turns the floor off (an inverted particle, `J <= 0`, is still reported). Default
    /// [`DEFAULT_MIN_VOLUME_RATIO`].
    pub min_volume_ratio: Real,
    /// Which scatter and gather kernels the fast path runs ([`Lanes::Vector`] by default).
    pub lanes: Lanes,
}

/// Default of [`SimConfig::min_volume_ratio`]: no real material is crushed to 1/100 of its
/// volume. Chosen well below the smallest `J` of every shipped scene and verification case
/// (measured: 0.059 in `scenes/snowball.toml`, compacted snow, and 0.065 in
/// `scenes/mesh_drop.toml`, the tip of a jelly octahedron landing on a sticky floor; the table
/// is in the divergence guard's section of `docs/algorithms.md`).
pub const DEFAULT_MIN_VOLUME_RATIO: Real = 1e-2;

impl<const D: usize> SimConfig<D> {
    /// A unit-box domain with spacing `dx`, standard gravity along -y, MLS-MPM, quadratic kernel.
    pub fn unit_box(dx: Real) -> Self {
        let mut gravity = [0.0; D];
        gravity[1] = -9.8;
        SimConfig {
            domain_min: [0.0; D],
            domain_max: [1.0; D],
            dx,
            gravity,
            transfer: Transfer::Mls,
            kernel: KernelKind::Quadratic,
            cfl: 0.5,
            fixed_dt: None,
            walls: Walls::default(),
            colliders: Vec::new(),
            emitters: Vec::new(),
            max_speed: None,
            min_volume_ratio: DEFAULT_MIN_VOLUME_RATIO,
            lanes: Lanes::Vector,
        }
    }

    /// Number of cells along each axis.
    pub fn cells(&self) -> [i32; D] {
        let mut n = [0; D];
        for (a, na) in n.iter_mut().enumerate() {
            *na = ((self.domain_max[a] - self.domain_min[a]) / self.dx).round() as i32;
        }
        n
    }
}
