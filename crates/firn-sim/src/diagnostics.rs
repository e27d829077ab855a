//! Conserved quantities measured on the particles (f64 sums in a fixed order).

use crate::simulation::Simulation;
use firn_math::Kernel;

/// Totals over all particles.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostics {
    /// Total mass (kg).
    pub mass: f64,
    /// Linear momentum (kg m/s).
    pub momentum: Vec<f64>,
    /// Angular momentum about the origin (kg m^2/s), including the APIC affine part
    /// `m D_s eps : C^T` (Jiang et al. 2015, sec. 5.3); 1 component in 2D, 3 in 3D.
    pub angular_momentum: Vec<f64>,
    /// Kinetic energy `1/2 m |v|^2` (J) of the particle velocities (the affine part `C` is not
    /// counted).
    pub kinetic_energy: f64,
    /// Stored elastic energy `sum_p V0 psi(s_p)` (J) of every body
    /// ([`crate::BodyDyn::elastic_energy`]): what the stresses can give back; plastic flow,
    /// damage and viscosity dissipate, they store nothing.
    pub elastic_energy: f64,
    /// Gravitational potential energy `-sum_p m g . x_p` (J), relative to the origin.
    pub gravitational_energy: f64,
}

impl Diagnostics {
    /// Mechanical energy (J): kinetic + elastic + gravitational. Conserved by the equations
    /// of an elastic body under gravity away from walls and colliders; dissipation (plastic
    /// flow, damage, viscosity, PIC transfers, contact) can only lower it.
    pub fn total_energy(&self) -> f64 {
        self.kinetic_energy + self.elastic_energy + self.gravitational_energy
    }
}

impl<const D: usize> Simulation<D> {
    /// Measure mass, momenta and energies of all particles, body by body in binned order
    /// (deterministic, whatever order the arrays are stored in; the elastic energy densities
    /// on the simulation's pool).
    pub fn diagnostics(&self) -> Diagnostics {
        let dx = self.config().dx as f64;
        // sum_i w_ip (x_i - x_p)(x_i - x_p)^T = D_s I with D_s = dx^2 / DINV for B-splines.
        let ds = match self.config().kernel {
            firn_math::KernelKind::Quadratic => dx * dx / firn_math::Quadratic::DINV as f64,
            firn_math::KernelKind::Cubic => dx * dx / firn_math::Cubic::DINV as f64,
        };
        let mut mass = 0.0;
        let mut p = vec![0.0f64; D];
        let mut l = vec![0.0f64; if D == 3 { 3 } else { 1 }];
        let mut ke = 0.0;
        let mut elastic = 0.0;
        let mut potential = 0.0;
        let g: Vec<f64> = self.config().gravity.iter().map(|&a| a as f64).collect();
        for b in self.bodies() {
            elastic += self.pool.install(|| b.elastic_energy());
            let m = b.particle_mass() as f64;
            mass += m * b.len() as f64;
            let (xs, vs, cs) = (b.positions(), b.velocities(), b.affine());
            for &i in b.binned_order() {
                let (x, v, c) = (&xs[i as usize], &vs[i as usize], &cs[i as usize]);
                let x: Vec<f64> = x.iter().map(|&a| a as f64).collect();
                let v: Vec<f64> = v.iter().map(|&a| a as f64).collect();
                let c = |i: usize, j: usize| c[(i, j)] as f64;
                for a in 0..D {
                    p[a] += m * v[a];
                    ke += 0.5 * m * v[a] * v[a];
                    potential -= m * g[a] * x[a];
                }
                if D == 2 {
                    l[0] += m * (x[0] * v[1] - x[1] * v[0]) + m * ds * (c(1, 0) - c(0, 1));
                } else {
                    l[0] += m * (x[1] * v[2] - x[2] * v[1]) + m * ds * (c(2, 1) - c(1, 2));
                    l[1] += m * (x[2] * v[0] - x[0] * v[2]) + m * ds * (c(0, 2) - c(2, 0));
                    l[2] += m * (x[0] * v[1] - x[1] * v[0]) + m * ds * (c(1, 0) - c(0, 1));
                }
            }
        }
        Diagnostics {
            mass,
            momentum: p,
            angular_momentum: l,
            kinetic_energy: ke,
            elastic_energy: elastic,
            gravitational_energy: potential,
        }
    }
}
