//! `firn bench --versus A,B,...`: cases timed against each other in one process. Every case is
//! built first, then the timed steps go round the cases, one step of each per round, the
//! round's order turned by one case each time (A B C, B C A, C A B, ...), so that every case
//! runs under the same load of a shared host and in every position. A case's figure against the
//! first is the median over the rounds of its throughput over the first case's throughput in
//! the same round (particle-steps per second, so cases of different sizes compare).

use crate::bench::{BenchError, CaseSim, build_share, median, span};
use firn_sim::Lanes;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// One case of a [`VersusReport`].
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct VersusCase {
    /// Case name.
    pub case: String,
    /// Particles.
    pub particles: usize,
    /// Median step time over the rounds (ms).
    pub ms_per_step: f64,
    /// Particles over the median step time.
    pub particle_steps_per_s: f64,
    /// Median over the rounds of this case's particle-steps/s over the first case's (1 for
    /// the first).
    pub vs_first: f64,
    /// Lowest and highest of the rounds' ratios.
    pub vs_first_range: [f64; 2],
}

/// What `firn bench --versus` prints (one JSON line).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct VersusReport {
    /// Worker threads.
    pub threads: usize,
    /// Timed rounds (one step of every case each).
    pub rounds: u32,
    /// The cases, in the order named.
    pub cases: Vec<VersusCase>,
}

/// Time `rounds` rounds (at least one) of one step of every case in `names` on `threads`
/// workers (0: all cores) with the scatter and gather kernels `lanes`, after two warm-up steps
/// of each. The cases are all built first and held together, each refused before it
/// allocates if it would not fit in the memory the ones before it left.
pub fn run_versus(
    names: &[String],
    rounds: u32,
    threads: usize,
    lanes: Lanes,
) -> Result<VersusReport, BenchError> {
    let rounds = rounds.max(1);
    let pool = crate::run::pool(threads);
    let mut sims = Vec::with_capacity(names.len());
    for name in names {
        let (mut sim, _, particles) = build_share(name, Arc::clone(&pool), (0, 1), 1)?;
        sim.set_lanes(lanes);
        sims.push((sim, particles));
    }
    for _ in 0..2 {
        for (sim, _) in &mut sims {
            step(sim)?;
        }
    }
    let n = sims.len();
    let mut times = vec![Vec::with_capacity(rounds as usize); n];
    for k in 0..rounds as usize {
        for i in 0..n {
            let c = (k + i) % n;
            times[c].push(step(&mut sims[c].0)?);
        }
    }
    let rate = |c: usize, k: usize| sims[c].1 as f64 / times[c][k];
    let cases = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let ratios: Vec<f64> = (0..rounds as usize)
                .map(|k| rate(c, k) / rate(0, k))
                .collect();
            let ms = 1e3 * median(times[c].clone());
            VersusCase {
                case: name.clone(),
                particles: sims[c].1,
                ms_per_step: ms,
                particle_steps_per_s: sims[c].1 as f64 / (ms / 1e3),
                vs_first_range: span(&ratios),
                vs_first: median(ratios),
            }
        })
        .collect();
    Ok(VersusReport {
        threads: pool.current_num_threads(),
        rounds,
        cases,
    })
}

/// One step of a case at its stable time step; its wall time (s).
fn step(sim: &mut CaseSim) -> Result<f64, BenchError> {
    let t0 = Instant::now();
    match sim {
        CaseSim::D2(s) => s.step(s.stable_dt())?,
        CaseSim::D3(s) => s.step(s.stable_dt())?,
    };
    Ok(t0.elapsed().as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_versus_run_times_every_case_in_every_round_against_the_first() {
        let names = ["fluid-131k", "fluid-2d-262k", "fluid-131k"].map(String::from);
        let r = run_versus(&names, 3, 1, Lanes::Vector).unwrap();
        assert_eq!((r.threads, r.rounds, r.cases.len()), (1, 3, 3));
        assert_eq!(r.cases[0].particles, 131_072);
        assert!(r.cases[1].particles > 0);
        assert_eq!(r.cases[0].vs_first_range, [1.0, 1.0]);
        for c in &r.cases {
            assert!(c.ms_per_step > 0.0 && c.ms_per_step.is_finite());
            assert!(c.vs_first_range[0] <= c.vs_first && c.vs_first <= c.vs_first_range[1]);
            let rate = c.particles as f64 / (c.ms_per_step / 1e3);
            assert!((c.particle_steps_per_s / rate - 1.0).abs() < 1e-12);
        }
        let unknown = ["fluid-131k", "nope"].map(String::from);
        assert!(matches!(
            run_versus(&unknown, 1, 1, Lanes::Scalar),
            Err(BenchError::UnknownCase(_))
        ));
    }
}
