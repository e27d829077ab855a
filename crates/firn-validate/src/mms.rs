//! A manufactured solution in 2D with large deformation: a neo-Hookean square whose interior
//! swirls and stretches by up to 32% (principal stretches 0.68 to 1.32), driven by the body
//! force that makes a chosen displacement field exact (the method of manufactured solutions
//! for MPM, after Kamojjala, Brannon, Sadeghirad and Guilkey 2013).
//!
//! The field, with `k = pi / L`, `f(s) = sin^2(k s)`, `g(s) = 2 sin^3(k s) cos(k s)` and
//! `X` the reference position measured from the square's lower corner:
//!
//! ```text
//! u_x = A sin(omega t) f(X) g(Y),    u_y = -A sin(omega t) g(X) f(Y),    omega = pi c_s / L
//! ```
//!
//! `f` and `g` and their first derivatives vanish at 0 and L, so `u = 0` and `F = I` on the
//! whole boundary: the square's edges are traction-free and still, and the run needs no
//! collider or wall (the boundary conditions hold by themselves). The body force per unit
//! mass is `b = d2u/dt2 - Div P / rho`, with `P = mu (F - F^-T) + lambda ln J F^-T` the
//! first Piola-Kirchhoff stress of firn's neo-Hookean model and, by the Piola identity,
//! `Div P = mu Lap(u) + (mu + lambda - lambda ln J) F^-T grad(ln J)`. firn-sim has no body
//! force term, so the run adds `dt b(X_p, t^n)` to every particle's velocity before step n:
//! the next P2G carries it to the grid as `dt sum_p w_ip m_p b_p`, exactly the explicit
//! external force of the grid update at `t^n` (through the public `velocities_mut`; nothing
//! in the stepper changes). The particles start on a lattice with the exact velocity
//! `omega U` and, as every firn body, `C = 0` rather than `grad v`.

use crate::numerics::{Numerics, RunCost};
use crate::report::ValidateError;
use firn_material::NeoHookean;
use firn_math::{Real, Vector2};
use firn_scene::{Sampling, Shape, sample};
use firn_sim::{AnyBody, Body, SimConfig, Simulation};
use rayon::prelude::*;
use std::f64::consts::PI;
use std::sync::Arc;

/// Side of the square (m).
pub const MMS_LENGTH: f64 = 1.0;
/// Amplitude `A` of the manufactured displacement (m): the largest displacement is 0.73 A,
/// the principal stretches reach 0.68 and 1.32.
pub const MMS_AMPLITUDE: f64 = 0.1;
/// Young's modulus (Pa).
pub const MMS_E: f64 = 1.0e5;
/// Poisson's ratio.
pub const MMS_NU: f64 = 0.3;
/// Density (kg/m^3).
pub const MMS_RHO: f64 = 1000.0;
/// The time of the measurement, in periods of the manufactured motion: three quarters, when
/// the swirl is at its largest the other way round after passing through its largest and the
/// rest state.
pub const MMS_END_PERIODS: f64 = 0.75;

type Mat = [[f64; 2]; 2];

/// The manufactured field's space part at one reference position: `U` (so that
/// `u = sin(omega t) U`), its gradient `grad[i][j] = dU_i / dX_j` and second derivatives
/// `hess[i][j][k] = d2U_i / dX_j dX_k`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct SpacePart {
    /// The reference position (m), in the simulation's frame.
    x: [f64; 2],
    u: [f64; 2],
    grad: Mat,
    hess: [Mat; 2],
}

/// The manufactured solution for a neo-Hookean material of Lamé parameters `mu`, `lambda` and
/// density `rho`, on the square of side [`MMS_LENGTH`] whose lower corner is `origin`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Manufactured {
    mu: f64,
    lambda: f64,
    rho: f64,
    omega: f64,
    origin: [f64; 2],
}

/// `(f, f', f'')` and `(g, g', g'')` at `s` (from the square's corner).
fn profiles(s: f64) -> ([f64; 3], [f64; 3]) {
    let k = PI / MMS_LENGTH;
    let (sn, cs) = (k * s).sin_cos();
    let f = [
        sn * sn,
        2.0 * k * sn * cs,
        2.0 * k * k * (cs * cs - sn * sn),
    ];
    let g = [
        2.0 * sn.powi(3) * cs,
        2.0 * k * (3.0 * sn * sn * cs * cs - sn.powi(4)),
        2.0 * k * k * (6.0 * sn * cs.powi(3) - 10.0 * sn.powi(3) * cs),
    ];
    (f, g)
}

