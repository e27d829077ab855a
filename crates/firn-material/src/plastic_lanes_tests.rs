use crate::{Cone, Constitutive, CorrectedSand, Inertial, Sand, Snow, VariedSnow, VonMises};
use firn_math::{LaneMatrix, Matrix, Real, SIMD_WIDTH, SimdReal, lane_matrix};

/// A small deterministic generator in `[-0.5, 0.5)`.
struct Lcg(u32);

impl Lcg {
    fn next(&mut self) -> Real {
        self.0 = self.0.wrapping_mul(1664525).wrapping_add(1013904223);
        (self.0 >> 8) as Real / (1 << 24) as Real - 0.5
    }
}

/// The bits of a state, through its `Debug` form (`f32`'s is the shortest that reads back to
/// the same bits; `-0.0` shows its sign).
fn bits<S: std::fmt::Debug>(s: &S) -> String {
    format!("{s:?}")
}

/// Runs `steps` steps of a batch of `n` particles through `advance_lanes` and, from the same
/// states, lane by lane through `advance`, and asserts the same bits after each step, of the
/// states, of the stresses (`kirchhoff_lanes` against `kirchhoff`) and of the wave speeds.
/// The gradients stretch, shear and spin each lane differently: most lanes a little per step
/// (the warm start's case), one by up to a third per step (large steps: the Jacobi sweeps give
/// up now and then), one crushed through zero volume in a step (an inverted trial) and one
/// with a NaN entry. Then again with a time step a thousand times shorter, where the steel
/// stays elastic (its batches skip the radial return's exponentials) and the rotations are
/// smaller (more of them first order).
fn same_bits_as_scalar<M: Constitutive<D>, const D: usize>(m: &M, start: M::State) {
    let mut rng = Lcg(3);
    for (n, dt) in [(3, 1e-3), (SIMD_WIDTH, 1e-3), (SIMD_WIDTH, 1e-6)] {
        let mut batch = [start; SIMD_WIDTH];
        let mut one = batch;
        for step in 0..60 {
            let grads: [Matrix<D>; SIMD_WIDTH] = std::array::from_fn(|l| {
                let size = [20.0, 60.0, 200.0, 2.0, 300.0, 40.0, 5.0, 80.0][l];
                let mut g = Matrix::<D>::from_fn(|_, _| size * rng.next());
                if l == 4 && step % 7 != 0 {
                    g *= 0.01;
                }
                if l == 2 && step == 30 {
                    g[(0, 0)] = -2000.0;
                }
                if l == 5 && step == 45 {
                    g[(1, 0)] = Real::NAN;
                }
                g
            });
            let lanes: LaneMatrix<D> = std::array::from_fn(|a| {
                std::array::from_fn(|b| SimdReal::new(std::array::from_fn(|l| grads[l][(a, b)])))
            });
            m.advance_lanes(&mut batch, &lanes, dt, n);
            let tau = m.kirchhoff_lanes(&batch, n);
            let waves = m.wave_speed_lanes(&batch, n);
            assert!(waves[n..].iter().all(|c| *c == 0.0), "padding");
            for l in 0..n {
                let c = m.wave_speed_at(&batch[l]);
                assert_eq!(
                    waves[l].to_bits(),
                    c.to_bits(),
                    "{} wave speed, lane {l}",
                    M::NAME
                );
                m.advance(&mut one[l], &grads[l], dt);
                assert_eq!(
                    bits(&batch[l]),
                    bits(&one[l]),
                    "{} lane {l} of {n}, step {step}",
                    M::NAME
                );
                let want = m.kirchhoff(&one[l]).map(Real::to_bits);
                assert_eq!(
                    lane_matrix(&tau, l).map(Real::to_bits),
                    want,
                    "{} stress, lane {l}, step {step}",
                    M::NAME
                );
            }
        }
        // The states moved.
        assert_ne!(bits(&batch[0]), bits(&start));
    }
}

#[test]
fn the_batch_plastic_models_give_each_lane_the_bits_of_the_scalar_ones() {
    fn each<const D: usize>()
    where
        Snow: Constitutive<D>,
    {
        let snow = Snow::stomakhin_2013();
        same_bits_as_scalar::<_, D>(&snow, Constitutive::<D>::rest_state(&snow));
        let varied = VariedSnow::new(snow, 2.0).unwrap();
        same_bits_as_scalar::<_, D>(&varied, varied.rest_state_with::<D>(1.7).unwrap());
        let sand = Sand::klar_2016();
        same_bits_as_scalar::<_, D>(&sand, Constitutive::<D>::rest_state(&sand));
        let corrected = CorrectedSand(sand);
        same_bits_as_scalar::<_, D>(&corrected, Constitutive::<D>::rest_state(&corrected));
        // Cohesion, mu(I) friction and the plane-strain cone.
        let soil = Sand {
            cone: Cone::PlaneStrain,
            ..Sand::new(3.537e5, 0.3, 1800.0, [30.0, 5.0, 0.5, 2.0], 5e3)
                .unwrap()
                .with_inertial(Inertial::jop_2006(1e-3).unwrap())
        };
        same_bits_as_scalar::<_, D>(&soil, Constitutive::<D>::rest_state(&soil));
        let corrected = CorrectedSand(soil);
        same_bits_as_scalar::<_, D>(&corrected, Constitutive::<D>::rest_state(&corrected));
        let steel = VonMises::new(2e5, 0.3, 1000.0, 3e3, 1e3).unwrap();
        same_bits_as_scalar::<_, D>(&steel, Constitutive::<D>::rest_state(&steel));
    }
    each::<3>();
    each::<2>();
}
