//! Per-particle state as plain `f32` words (for bit-exact checkpoints) and as named output
//! columns (for PLY and VDB export).
//!
//! Every model's state is a handful of `f32`s; [`Snapshot::pack`] writes them in a fixed order
//! and [`Snapshot::unpack`] reads them back bit for bit, so a restarted run continues with exactly
//! the numbers it stopped with. [`Snapshot::COLUMNS`] names the physically meaningful scalars a
//! model carries beyond `J` (plastic volume ratio, damage, ...), each with the value a material
//! without that state would report, so bodies of different models share one output table.

use crate::fixed_corotated::Corotated3;
use crate::fracture::FractureState;
use crate::model::Constitutive;
use crate::sand::{CorrectedSandState, SandState};
use crate::snow::{SnowState, VariedSnowState};
use crate::viscous::ViscousState;
use crate::von_mises::VonMisesState;
use crate::{
    CorrectedSand, FixedCorotated, Fluid, Fracture, NeoHookean, Sand, Snow, VariedSnow,
    ViscousFluid, VonMises,
};
use firn_math::{Matrix, Quat, Real, SymTensor};

/// A named per-particle scalar a model exports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Column {
    /// Column name in output files (PLY property, VDB grid).
    pub name: &'static str,
    /// Value reported for particles whose model lacks this state (e.g. damage 0, J_P 1).
    pub neutral: f32,
}

/// Plastic volume ratio `J_P` (snow), 1 where a model has no plasticity of volume.
pub const JP: Column = Column {
    name: "jp",
    neutral: 1.0,
};
/// Damage `d` in [0, 1] (fracture), 0 for models that do not crack.
pub const DAMAGE: Column = Column {
    name: "damage",
    neutral: 0.0,
};
/// Accumulated plastic strain (sand hardening `q`, von Mises `alpha`), 0 for elastic models.
pub const PLASTIC_STRAIN: Column = Column {
    name: "plastic_strain",
    neutral: 0.0,
};

/// Flattening of a model's state, and the scalars it exports.
pub trait Snapshot<const D: usize>: Constitutive<D> {
    /// `f32` words per particle state.
    const WORDS: usize;
    /// Scalars this model exports beyond `J`, in a fixed order.
    const COLUMNS: &'static [Column] = &[];

    /// Append the [`Snapshot::WORDS`] words of `s` to `out`.
    fn pack(s: &Self::State, out: &mut Vec<f32>);

    /// The state whose words are `w` (exactly [`Snapshot::WORDS`] long).
    fn unpack(w: &[f32]) -> Self::State;

    /// The values of [`Snapshot::COLUMNS`] for state `s`, written to `out` (same length).
    fn column_values(&self, _s: &Self::State, _out: &mut [f32]) {}
}

#[inline]
fn put_matrix<const D: usize>(m: &Matrix<D>, out: &mut Vec<f32>) {
    out.extend_from_slice(m.as_slice());
}

#[inline]
fn get_matrix<const D: usize>(w: &[f32]) -> Matrix<D> {
    Matrix::<D>::from_column_slice(&w[..D * D])
}

/// Words of a kept principal frame (`firn_math::frame`, a unit quaternion).
const FRAME_WORDS: usize = 4;

#[inline]
fn get_quat(w: &[f32]) -> Quat {
    [w[0], w[1], w[2], w[3]]
}

impl<const D: usize> Snapshot<D> for Fluid {
    const WORDS: usize = 1;
    #[inline]
    fn pack(s: &Real, out: &mut Vec<f32>) {
        out.push(*s);
    }
    #[inline]
    fn unpack(w: &[f32]) -> Real {
        w[0]
    }
}

impl<const D: usize> Snapshot<D> for NeoHookean {
    const WORDS: usize = D * D;
    #[inline]
    fn pack(s: &Matrix<D>, out: &mut Vec<f32>) {
        put_matrix(s, out);
    }
    #[inline]
    fn unpack(w: &[f32]) -> Matrix<D> {
        get_matrix(w)
    }
}

impl Snapshot<2> for FixedCorotated {
    const WORDS: usize = 4;
    #[inline]
    fn pack(s: &Matrix<2>, out: &mut Vec<f32>) {
        put_matrix(s, out);
    }
    #[inline]
    fn unpack(w: &[f32]) -> Matrix<2> {
        get_matrix(w)
    }
}

impl Snapshot<3> for FixedCorotated {
    const WORDS: usize = 13;
    #[inline]
    fn pack(s: &Corotated3, out: &mut Vec<f32>) {
        put_matrix(&s.f, out);
        out.extend_from_slice(&s.q);
    }
    #[inline]
    fn unpack(w: &[f32]) -> Corotated3 {
        Corotated3 {
            f: get_matrix(w),
            q: get_quat(&w[9..]),
        }
    }
}

