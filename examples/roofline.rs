//! The machine's two ceilings for the roofline in `docs/benchmarks.md`: memory bandwidth
//! (a STREAM-style triad, `a = b + s c`, 3 x 4 bytes per element, write-allocate not counted)
//! and f32 fused multiply-add throughput (independent 8-lane accumulators, 2 flops per lane),
//! each on 1 and on all threads, best of five runs.
//!
//! `cargo run --release --example roofline [-- THREADS]`

use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// Elements per array (3 arrays of 64 Mi f32: 768 MiB, far beyond any cache).
const N: usize = 1 << 26;
/// FMA rounds per accumulator per thread.
const ROUNDS: usize = 1 << 24;
/// Independent accumulators (enough to cover the FMA latency of two units).
const ACC: usize = 12;

fn triad(pool: &rayon::ThreadPool, a: &mut [f32], b: &[f32], c: &[f32]) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        pool.install(|| {
            a.par_chunks_mut(1 << 16)
                .zip(b.par_chunks(1 << 16).zip(c.par_chunks(1 << 16)))
                .for_each(|(a, (b, c))| {
                    for i in 0..a.len() {
                        a[i] = c[i].mul_add(3.0, b[i]);
                    }
                })
        });
        best = best.min(t.elapsed().as_secs_f64());
        black_box(&a[N / 2]);
    }
    (3 * 4 * N) as f64 / best / 1e9
}

fn fma_chain(seed: f32) -> f32 {
    let mut acc = [[seed; 8]; ACC];
    let m = black_box([0.999_999f32; 8]);
    let add = black_box([1e-7f32; 8]);
    for _ in 0..ROUNDS {
        for lane in acc.iter_mut() {
            for l in 0..8 {
                lane[l] = lane[l].mul_add(m[l], add[l]);
            }
        }
    }
    acc.iter().flatten().sum()
}

fn fma(pool: &rayon::ThreadPool) -> f64 {
    let threads = pool.current_num_threads();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        let s: f32 = pool.install(|| {
            (0..threads)
                .into_par_iter()
                .map(|k| fma_chain(k as f32))
                .sum()
        });
        best = best.min(t.elapsed().as_secs_f64());
        black_box(s);
    }
    (threads * ROUNDS * ACC * 8 * 2) as f64 / best / 1e9
}

fn main() {
    let all = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut a = vec![0.0f32; N];
    let b = vec![1.0f32; N];
    let c = vec![2.0f32; N];
    for threads in [1, all] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        println!(
            "{threads} thread(s): triad {:.1} GB/s, f32 FMA {:.1} GFLOP/s",
            triad(&pool, &mut a, &b, &c),
            fma(&pool)
        );
    }
}
