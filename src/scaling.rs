//! `firn bench --scaling A,B`: thread scaling timed in one process. The timed steps alternate
//! between a pool of `A` and a pool of `B` threads (A B, then B A, and so on), so both counts
//! run under the same load of a shared host; a step gives the same bits on any number of
//! threads ([`firn_sim::Simulation::set_pool`]), so the run is the same run either way. The
//! speedup is the median over the pairs of `A`'s step time over `B`'s, each pair two
//! consecutive steps.

use crate::bench::{BenchError, CaseSim, build_share, median, span};
use firn_sim::{Lanes, Simulation};
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// What `firn bench --scaling` prints (one JSON line).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ScalingReport {
    /// Case name.
    pub case: String,
    /// Particles.
    pub particles: usize,
    /// The two thread counts, as the pools have them.
    pub threads: [usize; 2],
    /// Timed pairs of steps (one step on each pool).
    pub pairs: u32,
    /// Median step time on each pool (ms).
    pub ms_per_step: [f64; 2],
    /// Median over the pairs of the first pool's step time over the second's.
    pub speedup: f64,
    /// Lowest and highest of the pairs' ratios.
    pub speedup_range: [f64; 2],
}

/// Time `pairs` pairs of steps (at least one) of case `name` on pools of `threads[0]` and
/// `threads[1]` workers (0: all cores) with the scatter and gather kernels `lanes`, after two
/// warm-up steps on each.
pub fn run_scaling(
    name: &str,
    pairs: u32,
    threads: [usize; 2],
    lanes: Lanes,
) -> Result<ScalingReport, BenchError> {
    let pairs = pairs.max(1);
    let pools = threads.map(crate::run::pool);
    // Built on the larger pool: the memory plan counts one wave of tiles per thread.
    let big = usize::from(pools[1].current_num_threads() > pools[0].current_num_threads());
    let (mut sim, _, particles) = build_share(name, Arc::clone(&pools[big]), (0, 1), 1)?;
    sim.set_lanes(lanes);
    let times = match sim {
        CaseSim::D2(s) => time_pairs(s, &pools, pairs)?,
        CaseSim::D3(s) => time_pairs(s, &pools, pairs)?,
    };
    let ratios: Vec<f64> = times[0].iter().zip(&times[1]).map(|(a, b)| a / b).collect();
    let speedup_range = span(&ratios);
    Ok(ScalingReport {
        case: name.to_string(),
        particles,
        threads: pools.each_ref().map(|p| p.current_num_threads()),
        pairs,
        ms_per_step: times.clone().map(|t| 1e3 * median(t)),
        speedup: median(ratios),
        speedup_range,
    })
}

/// Each pool's step times (s), pair by pair.
fn time_pairs<const D: usize>(
    mut sim: Simulation<D>,
    pools: &[Arc<rayon::ThreadPool>; 2],
    pairs: u32,
) -> Result<[Vec<f64>; 2], BenchError> {
    let step = |sim: &mut Simulation<D>, p: usize| -> Result<f64, BenchError> {
        sim.set_pool(Arc::clone(&pools[p]));
        let dt = sim.stable_dt();
        let t0 = Instant::now();
        sim.step(dt)?;
        Ok(t0.elapsed().as_secs_f64())
    };
    for p in [0, 1, 0, 1] {
        step(&mut sim, p)?;
    }
    let mut times = [Vec::new(), Vec::new()];
    for k in 0..pairs {
        let order = if k % 2 == 0 { [0, 1] } else { [1, 0] };
        for p in order {
            let t = step(&mut sim, p)?;
            times[p].push(t);
        }
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scaling_run_times_both_pools_on_one_simulation() {
        let r = run_scaling("fluid-131k", 3, [1, 2], Lanes::Vector).unwrap();
        assert_eq!(r.threads, [1, 2]);
        assert_eq!(r.pairs, 3);
        assert_eq!(r.particles, 131_072);
        assert!(r.ms_per_step.iter().all(|&t| t > 0.0 && t.is_finite()));
        assert!(r.speedup_range[0] <= r.speedup && r.speedup <= r.speedup_range[1]);
        assert!(matches!(
            run_scaling("nope", 1, [1, 2], Lanes::Vector),
            Err(BenchError::UnknownCase(_))
        ));
    }
}
