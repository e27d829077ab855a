//! Criterion benches of the step's phases on the `fluid-131k` and `corotated-131k` cubes, with
//! the vector and the scalar scatter/gather kernels side by side (see `firn bench` for the
//! one-line JSON cases and docs/benchmarks.md for figures).
//!
//! `FIRN_BENCH_THREADS` picks the worker count (default 2).

use criterion::{Criterion, criterion_group, criterion_main};
use firn::bench::{CaseSim, build_case};
use firn::grid::{Binning, delta_code};
use firn::sim::Lanes;
use std::hint::black_box;

fn threads() -> usize {
    std::env::var("FIRN_BENCH_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2)
}

fn sim3(case: &str) -> firn::sim::Simulation<3> {
    match build_case(case, firn::run::pool(threads()), 1) {
        Ok(CaseSim::D3(mut s)) => {
            // Warm up: binning and arena growth happen in the first steps.
            for _ in 0..3 {
                let dt = s.stable_dt();
                s.step(dt).unwrap();
            }
            s
        }
        _ => panic!("{case} is a 3D case"),
    }
}

fn sort(c: &mut Criterion) {
    let mut g = c.benchmark_group("sort");
    g.sample_size(20);
    // 1M particles over the blocks of the fluid-1m cube, in random order.
    let mut state = 1u64;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as i32
    };
    let blocks: Vec<[i32; 3]> = (0..1 << 20)
        .map(|_| [rnd() % 13 + 4, rnd() % 13 + 4, rnd() % 13 + 4])
        .collect();
    g.bench_function("full_sort_1m", |b| {
        let mut bin = Binning::<3>::default();
        b.iter(|| black_box(bin.full_sort(&blocks).len()));
    });
    // Re-binning after a step in which 5% of the particles changed block.
    let mut bin = Binning::<3>::default();
    let order = bin.full_sort(&blocks).to_vec();
    let sorted: Vec<[i32; 3]> = order.iter().map(|&i| blocks[i as usize]).collect();
    let moved: Vec<[i32; 3]> = sorted
        .iter()
        .map(|c| {
            if rnd() % 20 == 0 {
                [c[0] + 1, c[1], c[2]]
            } else {
                *c
            }
        })
        .collect();
    let codes: Vec<u8> = sorted
        .iter()
        .zip(&moved)
        .map(|(a, b)| delta_code(*a, *b))
        .collect();
    g.bench_function("rebin_1m_5pct_moved", |b| {
        b.iter_batched(
            || bin.clone(),
            |mut fresh| black_box(fresh.rebin(&codes, |i| moved[i]).map(|o| o.len())),
            criterion::BatchSize::LargeInput,
        );
    });
    g.finish();
}

/// The phases of one step, with the vector kernels (`lanes.rs`) and the 4-lane reference
/// (`fast.rs`) side by side: `p2g/vector`, `p2g/scalar`, ...
fn phases(c: &mut Criterion) {
    for case in ["fluid-131k", "corotated-131k"] {
        let mut g = c.benchmark_group(case);
        g.sample_size(10);
        let mut sim = sim3(case);
        let dt = sim.stable_dt();
        g.bench_function("grid_update", |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    sim.phase_p2g(dt);
                    let t0 = std::time::Instant::now();
                    sim.phase_grid_update(dt);
                    total += t0.elapsed();
                }
                total
            })
        });
        for (lanes, tag) in [(Lanes::Vector, "vector"), (Lanes::Scalar, "scalar")] {
            sim.set_lanes(lanes);
            g.bench_function(format!("p2g/{tag}"), |b| b.iter(|| sim.phase_p2g(dt)));
            g.bench_function(format!("g2p/{tag}"), |b| {
                b.iter_custom(|iters| {
                    let mut total = std::time::Duration::ZERO;
                    for _ in 0..iters {
                        sim.phase_p2g(dt);
                        sim.phase_grid_update(dt);
                        let t0 = std::time::Instant::now();
                        sim.phase_g2p(dt).unwrap();
                        total += t0.elapsed();
                    }
                    total
                })
            });
            g.bench_function(format!("step/{tag}"), |b| b.iter(|| sim.step(dt).unwrap()));
        }
        g.finish();
    }
}

fn svd(c: &mut Criterion) {
    let f = firn::math::Matrix3::new(1.1, 0.2, -0.1, 0.05, 0.9, 0.3, -0.2, 0.1, 1.3);
    c.bench_function("svd3", |b| {
        b.iter(|| black_box(firn::math::svd3(black_box(&f))))
    });
    c.bench_function("polar3", |b| {
        b.iter(|| black_box(firn::math::polar3(black_box(&f))))
    });
    // The kept frame's two uses: the return mapping's SVD of the trial `(I + dt grad v) F_E`,
    // warm-started from the frame of `F_E` (every plastic model), and the SVD of `F_E` in that
    // frame (fracture's stress; the plastic models keep their stress from the return mapping).
    let kept = firn::math::frame_of(&firn::math::svd3(&f).v);
    // A step's deformation increment `I + dt grad v` of a few 1e-4 (a CFL-limited step of a
    // slowly deforming body; larger increments need more Jacobi sweeps).
    let l = firn::math::Matrix3::new(1.0, 4e-4, -2e-4, 1e-4, 0.9997, 3e-4, -2e-4, 1e-4, 1.0002);
    let trial = l * f;
    c.bench_function("svd3_warm (trial of a kept frame)", |b| {
        b.iter(|| black_box(firn::math::svd_warm(black_box(&trial), black_box(&kept))))
    });
    c.bench_function("svd3_warm (no rotation needed)", |b| {
        b.iter(|| black_box(firn::math::svd_warm(black_box(&f), black_box(&kept))))
    });
    c.bench_function("svd3_in_frame (stress of a kept frame)", |b| {
        b.iter(|| black_box(firn::math::svd_in_frame(black_box(&f), black_box(&kept))))
    });
}

criterion_group!(benches, sort, phases, svd);
criterion_main!(benches);