fn det(m: &Mat) -> f64 {
    m[0][0] * m[1][1] - m[0][1] * m[1][0]
}

/// `F^-T`.
fn inverse_transpose(m: &Mat) -> Mat {
    let d = det(m);
    [[m[1][1] / d, -m[1][0] / d], [-m[0][1] / d, m[0][0] / d]]
}

impl Manufactured {
    /// The solution for `material` on the square whose lower corner is `origin` (m).
    fn new(material: &NeoHookean, origin: [f64; 2]) -> Manufactured {
        let (mu, lambda) = (f64::from(material.lame.mu), f64::from(material.lame.lambda));
        let rho = f64::from(material.density);
        Manufactured {
            mu,
            lambda,
            rho,
            omega: PI * (mu / rho).sqrt() / MMS_LENGTH,
            origin,
        }
    }

    /// The period of the motion (s).
    fn period(&self) -> f64 {
        2.0 * PI / self.omega
    }

    /// The space part at reference position `x` (m, the simulation's frame).
    fn space(&self, x: [f64; 2]) -> SpacePart {
        let a = MMS_AMPLITUDE;
        let (fx, gx) = profiles(x[0] - self.origin[0]);
        let (fy, gy) = profiles(x[1] - self.origin[1]);
        SpacePart {
            x,
            u: [a * fx[0] * gy[0], -a * gx[0] * fy[0]],
            grad: [
                [a * fx[1] * gy[0], a * fx[0] * gy[1]],
                [-a * gx[1] * fy[0], -a * gx[0] * fy[1]],
            ],
            hess: [
                [
                    [a * fx[2] * gy[0], a * fx[1] * gy[1]],
                    [a * fx[1] * gy[1], a * fx[0] * gy[2]],
                ],
                [
                    [-a * gx[2] * fy[0], -a * gx[1] * fy[1]],
                    [-a * gx[1] * fy[1], -a * gx[0] * fy[2]],
                ],
            ],
        }
    }

    /// The displacement (m) at time `t`.
    fn displacement(&self, p: &SpacePart, t: f64) -> [f64; 2] {
        let s = (self.omega * t).sin();
        [s * p.u[0], s * p.u[1]]
    }

    /// The velocity (m/s) at time `t`.
    fn velocity(&self, p: &SpacePart, t: f64) -> [f64; 2] {
        let s = self.omega * (self.omega * t).cos();
        [s * p.u[0], s * p.u[1]]
    }

    /// The deformation gradient at time `t`.
    fn deformation_gradient(&self, p: &SpacePart, t: f64) -> Mat {
        let s = (self.omega * t).sin();
        let g = &p.grad;
        [
            [1.0 + s * g[0][0], s * g[0][1]],
            [s * g[1][0], 1.0 + s * g[1][1]],
        ]
    }

    /// The body force per unit mass (m/s^2) at time `t`: `d2u/dt2 - Div P / rho`.
    fn body_force(&self, p: &SpacePart, t: f64) -> [f64; 2] {
        let s = (self.omega * t).sin();
        let f = self.deformation_gradient(p, t);
        let (g, ln_j) = (inverse_transpose(&f), det(&f).ln());
        // d(ln J)/dX_k = F^-T : dF/dX_k, with dF_ij/dX_k = s hess[i][j][k].
        let mut grad_ln_j = [0.0; 2];
        for (k, d) in grad_ln_j.iter_mut().enumerate() {
            for i in 0..2 {
                for j in 0..2 {
                    *d += g[i][j] * s * p.hess[i][j][k];
                }
            }
        }
        let coeff = self.mu + self.lambda - self.lambda * ln_j;
        let mut b = [0.0; 2];
        for (i, bi) in b.iter_mut().enumerate() {
            let laplacian = s * (p.hess[i][0][0] + p.hess[i][1][1]);
            let div_p =
                self.mu * laplacian + coeff * (g[i][0] * grad_ln_j[0] + g[i][1] * grad_ln_j[1]);
            *bi = -self.omega * self.omega * s * p.u[i] - div_p / self.rho;
        }
        b
    }
}

