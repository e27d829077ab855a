//! The 8-lane scatter and gather (`Lanes::Vector`, the default) against the 4-lane reference
//! (`Lanes::Scalar`): every preset material, 2D and 3D, both kernels, the same scene stepped
//! the same number of steps, positions and velocities compared; and the vector path gives the
//! same bits on 1 and 2 threads.
//!
//! Tolerance: the kernels agree to rounding in each transfer (their own unit tests: 1e-5 of the
//! largest term); over 30 steps of an impact the rounding differences grow with the dynamics,
//! so positions must agree to 1e-3 cells and velocities to 1e-3 of the fastest particle.
//! Measured (2026-12-22; the blocks start inside the floor's wall layer, so the stiff and
//! plastic ones are loaded from the first step): at most 8e-6 cells and 1.0e-4 of the fastest
//! speed.

use firn::prelude::*;
use firn::sim::Lanes;
use std::path::Path;

const PRESETS: &[&str] = &[
    "water", "honey", "jelly", "rubber", "metal", "glass", "concrete", "snow", "sand", "soil",
];

/// Every preset as a block thrown onto the floor, side by side, in dimension `dim`.
fn scene(dim: usize, kernel: &str) -> String {
    let n = PRESETS.len() as f32;
    let mut s = format!(
        "dim = {dim}\n[domain]\nmin = {lo}\nmax = {hi}\ndx = 0.03125\nwalls = \"separate\"\n\
         [sim]\nfps = 24\nframes = 1\nkernel = \"{kernel}\"\n",
        lo = if dim == 2 {
            "[0.0, 0.0]"
        } else {
            "[0.0, 0.0, 0.0]"
        },
        hi = if dim == 2 {
            "[2.0, 0.5]".to_string()
        } else {
            "[2.0, 0.5, 0.25]".to_string()
        },
    );
    for (k, p) in PRESETS.iter().enumerate() {
        let x0 = 0.1 + 1.8 * k as f32 / n;
        let (lo, hi, v) = if dim == 2 {
            (
                format!("[{x0}, 0.05]"),
                format!("[{}, 0.23]", x0 + 0.12),
                "[0.5, -3.0]".to_string(),
            )
        } else {
            (
                format!("[{x0}, 0.05, 0.08]"),
                format!("[{}, 0.23, 0.17]", x0 + 0.12),
                "[0.5, -3.0, 0.2]".to_string(),
            )
        };
        s += &format!(
            "[[body]]\nname = \"{p}\"\npreset = \"{p}\"\nvelocity = {v}\n\
             [body.shape]\ntype = \"box\"\nmin = {lo}\nmax = {hi}\n"
        );
    }
    s
}

/// Positions and velocities of every body after `steps` steps at the adaptive dt.
fn run<const D: usize>(
    src: &str,
    lanes: Lanes,
    threads: usize,
    steps: usize,
) -> Vec<(Vec<Vector<D>>, Vec<Vector<D>>)>
where
    FixedCorotated: firn::material::Snapshot<D>,
{
    let path = Path::new("lanes.toml");
    let scene = Scene::parse(src, path).unwrap();
    let mut built = scene
        .build::<D>(src, path, firn::run::pool(threads))
        .unwrap();
    built.sim.set_lanes(lanes);
    for _ in 0..steps {
        let dt = built.sim.stable_dt();
        built.sim.step(dt).unwrap();
    }
    built
        .sim
        .bodies()
        .iter()
        .map(|b| (b.positions().to_vec(), b.velocities().to_vec()))
        .collect()
}

fn compare<const D: usize>(kernel: &str)
where
    FixedCorotated: firn::material::Snapshot<D>,
{
    let src = scene(D, kernel);
    let dx = 0.03125;
    let vector = run::<D>(&src, Lanes::Vector, 2, 30);
    let scalar = run::<D>(&src, Lanes::Scalar, 2, 30);
    let mut moved = 0.0f32;
    for (k, ((xv, vv), (xs, vs))) in vector.iter().zip(&scalar).enumerate() {
        let what = format!("{} ({D}D, {kernel})", PRESETS[k]);
        assert_eq!(xv.len(), xs.len(), "{what}: particle counts");
        let fastest = vs.iter().map(|v| v.norm()).fold(0.0, f32::max);
        assert!(fastest > 0.1, "{what}: the block moves ({fastest} m/s)");
        for i in 0..xv.len() {
            let dxp = (xv[i] - xs[i]).norm() / dx;
            let dv = (vv[i] - vs[i]).norm() / fastest;
            moved = moved.max(dxp);
            assert!(
                dxp < 1e-3,
                "{what}: particle {i} is {dxp} cells off the reference"
            );
            assert!(
                dv < 1e-3,
                "{what}: particle {i}'s velocity is off by {dv} of the fastest"
            );
        }
    }
    // The two paths are different code: they agree to rounding, not bit for bit.
    assert!(
        moved > 0.0,
        "{D}D {kernel}: the vector path ran the scalar kernels"
    );
}

#[test]
fn the_vector_kernels_match_the_scalar_reference_in_2d() {
    compare::<2>("quadratic");
    compare::<2>("cubic");
}

#[test]
fn the_vector_kernels_match_the_scalar_reference_in_3d() {
    compare::<3>("quadratic");
    compare::<3>("cubic");
}

#[test]
fn the_vector_kernels_give_the_same_bits_on_one_and_two_threads() {
    let src = scene(3, "quadratic");
    let one = run::<3>(&src, Lanes::Vector, 1, 10);
    let two = run::<3>(&src, Lanes::Vector, 2, 10);
    assert!(one == two, "1 and 2 threads differ");
}
