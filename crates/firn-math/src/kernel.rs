//! B-spline interpolation kernels (Steffen, Kirby, Berzins 2008; Jiang et al. 2016, sec. 9.1).
//!
//! A kernel maps a particle position (in grid units, `x / dx`) to the first node of its stencil
//! and the per-axis weights `w` and weight derivatives `dw` (per grid unit) of the `WIDTH` nodes
//! starting there. Weights along one axis sum to one and reproduce linear functions, which is what
//! makes APIC / MLS-MPM conserve angular momentum.

use crate::Real;
use crate::simd::{Lane, SimdReal};

/// Per-axis weights and their derivatives (with respect to `x / dx`) for one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// Index of the first node of the stencil along this axis.
    pub base: i32,
    /// Weights of nodes `base .. base + WIDTH` (unused trailing entries are zero).
    pub w: [Real; 4],
    /// Derivatives d w / d(x/dx) of the same nodes; divide by dx for physical gradients.
    pub dw: [Real; 4],
}

/// Per-axis weights and their derivatives for a batch of particles, one per lane
/// ([`Kernel::lane_weights`]): lane `l` of each field holds what [`Kernel::weights`] gives for
/// lane `l` of the position, bit for bit, with the first node as a (whole) real.
#[derive(Clone, Copy, Debug)]
pub struct LaneWeights {
    /// Index of the first node of the stencil along this axis, as a real.
    pub base: SimdReal,
    /// Weights of nodes `base .. base + WIDTH` (unused trailing entries are zero).
    pub w: [SimdReal; 4],
    /// Derivatives d w / d(x/dx) of the same nodes.
    pub dw: [SimdReal; 4],
}

/// A B-spline kernel: support width and the inverse inertia-like tensor scale of APIC.
pub trait Kernel: Copy + Send + Sync + 'static {
    /// Number of nodes per axis in the stencil.
    const WIDTH: usize;
    /// `D_p^{-1} = DINV / dx^2` (Jiang et al. 2015, sec. 5.3): 4 for quadratic, 3 for cubic.
    const DINV: Real;
    /// Which kernel this is (for logs and scene round trips).
    const KIND: KernelKind;
    /// Stencil start and weights along one axis for a position `xg = x / dx` in grid units.
    fn weights(xg: Real) -> Weights;
    /// [`Kernel::weights`] for a batch of positions, one per lane, from the same formula.
    fn lane_weights(xg: SimdReal) -> LaneWeights;
    /// Only the stencil start of [`Kernel::weights`] (binning needs no weights).
    fn base(xg: Real) -> i32;
}

/// Runtime name of a kernel, as chosen in a scene file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KernelKind {
    /// Quadratic B-spline: 3 nodes per axis, the default.
    #[default]
    Quadratic,
    /// Cubic B-spline: 4 nodes per axis, smoother and more expensive.
    Cubic,
}

impl KernelKind {
    /// Nodes per axis in the stencil.
    pub fn width(self) -> usize {
        match self {
            KernelKind::Quadratic => Quadratic::WIDTH,
            KernelKind::Cubic => Cubic::WIDTH,
        }
    }
}

impl std::fmt::Display for KernelKind {
    /// The name in scene files (`sim.kernel`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            KernelKind::Quadratic => "quadratic",
            KernelKind::Cubic => "cubic",
        })
    }
}

/// Quadratic B-spline kernel (3 nodes per axis).
#[derive(Clone, Copy, Debug, Default)]
pub struct Quadratic;

/// Cubic B-spline kernel (4 nodes per axis).
#[derive(Clone, Copy, Debug, Default)]
pub struct Cubic;

impl Kernel for Quadratic {
    const WIDTH: usize = 3;
    const DINV: Real = 4.0;
    const KIND: KernelKind = KernelKind::Quadratic;

    #[inline(always)]
    fn base(xg: Real) -> i32 {
        (xg - 0.5).floor() as i32
    }

    #[inline(always)]
    fn weights(xg: Real) -> Weights {
        let (base, w, dw) = quadratic(xg);
        Weights {
            base: base as i32,
            w,
            dw,
        }
    }

    #[inline(always)]
    fn lane_weights(xg: SimdReal) -> LaneWeights {
        let (base, w, dw) = quadratic(xg);
        LaneWeights { base, w, dw }
    }
}

/// The quadratic B-spline along one axis: first node, weights and derivatives.
#[inline(always)]
fn quadratic<T: Lane>(xg: T) -> (T, [T; 4], [T; 4]) {
    // Nodes base, base+1, base+2 with fx = xg - base in [0.5, 1.5).
    let half = T::splat(0.5);
    let base = (xg - half).floor();
    let fx = xg - base;
    let a = T::splat(1.5) - fx;
    let c = fx - half;
    // The middle weight and derivative close the partition of unity exactly in f32, so the
    // transfers neither create nor destroy momentum through rounding.
    let (w0, w2) = (half * a * a, half * c * c);
    let zero = T::splat(0.0);
    (
        base,
        [w0, T::splat(1.0) - w0 - w2, w2, zero],
        [-a, a - c, c, zero],
    )
}

impl Kernel for Cubic {
    const WIDTH: usize = 4;
    const DINV: Real = 3.0;
    const KIND: KernelKind = KernelKind::Cubic;