/// What one manufactured-solution run measured at the end time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MmsMeasure {
    /// RMS over the particles of `|x_p - (X_p + u(X_p, t_end))|`, over [`MMS_AMPLITUDE`].
    pub error: f64,
    /// The largest `|x_p - (X_p + u(X_p, t_end))|` of any particle, over [`MMS_AMPLITUDE`].
    pub max_error: f64,
    /// The rigid rotation (rad, counter-clockwise) about the square's centre that fits the
    /// position errors best in least squares, `sum r x e / sum |r|^2` with `r = X_p - centre`:
    /// the exact solution does not rotate the square as a whole.
    pub rotation: f64,
    /// The end time (s): [`MMS_END_PERIODS`] periods.
    pub end_time: f64,
    /// What the run cost.
    pub cost: RunCost,
}

/// Runs the manufactured solution at settings `num` to [`MMS_END_PERIODS`] periods and
/// measures every particle's position against the exact one. `num.dx` must divide
/// [`MMS_LENGTH`] (the square is sampled cell by cell).
pub fn mms_run(num: &Numerics, pool: Arc<rayon::ThreadPool>) -> Result<MmsMeasure, ValidateError> {
    let dx = num.dx;
    let cells = MMS_LENGTH / f64::from(dx);
    if (cells - cells.round()).abs() > 1e-6 || cells < 2.0 {
        return Err(ValidateError::Setup(format!(
            "dx = {dx} m does not divide the manufactured solution's {MMS_LENGTH} m square"
        )));
    }
    // 8 cells of margin clear the 3-node walls and the widest (cubic) stencil; the square's
    // edges do not move.
    let corner = 8.0 * dx;
    let side = MMS_LENGTH as Real;
    let mut cfg = SimConfig::<2> {
        domain_min: [0.0, 0.0],
        domain_max: [2.0 * corner + side; 2],
        gravity: [0.0, 0.0],
        ..SimConfig::<2>::unit_box(dx)
    };
    num.configure(&mut cfg);
    let material = NeoHookean::new(MMS_E as Real, MMS_NU as Real, MMS_RHO as Real)
        .map_err(|e| ValidateError::Setup(e.to_string()))?;
    let field = Manufactured::new(&material, [f64::from(corner); 2]);
    let shape = Shape::Box {
        min: Vector2::new(corner, corner),
        max: Vector2::new(corner + side, corner + side),
    };
    let (x, vol) = sample(&shape, dx, num.ppc, Sampling::Lattice, 0);
    let v = x
        .iter()
        .map(|p| {
            let w = field.velocity(&field.space([f64::from(p.x), f64::from(p.y)]), 0.0);
            Vector2::new(w[0] as Real, w[1] as Real)
        })
        .collect();
    let body: AnyBody<2> = Box::new(Body::new("square", material, x, v, vol));
    let mut sim = Simulation::new(cfg, vec![body], pool.clone())?;
    // The space part of every particle, by id (the stepper reorders the arrays).
    let spaces = {
        let b = &sim.bodies()[0];
        let mut spaces = vec![SpacePart::default(); b.len()];
        for (p, &id) in b.positions().iter().zip(b.ids()) {
            spaces[id as usize] = field.space([f64::from(p.x), f64::from(p.y)]);
        }
        spaces
    };
    let end_time = MMS_END_PERIODS * field.period();
    let mut heap_bytes = sim.heap_bytes();
    let mut kick = Vec::new();
    while sim.time() < end_time {
        let (t, dt) = (sim.time(), sim.stable_dt().min(end_time - sim.time()));
        let body = &mut sim.bodies_mut()[0];
        pool.install(|| {
            body.ids()
                .par_iter()
                .map(|&id| {
                    let b = field.body_force(&spaces[id as usize], t);
                    Vector2::new((dt * b[0]) as Real, (dt * b[1]) as Real)
                })
                .collect_into_vec(&mut kick)
        });
        for (v, dv) in body.velocities_mut().iter_mut().zip(&kick) {
            *v += dv;
        }
        sim.step(dt)?;
        if sim.steps() == 1 {
            heap_bytes = heap_bytes.max(sim.heap_bytes());
        }
    }
    let b = &sim.bodies()[0];
    let centre = f64::from(corner) + 0.5 * MMS_LENGTH;
    let (mut sq, mut worst, mut turn, mut arm) = (0.0, 0.0f64, 0.0, 0.0);
    for (p, &id) in b.positions().iter().zip(b.ids()) {
        let s = &spaces[id as usize];
        let u = field.displacement(s, sim.time());
        let e = [
            f64::from(p.x) - s.x[0] - u[0],
            f64::from(p.y) - s.x[1] - u[1],
        ];
        let r = [s.x[0] - centre, s.x[1] - centre];
        sq += e[0] * e[0] + e[1] * e[1];
        worst = worst.max(e[0].hypot(e[1]));
        turn += r[0] * e[1] - r[1] * e[0];
        arm += r[0] * r[0] + r[1] * r[1];
    }
    Ok(MmsMeasure {
        error: (sq / b.len().max(1) as f64).sqrt() / MMS_AMPLITUDE,
        max_error: worst / MMS_AMPLITUDE,
        rotation: turn / arm.max(f64::MIN_POSITIVE),
        end_time,
        cost: RunCost::of(&sim, heap_bytes),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first Piola-Kirchhoff stress `mu (F - F^-T) + lambda ln J F^-T` (Pa) in `f64`.
    fn first_piola(m: &Manufactured, f: &Mat) -> Mat {
        let (g, ln_j) = (inverse_transpose(f), det(f).ln());
        let mut p = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                p[i][j] = m.mu * (f[i][j] - g[i][j]) + m.lambda * ln_j * g[i][j];
            }
        }
        p
    }

    /// [`first_piola`] is firn's neo-Hookean model: its Kirchhoff stress times `F^-T`, to
    /// `f32` precision, over the deformations of the field.
    #[test]
    fn the_stress_is_that_of_firns_neo_hookean_model() {
        use firn_material::Constitutive;
        let material = NeoHookean::new(MMS_E as Real, MMS_NU as Real, MMS_RHO as Real).unwrap();
        let m = field();
        for x in positions(7) {
            let f = m.deformation_gradient(&m.space(x), 0.25 * m.period());
            let f32_f = firn_math::Matrix2::new(
                f[0][0] as Real,
                f[0][1] as Real,
                f[1][0] as Real,
                f[1][1] as Real,
            );
            let tau = <NeoHookean as Constitutive<2>>::kirchhoff(&material, &f32_f);
            let g = inverse_transpose(&f);
            let p = first_piola(&m, &f);
            for i in 0..2 {
                for j in 0..2 {
                    let from_tau: f64 = (0..2).map(|k| f64::from(tau[(i, k)]) * g[k][j]).sum();
                    assert!(
                        (from_tau - p[i][j]).abs() < 1e-5 * m.mu,
                        "P{i}{j} at {x:?}: {from_tau} vs {}",
                        p[i][j]
                    );
                }
            }
        }
    }

    fn field() -> Manufactured {
        let m = NeoHookean::new(MMS_E as Real, MMS_NU as Real, MMS_RHO as Real).unwrap();
        Manufactured::new(&m, [0.5, 0.25])
    }

    /// Reference positions over the square, away from its edges and on them.
    fn positions(n: usize) -> impl Iterator<Item = [f64; 2]> {
        (0..=n).flat_map(move |i| {
            (0..=n).map(move |j| {
                let h = MMS_LENGTH / n as f64;
                [0.5 + i as f64 * h, 0.25 + j as f64 * h]
            })
        })
    }

    /// The space part's derivatives are those of `U` to central-difference precision.
    #[test]
    fn derivatives_are_those_of_the_field() {
        let m = field();
        let h = 1e-5;
        for x in positions(13) {
            let p = m.space(x);
            for k in 0..2 {
                let (mut lo, mut hi) = (x, x);
                lo[k] -= h;
                hi[k] += h;
                let (a, b) = (m.space(lo), m.space(hi));
                for i in 0..2 {
                    let du = (b.u[i] - a.u[i]) / (2.0 * h);
                    assert!((du - p.grad[i][k]).abs() < 1e-8, "dU{i}/dX{k} at {x:?}");
                    for j in 0..2 {
                        let dg = (b.grad[i][j] - a.grad[i][j]) / (2.0 * h);
                        assert!(
                            (dg - p.hess[i][j][k]).abs() < 1e-7,
                            "hess {i}{j}{k} at {x:?}"
                        );
                    }
                }
            }
        }
    }

    /// The body force is `d2u/dt2 - Div P / rho` with both derivatives taken by central
    /// differences of the displacement and of the stress of the deformation gradient of the
    /// displacement (so it checks the Piola-identity form of `Div P`), at several times.
    #[test]
    fn the_body_force_balances_the_momentum_equation() {
        let m = field();
        let (h, tau) = (1e-4, 1e-5);
        let piola_at = |x: [f64; 2], t: f64| {
            let mut f = [[0.0; 2]; 2];
            for k in 0..2 {
                let (mut lo, mut hi) = (x, x);
                lo[k] -= h;
                hi[k] += h;
                let (a, b) = (
                    m.displacement(&m.space(lo), t),
                    m.displacement(&m.space(hi), t),
                );
                for i in 0..2 {
                    f[i][k] = f64::from(u8::from(i == k)) + (b[i] - a[i]) / (2.0 * h);
                }
            }
            first_piola(&m, &f)
        };
        let mut largest: f64 = 0.0;
        for t in [0.1, 0.25, 0.6, 0.9].map(|q| q * m.period()) {
            for x in positions(9) {
                let p = m.space(x);
                let b = m.body_force(&p, t);
                let (u0, um, up) = (
                    m.displacement(&p, t),
                    m.displacement(&p, t - tau),
                    m.displacement(&p, t + tau),
                );
                for i in 0..2 {
                    let mut div = 0.0;
                    for k in 0..2 {
                        let (mut lo, mut hi) = (x, x);
                        lo[k] -= h;
                        hi[k] += h;
                        div += (piola_at(hi, t)[i][k] - piola_at(lo, t)[i][k]) / (2.0 * h);
                    }
                    let accel = (up[i] - 2.0 * u0[i] + um[i]) / (tau * tau);
                    let expect = accel - div / m.rho;
                    largest = largest.max(expect.abs());
                    assert!(
                        (b[i] - expect).abs() < 1e-4 * (1.0 + expect.abs()),
                        "b{i} at {x:?}, t {t}: {} vs {expect}",
                        b[i]
                    );
                }
            }
        }
        assert!(
            largest > 10.0,
            "the force is not trivially small: {largest}"
        );
    }

    /// At t = 0 the square is undeformed and moves with `omega U`; on its edges `u = 0` and
    /// `F = I` (so `P N = 0`: traction-free) at every time; inside, the deformation is large.
    #[test]
    fn the_field_is_at_rest_on_the_edges_and_large_inside() {
        let m = field();
        let (mut stretch, mut squeeze, mut j_min) = (1.0f64, 1.0f64, f64::MAX);
        for x in positions(40) {
            let p = m.space(x);
            assert_eq!(m.displacement(&p, 0.0), [0.0, 0.0]);
            let v = m.velocity(&p, 0.0);
            assert!(
                (v[0] - m.omega * p.u[0]).abs() < 1e-15 && (v[1] - m.omega * p.u[1]).abs() < 1e-15
            );
            let on_edge = [x[0] - 0.5, x[1] - 0.25]
                .iter()
                .any(|&s| s.abs() < 1e-12 || (s - MMS_LENGTH).abs() < 1e-12);
            let f = m.deformation_gradient(&p, 0.25 * m.period());
            if on_edge {
                let t = 0.3 * m.period();
                let (u, p_t) = (
                    m.displacement(&p, t),
                    first_piola(&m, &m.deformation_gradient(&p, t)),
                );
                assert!(u.iter().all(|c| c.abs() < 1e-12), "u {u:?} at {x:?}");
                assert!(
                    p_t.iter().flatten().all(|c| c.abs() < 1e-6),
                    "P {p_t:?} at {x:?}"
                );
            }
            // Principal stretches: square roots of the eigenvalues of F^T F.
            let c = [
                f[0][0] * f[0][0] + f[1][0] * f[1][0],
                f[0][0] * f[0][1] + f[1][0] * f[1][1],
                f[0][1] * f[0][1] + f[1][1] * f[1][1],
            ];
            let (mean, dev) = (
                0.5 * (c[0] + c[2]),
                (0.25 * (c[0] - c[2]).powi(2) + c[1] * c[1]).sqrt(),
            );
            stretch = stretch.max((mean + dev).sqrt());
            squeeze = squeeze.min((mean - dev).sqrt());
            j_min = j_min.min(det(&f));
        }
        assert!(
            stretch > 1.3 && squeeze < 0.7,
            "stretches {squeeze} to {stretch}"
        );
        assert!(j_min > 0.8, "J >= {j_min}");
    }
}
