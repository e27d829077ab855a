//! Symmetric tensors kept in particle states (a plastic model's stress, computed once by its
//! return mapping for the next P2G): the upper triangle of a `D x D` matrix, row by row, in
//! [`SYM_WORDS`] words, `D (D + 1) / 2` of them used ([`SymTensor::WORDS`]; a 2D state keeps
//! three words of zeros, so one type serves both dimensions).

use crate::{Lane, Matrix, Real};

/// Words of a [`SymTensor`]: the upper triangle of a 3x3 matrix.
pub const SYM_WORDS: usize = 6;

/// A symmetric `D x D` tensor as its upper triangle ([`sym_word`] gives each entry's word).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SymTensor<const D: usize>(pub [Real; SYM_WORDS]);

/// The word of entry `(a, b)` (either order) of a symmetric `D x D` tensor: the upper triangle
/// row by row, `(0,0) (0,1) (0,2) (1,1) (1,2) (2,2)` in 3D and `(0,0) (0,1) (1,1)` in 2D.
#[inline(always)]
pub const fn sym_word<const D: usize>(a: usize, b: usize) -> usize {
    let (i, j) = if a <= b { (a, b) } else { (b, a) };
    // Rows 0..i hold D + (D - 1) + ... + (D - i + 1) words.
    i * D - i * (i.saturating_sub(1)) / 2 + (j - i)
}

impl<const D: usize> SymTensor<D> {
    /// The words a state stores: `D (D + 1) / 2`.
    pub const WORDS: usize = D * (D + 1) / 2;
    /// The zero tensor (the stress of a rest state).
    pub const ZERO: Self = SymTensor([0.0; SYM_WORDS]);

    /// The upper triangle of `m` (its lower triangle is not read).
    #[inline(always)]
    pub fn of(m: &Matrix<D>) -> Self {
        let mut w = [0.0; SYM_WORDS];
        for a in 0..D {
            for b in a..D {
                w[sym_word::<D>(a, b)] = m[(a, b)];
            }
        }
        SymTensor(w)
    }

    /// The full matrix, each lower entry the bits of its upper mirror.
    #[inline(always)]
    pub fn matrix(&self) -> Matrix<D> {
        Matrix::<D>::from_fn(|a, b| self.0[sym_word::<D>(a, b)])
    }

    /// The [`SymTensor::WORDS`] words a snapshot stores.
    #[inline(always)]
    pub fn words(&self) -> &[Real] {
        &self.0[..Self::WORDS]
    }

    /// The tensor of the first [`SymTensor::WORDS`] words of `w`.
    #[inline(always)]
    pub fn from_words(w: &[Real]) -> Self {
        let mut out = [0.0; SYM_WORDS];
        out[..Self::WORDS].copy_from_slice(&w[..Self::WORDS]);
        SymTensor(out)
    }

    /// Whether every entry is finite.
    #[inline(always)]
    pub fn is_finite(&self) -> bool {
        self.words().iter().all(|x| x.is_finite())
    }
}

/// The upper triangle of `U diag(t) U^T` (`u[a][i]` the `a`-th entry of the `i`-th column),
/// of a particle or of a batch on lanes (the same bits on each lane): entry `(a, b)` sums
/// `u[a][i] t[i] u[b][i]` over `i` in order. The words past `D (D + 1) / 2` are zero.
#[inline(always)]
pub fn sym_left_tensor<T: Lane, const D: usize>(u: &[[T; D]; D], t: &[T; D]) -> [T; SYM_WORDS] {
    let mut w = [T::splat(0.0); SYM_WORDS];
    for a in 0..D {
        let scaled: [T; D] = crate::array_fn(|i| u[a][i] * t[i]);
        for b in a..D {
            let mut x = scaled[0] * u[b][0];
            for i in 1..D {
                x = x + scaled[i] * u[b][i];
            }
            w[sym_word::<D>(a, b)] = x;
        }
    }
    w
}

