//! Smooth random fields over a body, for per-particle material variation.
//!
//! A Gaussian random field of zero mean, unit variance and correlation
//! `exp(-r^2 / (2 l^2))`, approximated by a sum of random Fourier modes (the spectral
//! representation of Shinozuka and Deodatis 1991, with random wave vectors): `n(x) = sqrt(2 / N) sum_i cos(k_i . x + phi_i)` with each component of `k_i`
//! drawn from a normal distribution of standard deviation `1 / l` (the Fourier transform of the
//! Gaussian correlation) and `phi_i` uniform in `[0, 2 pi)`. Deterministic for a given seed.

use firn_math::{Real, Vector};
use rand::{RngExt, SeedableRng};

/// Fourier modes of a [`RandomField`]: enough that `n(x)` is close to Gaussian.
const MODES: usize = 64;

/// A smooth, seeded, zero-mean, unit-variance random scalar field in `D` dimensions.
#[derive(Clone, Debug)]
pub struct RandomField<const D: usize> {
    k: Vec<Vector<D>>,
    phase: Vec<Real>,
}

impl<const D: usize> RandomField<D> {
    /// The field of correlation length `length` (m, > 0) for `seed`.
    pub fn new(length: Real, seed: u64) -> Self {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut normal = || {
            // Box-Muller: a standard normal from two uniforms in (0, 1].
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let k = (0..MODES)
            .map(|_| Vector::<D>::from_fn(|_, _| (normal() / length as f64) as Real))
            .collect();
        let phase = (0..MODES)
            .map(|_| (rng.random::<f64>() * std::f64::consts::TAU) as Real)
            .collect();
        RandomField { k, phase }
    }

    /// The field's value at `x` (m).
    pub fn at(&self, x: &Vector<D>) -> Real {
        let sum: Real = self
            .k
            .iter()
            .zip(&self.phase)
            .map(|(k, phi)| (k.dot(x) + phi).cos())
            .sum();
        sum * (2.0 / MODES as Real).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Vector3;

    /// Values of the field on a lattice of `n^3` points `step` apart.
    fn lattice(f: &RandomField<3>, n: usize, step: Real) -> Vec<Real> {
        let mut out = Vec::with_capacity(n * n * n);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let x = Vector3::new(i as Real, j as Real, k as Real) * step;
                    out.push(f.at(&x));
                }
            }
        }
        out
    }

    #[test]
    fn the_field_has_zero_mean_unit_variance_and_its_correlation_length() {
        // Averaged over several seeds, on a region many lengths wide.
        let (l, n, step) = (0.02, 24, 0.01);
        let (mut mean, mut var, mut near, mut far, mut count) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for seed in 0..8 {
            let f = RandomField::<3>::new(l, seed);
            let v = lattice(&f, n, step);
            for i in 0..n * n * n {
                mean += v[i] as f64;
                var += (v[i] * v[i]) as f64;
                count += 1.0;
                // Neighbours along z at r = l / 2 (one step) and r = 3 l (six steps).
                if i % n + 6 < n {
                    near += (v[i] * v[i + 1]) as f64;
                    far += (v[i] * v[i + 6]) as f64;
                }
            }
        }
        let pairs = count * 18.0 / 24.0;
        let (mean, var) = (mean / count, var / count);
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!((var - 1.0).abs() < 0.15, "variance {var}");
        // Gaussian correlation: exp(-1/8) = 0.88 at l/2, exp(-4.5) = 0.011 at 3 l.
        let (near, far) = (near / pairs, far / pairs);
        assert!((near - 0.88).abs() < 0.1, "correlation at l/2: {near}");
        assert!(far.abs() < 0.1, "correlation at 3 l: {far}");
    }

    #[test]
    fn the_field_is_deterministic_for_a_seed() {
        let x = Vector3::new(0.3, 0.1, -0.2);
        assert_eq!(
            RandomField::<3>::new(0.05, 7).at(&x),
            RandomField::<3>::new(0.05, 7).at(&x)
        );
        assert_ne!(
            RandomField::<3>::new(0.05, 7).at(&x),
            RandomField::<3>::new(0.05, 8).at(&x)
        );
    }
}