    #[inline(always)]
    fn base(xg: Real) -> i32 {
        (xg.floor() - 1.0) as i32
    }

    #[inline(always)]
    fn weights(xg: Real) -> Weights {
        let (base, w, dw) = cubic(xg);
        Weights {
            base: base as i32,
            w,
            dw,
        }
    }

    #[inline(always)]
    fn lane_weights(xg: SimdReal) -> LaneWeights {
        let (base, w, dw) = cubic(xg);
        LaneWeights { base, w, dw }
    }
}

/// The cubic B-spline along one axis: first node, weights and derivatives.
#[inline(always)]
fn cubic<T: Lane>(xg: T) -> (T, [T; 4], [T; 4]) {
    // Nodes base .. base+3 with fx = xg - base in [1, 2); distances 1+t, t, 1-t, 2-t.
    let one = T::splat(1.0);
    let half = T::splat(0.5);
    let sixth = |x: T| x / T::splat(6.0);
    let base = xg.floor() - one;
    let t = xg - base - one;
    let s = one - t;
    let w0 = sixth(s * s * s);
    let w1 = (half * t - one) * t * t + T::splat(2.0 / 3.0);
    let w3 = sixth(t * t * t);
    // w2 closes the partition of unity exactly: 2/3 rounds up in f32, and two rounded
    // copies of it made the weights sum to 1 + 3e-8, a steady momentum gain per step.
    let w2 = one - w0 - w1 - w3;
    let dw0 = -(half * s * s);
    let dw1 = (T::splat(1.5) * t - T::splat(2.0)) * t;
    let dw3 = half * t * t;
    let dw2 = -(dw0 + dw1 + dw3);
    (base, [w0, w1, w2, w3], [dw0, dw1, dw2, dw3])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check<K: Kernel>() {
        for k in 0..1000 {
            let xg = 3.0 + k as Real * 0.001_37;
            let wt = K::weights(xg);
            assert_eq!(K::base(xg), wt.base);
            let sum: Real = wt.w[..K::WIDTH].iter().sum();
            assert!(
                (sum - 1.0).abs() < 1e-5,
                "partition of unity at {xg}: {sum}"
            );
            // Linear reproduction: sum w_i * x_i == x.
            let first: Real = (0..K::WIDTH)
                .map(|i| wt.w[i] * (wt.base as Real + i as Real))
                .sum();
            assert!(
                (first - xg).abs() < 1e-4,
                "linear reproduction at {xg}: {first}"
            );
            // Derivatives sum to zero and reproduce d x / d x = 1.
            let dsum: Real = wt.dw[..K::WIDTH].iter().sum();
            assert!(dsum.abs() < 1e-5);
            let dfirst: Real = (0..K::WIDTH)
                .map(|i| wt.dw[i] * (wt.base as Real + i as Real))
                .sum();
            assert!((dfirst - 1.0).abs() < 1e-4);
            // Derivative matches a finite difference of the weights.
            let h = 1e-3;
            let wp = K::weights(xg + h);
            if wp.base == wt.base {
                for i in 0..K::WIDTH {
                    let fd = (wp.w[i] - wt.w[i]) / h;
                    assert!(
                        (fd - wt.dw[i]).abs() < 5e-3,
                        "dw[{i}] at {xg}: {fd} vs {}",
                        wt.dw[i]
                    );
                }
            }
        }
    }

    #[test]
    fn quadratic_is_a_partition_of_unity_with_consistent_gradients() {
        check::<Quadratic>();
    }

    #[test]
    fn cubic_is_a_partition_of_unity_with_consistent_gradients() {
        check::<Cubic>();
    }

    /// Lane `l` of the batch weights against the scalar weights of lane `l`'s position.
    fn lanes_match<K: Kernel>() {
        for k in 0..500 {
            let xs: [Real; 8] = std::array::from_fn(|l| 2.0 + (k * 8 + l) as Real * 0.000_913);
            let lw = K::lane_weights(SimdReal::new(xs));
            let (base, w, dw) = (
                lw.base.to_array(),
                lw.w.map(|v| v.to_array()),
                lw.dw.map(|v| v.to_array()),
            );
            for (l, &x) in xs.iter().enumerate() {
                let wt = K::weights(x);
                assert_eq!(base[l] as i32, wt.base, "base at {x}");
                for i in 0..4 {
                    assert_eq!(w[i][l].to_bits(), wt.w[i].to_bits(), "w[{i}] at {x}");
                    assert_eq!(dw[i][l].to_bits(), wt.dw[i].to_bits(), "dw[{i}] at {x}");
                }
            }
        }
    }

    #[test]
    fn batch_weights_are_the_scalar_weights_bit_for_bit() {
        lanes_match::<Quadratic>();
        lanes_match::<Cubic>();
    }

    #[test]
    fn stencil_starts_where_the_support_starts() {
        // Quadratic support is |x - x_i| < 1.5: a particle at 2.0 touches nodes 1, 2, 3.
        assert_eq!(Quadratic::weights(2.0).base, 1);
        assert_eq!(Quadratic::weights(2.49).base, 1);
        assert_eq!(Quadratic::weights(2.51).base, 2);
        // Cubic support is |x - x_i| < 2: a particle at 2.5 touches nodes 1 .. 4.
        assert_eq!(Cubic::weights(2.5).base, 1);
    }
}