/// The full matrix of the upper triangle `w` ([`sym_word`]), of a particle or of a batch on
/// lanes.
#[inline(always)]
pub fn sym_matrix<T: Copy, const D: usize>(w: &[T; SYM_WORDS]) -> [[T; D]; D] {
    crate::array_fn(|a| crate::array_fn(|b| w[sym_word::<D>(a, b)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Matrix2, Matrix3, SimdReal};

    #[test]
    fn sym_words_cover_the_upper_triangle_once() {
        let three: Vec<usize> = (0..3)
            .flat_map(|a| (a..3).map(move |b| sym_word::<3>(a, b)))
            .collect();
        assert_eq!(three, [0, 1, 2, 3, 4, 5]);
        let two: Vec<usize> = (0..2)
            .flat_map(|a| (a..2).map(move |b| sym_word::<2>(a, b)))
            .collect();
        assert_eq!(two, [0, 1, 2]);
        assert_eq!(sym_word::<3>(2, 1), sym_word::<3>(1, 2));
        assert_eq!(SymTensor::<3>::WORDS, 6);
        assert_eq!(SymTensor::<2>::WORDS, 3);
    }

    #[test]
    fn a_sym_tensor_keeps_a_symmetric_matrix_and_mirrors_its_upper_triangle() {
        let m = Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 5.0, 3.0, 5.0, 6.0);
        let s = SymTensor::of(&m);
        assert_eq!(s.matrix(), m);
        assert_eq!(SymTensor::<3>::from_words(s.words()), s);
        // The lower triangle is not read: the result is the upper one mirrored.
        let mut lower = m;
        lower[(2, 0)] = 9.0;
        assert_eq!(SymTensor::of(&lower).matrix(), m);
        let m2 = Matrix2::new(1.5, -2.0, -2.0, 0.25);
        let s2 = SymTensor::of(&m2);
        assert_eq!(s2.words(), &[1.5, -2.0, 0.25]);
        assert_eq!(s2.0[3..], [0.0; 3]);
        assert_eq!(s2.matrix(), m2);
        assert!(s2.is_finite());
        assert!(!SymTensor::<2>([0.0, Real::NAN, 0.0, 0.0, 0.0, 0.0]).is_finite());
    }

    #[test]
    fn sym_left_tensor_is_u_diag_t_u_transpose_with_the_same_bits_on_lanes() {
        let c = (0.4 as Real).cos();
        let s = (0.4 as Real).sin();
        let u = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let t = [3.0, -1.0, 0.5];
        let w = sym_left_tensor::<Real, 3>(&u, &t);
        let um = Matrix3::from_fn(|a, b| u[a][b]);
        let want = um * Matrix3::from_diagonal(&t.into()) * um.transpose();
        let got = Matrix3::from_fn(|a, b| sym_matrix::<Real, 3>(&w)[a][b]);
        assert!((got - want).norm() < 1e-6, "{got} vs {want}");
        // On lanes: lane 0 the case above, lane 1 a different one; each with a real's bits.
        let other = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
        let lanes: [[SimdReal; 3]; 3] = crate::array_fn(|a| {
            crate::array_fn(|b| {
                let mut v = [0.0; crate::SIMD_WIDTH];
                v[0] = u[a][b];
                v[1] = other[a][b];
                SimdReal::new(v)
            })
        });
        let tl: [SimdReal; 3] = crate::array_fn(|i| SimdReal::splat(t[i]));
        let wl = sym_left_tensor::<SimdReal, 3>(&lanes, &tl);
        let w1 = sym_left_tensor::<Real, 3>(&other, &t);
        for k in 0..SYM_WORDS {
            assert_eq!(wl[k].to_array()[0].to_bits(), w[k].to_bits());
            assert_eq!(wl[k].to_array()[1].to_bits(), w1[k].to_bits());
        }
    }
}
