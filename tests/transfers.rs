//! Every transfer scheme holds a column of water up against gravity (the stress reaches the
//! particles), and the cubic kernel does too.

use firn::math::KernelKind;
use firn::prelude::*;

fn column_drop(transfer: Transfer, kernel: KernelKind) -> f32 {
    let pool = firn::run::pool(2);
    let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
    cfg.transfer = transfer;
    cfg.kernel = kernel;
    cfg.walls.kind = WallKind::Slip;
    let wall = 3.0 / 64.0;
    let shape = Shape::Box {
        min: Vector::<2>::new(wall, wall),
        max: Vector::<2>::new(1.0 - wall, 0.4),
    };
    let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
    let v = vec![Vector::<2>::zeros(); x.len()];
    let water = Fluid::new(1e5, 7.0, 1000.0).unwrap();
    let mean = |p: &[Vector<2>]| p.iter().map(|x| x.y).sum::<f32>() / p.len() as f32;
    let y0 = mean(&x);
    let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("water", water, x, v, vol))];
    let mut sim = Simulation::new(cfg, bodies, pool).unwrap();
    sim.advance_to(0.3).unwrap();
    (y0 - mean(sim.bodies()[0].positions())) / y0
}

#[test]
fn every_transfer_holds_a_water_column() {
    for t in [
        Transfer::Mls,
        Transfer::Apic,
        Transfer::Pic,
        Transfer::Flip { alpha: 0.95 },
        Transfer::Flip { alpha: 1.0 },
    ] {
        let drop = column_drop(t, KernelKind::Quadratic);
        // Free fall would lower the centre by g t^2 / 2 = 0.44 m in 0.3 s; a held column settles
        // by its compression (rho g H / K ~ 4%) and sloshes a little.
        assert!(
            drop.abs() < 0.06,
            "{t:?}: the column's centre dropped by {:.1}%",
            drop * 100.0
        );
    }
}

#[test]
fn the_cubic_kernel_holds_a_water_column() {
    for t in [Transfer::Mls, Transfer::Apic] {
        let drop = column_drop(t, KernelKind::Cubic);
        assert!(
            drop.abs() < 0.06,
            "{t:?} cubic: dropped by {:.1}%",
            drop * 100.0
        );
    }
}

#[test]
fn both_kernels_keep_a_translating_body_at_its_speed() {
    // The weights sum to one exactly in f32, so a uniform motion neither gains nor loses momentum.
    for kernel in [KernelKind::Quadratic, KernelKind::Cubic] {
        let pool = firn::run::pool(2);
        let mut cfg = SimConfig::<2>::unit_box(1.0 / 64.0);
        cfg.gravity = [0.0, 0.0];
        cfg.kernel = kernel;
        let shape = Shape::Box {
            min: Vector::<2>::new(0.2, 0.4),
            max: Vector::<2>::new(0.3, 0.5),
        };
        let (x, vol) = sample(&shape, cfg.dx, 4, Sampling::Lattice, 0);
        let v0 = Vector::<2>::new(0.1, 0.05);
        let v = vec![v0; x.len()];
        let m = FixedCorotated::new(1e3, 0.3, 1000.0).unwrap();
        let bodies: Vec<AnyBody<2>> = vec![Box::new(Body::new("slab", m, x, v, vol))];
        let mut sim = Simulation::new(cfg, bodies, pool).unwrap();
        // 500 steps, about 3 s: the slab travels 0.3 m and stays clear of the walls.
        for _ in 0..500 {
            let dt = sim.stable_dt();
            sim.step(dt).unwrap();
        }
        let p = sim.diagnostics().momentum;
        let p0 = sim.diagnostics().mass * v0.norm() as f64;
        let speed = (p[0] * p[0] + p[1] * p[1]).sqrt();
        assert!(
            (speed / p0 - 1.0).abs() < 1e-5,
            "{kernel:?}: |P| / |P0| = {}",
            speed / p0
        );
    }
}