impl<const D: usize> Snapshot<D> for Snow {
    const WORDS: usize = D * D + 1 + FRAME_WORDS + SymTensor::<D>::WORDS;
    const COLUMNS: &'static [Column] = &[JP];
    #[inline]
    fn pack(s: &SnowState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.fe, out);
        out.push(s.jp);
        out.extend_from_slice(&s.frame);
        out.extend_from_slice(s.tau.words());
    }
    #[inline]
    fn unpack(w: &[f32]) -> SnowState<D> {
        SnowState {
            fe: get_matrix(w),
            jp: w[D * D],
            frame: get_quat(&w[D * D + 1..]),
            tau: SymTensor::from_words(&w[D * D + 1 + FRAME_WORDS..]),
        }
    }
    fn column_values(&self, s: &SnowState<D>, out: &mut [f32]) {
        out[0] = s.jp;
    }
}

impl<const D: usize> Snapshot<D> for VariedSnow {
    const WORDS: usize = D * D + 2 + FRAME_WORDS + SymTensor::<D>::WORDS;
    const COLUMNS: &'static [Column] = &[JP];
    #[inline]
    fn pack(s: &VariedSnowState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.fe, out);
        out.push(s.jp);
        out.push(s.hardness);
        out.extend_from_slice(&s.frame);
        out.extend_from_slice(s.tau.words());
    }
    #[inline]
    fn unpack(w: &[f32]) -> VariedSnowState<D> {
        VariedSnowState {
            fe: get_matrix(w),
            jp: w[D * D],
            hardness: w[D * D + 1],
            frame: get_quat(&w[D * D + 2..]),
            tau: SymTensor::from_words(&w[D * D + 2 + FRAME_WORDS..]),
        }
    }
    fn column_values(&self, s: &VariedSnowState<D>, out: &mut [f32]) {
        out[0] = s.jp;
    }
}

impl<const D: usize> Snapshot<D> for Sand {
    const WORDS: usize = D * D + 1 + FRAME_WORDS + SymTensor::<D>::WORDS;
    const COLUMNS: &'static [Column] = &[PLASTIC_STRAIN];
    #[inline]
    fn pack(s: &SandState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.fe, out);
        out.push(s.q);
        out.extend_from_slice(&s.frame);
        out.extend_from_slice(s.tau.words());
    }
    #[inline]
    fn unpack(w: &[f32]) -> SandState<D> {
        SandState {
            fe: get_matrix(w),
            q: w[D * D],
            frame: get_quat(&w[D * D + 1..]),
            tau: SymTensor::from_words(&w[D * D + 1 + FRAME_WORDS..]),
        }
    }
    fn column_values(&self, s: &SandState<D>, out: &mut [f32]) {
        out[0] = s.q;
    }
}

impl<const D: usize> Snapshot<D> for CorrectedSand {
    const WORDS: usize = D * D + 2 + FRAME_WORDS + SymTensor::<D>::WORDS;
    const COLUMNS: &'static [Column] = &[PLASTIC_STRAIN];
    #[inline]
    fn pack(s: &CorrectedSandState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.fe, out);
        out.push(s.q);
        out.push(s.vc);
        out.extend_from_slice(&s.frame);
        out.extend_from_slice(s.tau.words());
    }
    #[inline]
    fn unpack(w: &[f32]) -> CorrectedSandState<D> {
        CorrectedSandState {
            fe: get_matrix(w),
            q: w[D * D],
            vc: w[D * D + 1],
            frame: get_quat(&w[D * D + 2..]),
            tau: SymTensor::from_words(&w[D * D + 2 + FRAME_WORDS..]),
        }
    }
    fn column_values(&self, s: &CorrectedSandState<D>, out: &mut [f32]) {
        out[0] = s.q;
    }
}

impl<const D: usize> Snapshot<D> for ViscousFluid {
    const WORDS: usize = 1 + D * D;
    #[inline]
    fn pack(s: &ViscousState<D>, out: &mut Vec<f32>) {
        out.push(s.j);
        put_matrix(&s.tau_v, out);
    }
    #[inline]
    fn unpack(w: &[f32]) -> ViscousState<D> {
        ViscousState {
            j: w[0],
            tau_v: get_matrix(&w[1..]),
        }
    }
}

impl<const D: usize> Snapshot<D> for VonMises {
    const WORDS: usize = D * D + 1 + FRAME_WORDS + SymTensor::<D>::WORDS;
    const COLUMNS: &'static [Column] = &[PLASTIC_STRAIN];
    #[inline]
    fn pack(s: &VonMisesState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.fe, out);
        out.push(s.alpha);
        out.extend_from_slice(&s.frame);
        out.extend_from_slice(s.tau.words());
    }
    #[inline]
    fn unpack(w: &[f32]) -> VonMisesState<D> {
        VonMisesState {
            fe: get_matrix(w),
            alpha: w[D * D],
            frame: get_quat(&w[D * D + 1..]),
            tau: SymTensor::from_words(&w[D * D + 1 + FRAME_WORDS..]),
        }
    }
    fn column_values(&self, s: &VonMisesState<D>, out: &mut [f32]) {
        out[0] = s.alpha;
    }
}

