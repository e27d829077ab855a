//! Continuous emitters: a source region that adds particles to a body at a steady rate (a
//! pouring source): a box, or any shape inside a box given by an inside test (a sphere, a
//! cylinder, a closed mesh).

use firn_math::{Real, Vector};
use std::sync::Arc;

/// Inside test of an emitter's source region (world coordinates, m).
pub type InsideTest<const D: usize> = Arc<dyn Fn(&Vector<D>) -> bool + Send + Sync>;

/// Adds particles of body `body` uniformly at random inside a source region, at `rate`
/// particles per second, moving at `velocity`, from `start` to `stop` (s). Deterministic: the
/// positions of each step come from a generator seeded by `seed` and the step index.
#[derive(Clone)]
pub struct Emitter<const D: usize> {
    /// Index of the body that receives the particles.
    pub body: usize,
    /// Lower corner of the source box (m); the bounding box when `inside` is set.
    pub min: [Real; D],
    /// Upper corner of the source box (m).
    pub max: [Real; D],
    /// The source region within the box (`None`: the whole box).
    pub inside: Option<InsideTest<D>>,
    /// Velocity of the emitted particles (m/s).
    pub velocity: [Real; D],
    /// Particles per second.
    pub rate: f64,
    /// Emission starts at this time (s).
    pub start: f64,
    /// Emission stops at this time (s).
    pub stop: f64,
    /// Seed of the position generator.
    pub seed: u64,
}

impl<const D: usize> std::fmt::Debug for Emitter<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Emitter")
            .field("body", &self.body)
            .field("min", &self.min)
            .field("max", &self.max)
            .field("shaped", &self.inside.is_some())
            .field("velocity", &self.velocity)
            .field("rate", &self.rate)
            .field("start", &self.start)
            .field("stop", &self.stop)
            .field("seed", &self.seed)
            .finish()
    }
}

/// Candidate draws per particle before a shaped source gives up on a step (a region that
/// fills less than 1/64 of its box emits fewer particles than asked).
const DRAWS_PER_PARTICLE: usize = 64;

/// The most particles one emitter adds in one step: 2^22 (about 4.2 million, some 0.5 GB of 3D
/// particle state). A pour of 1 m^3/s at dx = 1/256 m, 8 particles per cell and 1e-4 s steps
/// adds about 13 000 per step, the shipped scenes fewer than ten. An emitter owing more is
/// refused ([`crate::SimError::EmissionTooLarge`]) instead of allocating for it.
pub const MAX_EMITTED_PER_STEP: usize = 1 << 22;

/// An emitter owes more particles in one step than [`MAX_EMITTED_PER_STEP`], or a count that
/// is not a finite number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmissionTooLarge {
    /// The particles owed in that step (may be infinite or NaN).
    pub per_step: f64,
}

impl<const D: usize> Emitter<D> {
    /// The whole particles due in a step of `dt` seconds, with `debt` the fraction carried over
    /// from earlier steps (updated to the new fraction). Refuses a count that is not finite or
    /// above [`MAX_EMITTED_PER_STEP`], leaving `debt` as it was.
    pub fn take_due(&self, debt: &mut f64, dt: f64) -> Result<usize, EmissionTooLarge> {
        let owed = *debt + self.rate * dt;
        // `!(owed < limit)` also refuses NaN.
        if !(owed.is_finite() && owed < (MAX_EMITTED_PER_STEP + 1) as f64) {
            return Err(EmissionTooLarge { per_step: owed });
        }
        let n = owed.floor().max(0.0);
        *debt = owed - n;
        Ok(n as usize)
    }

    /// Positions of `n` particles for step `step`: uniform in the source region (rejection
    /// sampling in its box), from a PCG stream seeded by (seed, step), so a run is reproducible
    /// whatever the thread count. Refuses `n` above [`MAX_EMITTED_PER_STEP`].
    pub fn positions(&self, step: u64, n: usize) -> Result<Vec<Vector<D>>, EmissionTooLarge> {
        use rand::{RngExt, SeedableRng};
        if n > MAX_EMITTED_PER_STEP {
            return Err(EmissionTooLarge { per_step: n as f64 });
        }
        let mut rng =
            rand_pcg::Pcg64::seed_from_u64(self.seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let mut out = Vec::with_capacity(n);
        for _ in 0..n * DRAWS_PER_PARTICLE {
            if out.len() == n {
                break;
            }
            let mut x = Vector::<D>::zeros();
            for a in 0..D {
                x[a] = self.min[a] + rng.random::<Real>() * (self.max[a] - self.min[a]);
            }
            if self.inside.as_ref().is_none_or(|inside| inside(&x)) {
                out.push(x);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn emitter(inside: Option<InsideTest<2>>) -> Emitter<2> {
        Emitter {
            body: 0,
            min: [-1.0, -1.0],
            max: [1.0, 1.0],
            inside,
            velocity: [0.0, 0.0],
            rate: 1.0,
            start: 0.0,
            stop: 1.0,
            seed: 7,
        }
    }

    #[test]
    fn a_shaped_source_emits_only_inside_and_is_reproducible() {
        let disc: InsideTest<2> = Arc::new(|x: &Vector<2>| x.norm() <= 0.5);
        let e = emitter(Some(disc));
        let x = e.positions(3, 500).unwrap();
        assert_eq!(x.len(), 500);
        assert!(x.iter().all(|p| p.norm() <= 0.5));
        // Uniform: about a quarter of the disc's area lies within radius 0.25.
        let inner = x.iter().filter(|p| p.norm() <= 0.25).count();
        assert!((90..160).contains(&inner), "{inner}");
        assert_eq!(e.positions(3, 500).unwrap(), x);
        assert_ne!(e.positions(4, 500).unwrap(), x);
        let boxed = emitter(None).positions(3, 500).unwrap();
        assert!(boxed.iter().any(|p| p.norm() > 0.9));
    }

    #[test]
    fn an_empty_region_gives_up_instead_of_looping() {
        let none: InsideTest<2> = Arc::new(|_: &Vector<2>| false);
        assert!(emitter(Some(none)).positions(0, 10).unwrap().is_empty());
    }

    #[test]
    fn the_due_count_carries_fractions_and_refuses_a_huge_or_non_finite_one() {
        let mut e = emitter(None);
        e.rate = 250.0;
        let mut debt = 0.5;
        assert_eq!(e.take_due(&mut debt, 0.01), Ok(3));
        assert_eq!(debt, 0.0);
        // A flow rate of 1e30 particles per second once panicked with `capacity overflow`.
        for rate in [
            1e30,
            f64::INFINITY,
            f64::NAN,
            (MAX_EMITTED_PER_STEP + 1) as f64,
        ] {
            e.rate = rate;
            let mut debt = 0.25;
            let err = e.take_due(&mut debt, 1.0).unwrap_err();
            assert!(
                err.per_step.is_nan() || err.per_step > MAX_EMITTED_PER_STEP as f64,
                "{rate}: {err:?}"
            );
            assert_eq!(debt, 0.25, "a refused step leaves the debt alone");
        }
        e.rate = MAX_EMITTED_PER_STEP as f64;
        assert_eq!(e.take_due(&mut 0.0, 1.0), Ok(MAX_EMITTED_PER_STEP));
    }

    #[test]
    fn positions_refuse_a_count_above_the_limit_without_allocating() {
        let e = emitter(None);
        let err = e.positions(0, usize::MAX).unwrap_err();
        assert_eq!(err.per_step, usize::MAX as f64);
        assert!(e.positions(0, MAX_EMITTED_PER_STEP + 1).is_err());
    }
}