impl<const D: usize> Snapshot<D> for Fracture {
    const WORDS: usize = D * D + 1 + FRAME_WORDS;
    const COLUMNS: &'static [Column] = &[DAMAGE];
    #[inline]
    fn pack(s: &FractureState<D>, out: &mut Vec<f32>) {
        put_matrix(&s.f, out);
        out.push(s.kappa);
        out.extend_from_slice(&s.frame);
    }
    #[inline]
    fn unpack(w: &[f32]) -> FractureState<D> {
        FractureState {
            f: get_matrix(w),
            kappa: w[D * D],
            frame: get_quat(&w[D * D + 1..]),
        }
    }
    fn column_values(&self, s: &FractureState<D>, out: &mut [f32]) {
        out[0] = self.damage(s.kappa);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Matrix3;

    /// Pack then unpack returns the same bits, and uses exactly `WORDS` words.
    fn round_trip<const D: usize, M: Snapshot<D>>(s: M::State)
    where
        M::State: PartialEq,
    {
        let mut w = Vec::new();
        M::pack(&s, &mut w);
        assert_eq!(w.len(), M::WORDS, "{}", M::NAME);
        assert_eq!(M::unpack(&w), s, "{}", M::NAME);
    }

    fn odd_matrix<const D: usize>() -> Matrix<D> {
        Matrix::<D>::from_fn(|i, j| 1.0 + 0.1 * (i as f32) - 0.37 * (j as f32) + 1e-7)
    }

    #[test]
    fn every_state_round_trips_bit_for_bit() {
        round_trip::<2, Fluid>(0.987_654_3);
        round_trip::<3, NeoHookean>(odd_matrix::<3>());
        round_trip::<2, FixedCorotated>(odd_matrix::<2>());
        round_trip::<3, FixedCorotated>(Corotated3 {
            f: odd_matrix::<3>(),
            q: [0.5, -0.5, 0.5, 0.5],
        });
        round_trip::<3, Snow>(SnowState {
            fe: odd_matrix::<3>(),
            jp: 0.93,
            frame: [0.5, -0.5, 0.5, 0.5],
            tau: SymTensor([2.5e3, -1.25e2, 7.5e1, 3.0e-1, -4.0e4, 6.5e2]),
        });
        round_trip::<2, VariedSnow>(VariedSnowState {
            fe: odd_matrix::<2>(),
            jp: 1.01,
            hardness: 0.731,
            frame: [0.5, -0.5, 0.5, 0.5],
            tau: SymTensor([2.5e3, -1.25e2, 7.5e1, 0.0, 0.0, 0.0]),
        });
        round_trip::<2, Sand>(SandState {
            fe: odd_matrix::<2>(),
            q: 0.01,
            frame: [0.5, -0.5, 0.5, 0.5],
            tau: SymTensor([1.5e3, -2.25e2, 7.0e2, 0.0, 0.0, 0.0]),
        });
        round_trip::<3, CorrectedSand>(CorrectedSandState {
            fe: odd_matrix::<3>(),
            q: 0.02,
            vc: 0.003,
            frame: [0.5, -0.5, 0.5, 0.5],
            tau: SymTensor([1.5e3, -2.25e2, 7.0e2, 3.1e1, -4.4e4, 5.5e-3]),
        });
        round_trip::<2, ViscousFluid>(ViscousState {
            j: 0.99,
            tau_v: odd_matrix::<2>(),
        });
        round_trip::<3, VonMises>(VonMisesState {
            fe: Matrix3::identity(),
            alpha: 0.2,
            frame: [0.5, -0.5, 0.5, 0.5],
            tau: SymTensor([-1.5e8, 2.25e2, 7.0e6, 3.1e1, -4.4e4, 5.5e-3]),
        });
        round_trip::<2, Fracture>(FractureState {
            f: odd_matrix::<2>(),
            kappa: 3e-4,
            frame: [0.5, -0.5, 0.5, 0.5],
        });
    }

    #[test]
    fn columns_report_the_physical_state() {
        let snow = Snow::stomakhin_2013();
        let mut out = [0.0];
        Snapshot::<3>::column_values(&snow, &snow.state(Matrix3::identity(), 0.8), &mut out);
        assert_eq!(out[0], 0.8);
        let glass = Fracture::new(7e10, 0.22, 2500.0, 5e7, 100.0, 1e-3).unwrap();
        let broken = FractureState::<2> {
            f: Matrix::<2>::identity(),
            kappa: 1.0,
            frame: [0.5, -0.5, 0.5, 0.5],
        };
        Snapshot::<2>::column_values(&glass, &broken, &mut out);
        assert_eq!(out[0], 1.0, "a particle far past eps_f is fully damaged");
    }
}
