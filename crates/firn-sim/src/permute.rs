//! Storing a body's particles in binned order: `a[k] = a[order[k]]` for each of its arrays,
//! a few words at a time.
//!
//! Walking the permutation's cycles needs no second array, but it moves one entry after
//! another, each a cache miss that waits for the one before (fluid-8m, 2026-12-25: 8.4 of
//! the 11.8 CPU seconds before its first step). Here each pass gathers [`PASS_WORDS`] words
//! of every entry through the order into a scratch, on every thread with no load waiting
//! for another, then writes them back over the entries in order. An entry of `w` words takes
//! `ceil(w / PASS_WORDS)` passes; an array whose entries are all alike (a sampled body's `C`
//! and states before its first step) and ids that count up need none. The scratch holds [`PASS_WORDS`] words per particle (12
//! bytes), no more than the block coordinates and the old order that the first binning frees
//! just before ([`crate::BodyDyn::full_bin`]: 16 bytes in 3D, 12 in 2D), so the peak of a
//! body's start does not grow.

use firn_material::Snapshot;
use firn_math::Real;
use nalgebra::SMatrix;
use rayon::prelude::*;

/// Words each pass moves per entry.
pub(crate) const PASS_WORDS: usize = 3;

type Words = [Real; PASS_WORDS];

/// Permutes arrays of one length by one order, reusing its scratch.
pub(crate) struct Permuter<'o> {
    order: &'o [u32],
    scratch: Vec<Words>,
}

impl<'o> Permuter<'o> {
    /// A permuter by `order`, which must be a permutation of `0..order.len()`.
    pub(crate) fn new(order: &'o [u32]) -> Self {
        Permuter {
            order,
            scratch: vec![[0.0; PASS_WORDS]; order.len()],
        }
    }

    /// `a[k] = a[order[k]]` for vectors or matrices of reals.
    pub(crate) fn reals<const R: usize, const C: usize>(&mut self, a: &mut [SMatrix<Real, R, C>]) {
        self.apply(
            a,
            R * C,
            |m, pass, _| words_of(m.as_slice(), pass),
            |m, pass, w, _| set_words(m.as_mut_slice(), pass, w),
        );
    }

    /// `a[k] = a[order[k]]` for particle ids.
    pub(crate) fn ids(&mut self, a: &mut [u32]) {
        // Ids counting up from the first (a body before its first re-sort) need no gather.
        let base = a.first().copied().unwrap_or(0);
        let counting = |(k, &id): (usize, &u32)| id == base.wrapping_add(k as u32);
        if a.par_iter().enumerate().all(counting) {
            a.par_iter_mut()
                .zip(self.order.par_iter())
                .for_each(|(id, &i)| *id = base.wrapping_add(i));
            return;
        }
        self.apply(
            a,
            1,
            |&id, _, _| [f32::from_bits(id), 0.0, 0.0],
            |id, _, w, _| *id = w[0].to_bits(),
        );
    }

    /// `a[k] = a[order[k]]` for states of `M`, through their words ([`Snapshot::pack`], which
    /// [`Snapshot::unpack`] reads back bit for bit).
    pub(crate) fn states<M: Snapshot<D>, const D: usize>(&mut self, a: &mut [M::State]) {
        self.apply(
            a,
            M::WORDS,
            |s, pass, buf| {
                buf.clear();
                M::pack(s, buf);
                words_of(buf, pass)
            },
            |s, pass, w, buf| {
                buf.clear();
                M::pack(s, buf);
                set_words(buf, pass, w);
                *s = M::unpack(buf);
            },
        );
    }

    /// The passes over `a`, whose entries are `words` words long: `get(entry, pass, buffer)`
    /// reads words `pass * PASS_WORDS..` of an entry, `set(entry, pass, words, buffer)`
    /// writes them (the buffer is each task's own, for entries read through their words).
    fn apply<T: Send + Sync>(
        &mut self,
        a: &mut [T],
        words: usize,
        get: impl Fn(&T, usize, &mut Vec<Real>) -> Words + Sync,
        set: impl Fn(&mut T, usize, Words, &mut Vec<Real>) + Sync,
    ) {
        assert_eq!(a.len(), self.order.len(), "one order entry per array entry");
        let passes = words.div_ceil(PASS_WORDS);
        if uniform(a, passes, &get) {
            return;
        }
        for pass in 0..passes {
            let src = &*a;
            self.scratch
                .par_iter_mut()
                .zip(self.order.par_iter())
                .for_each_init(Vec::new, |buf, (w, &i)| {
                    *w = get(&src[i as usize], pass, buf)
                });
            a.par_iter_mut()
                .zip(self.scratch.par_iter())
                .for_each_init(Vec::new, |buf, (t, w)| set(t, pass, *w, buf));
        }
    }
}

/// Whether every entry of `a` has the words of the first, bit for bit: such an array is its
/// own permutation (a body's `C` and states before its first step, a uniform velocity), and
/// one streaming read, which stops at the first entry that differs, replaces the passes.
fn uniform<T: Sync>(
    a: &[T],
    passes: usize,
    get: &(impl Fn(&T, usize, &mut Vec<Real>) -> Words + Sync),
) -> bool {
    let Some(first) = a.first() else {
        return true;
    };
    let bits = |w: Words| w.map(f32::to_bits);
    let mut buf = Vec::new();
    let firsts: Vec<_> = (0..passes).map(|p| bits(get(first, p, &mut buf))).collect();
    a.par_iter()
        .try_for_each_init(Vec::new, |buf, t| {
            let same = (0..passes).all(|p| bits(get(t, p, buf)) == firsts[p]);
            same.then_some(()).ok_or(())
        })
        .is_ok()
}

/// Words `pass * PASS_WORDS..` of `w` (zeros past its end).
#[inline(always)]
fn words_of(w: &[Real], pass: usize) -> Words {
    // Word by word: a slice copy of a length known only at run time calls `memmove`.
    let from = pass * PASS_WORDS;
    std::array::from_fn(|i| w.get(from + i).copied().unwrap_or(0.0))
}

/// Overwrite words `pass * PASS_WORDS..` of `w` with `words` (those that fit).
#[inline(always)]
fn set_words(w: &mut [Real], pass: usize, words: Words) {
    let from = pass * PASS_WORDS;
    for (d, &x) in w.iter_mut().skip(from).zip(&words) {
        *d = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_material::{FixedCorotated, Snow};
    use firn_math::{Matrix, Vector};

    /// A permutation of `0..n` with long cycles, from a seeded shuffle.
    fn shuffled(n: usize, seed: u64) -> Vec<u32> {
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut h = seed;
        for i in (1..n).rev() {
            h = h.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            order.swap(i, (h >> 33) as usize % (i + 1));
        }
        order
    }

    fn gathered<T: Clone>(a: &[T], order: &[u32]) -> Vec<T> {
        order.iter().map(|&i| a[i as usize].clone()).collect()
    }

    #[test]
    fn every_array_is_the_gather_through_the_order_bit_for_bit() {
        let n = 1000;
        let order = shuffled(n, 7);
        let real = |i: usize, j: usize| ((i * 31 + j * 7) as Real * 0.37).sin();
        let x: Vec<Vector<3>> = (0..n)
            .map(|i| Vector::<3>::from_fn(|j, _| real(i, j)))
            .collect();
        let c: Vec<Matrix<3>> = (0..n)
            .map(|i| Matrix::<3>::from_fn(|a, b| real(i, 3 * a + b)))
            .collect();
        let ids: Vec<u32> = (0..n as u32)
            .map(|i| i.wrapping_mul(2_654_435_761))
            .collect();
        let snow = Snow::new(1e5, 0.2, 400.0, 0.025, 0.0075, 10.0).expect("valid constants");
        let mut s = vec![<Snow as firn_material::Constitutive<3>>::rest_state(&snow); n];
        for (i, s) in s.iter_mut().enumerate() {
            s.fe = c[i];
            s.jp = real(i, 11);
            s.frame = [
                real(i, 1),
                real(i, 2),
                f32::from_bits(0x7fc0_0000 | i as u32),
                1.0,
            ];
            s.tau.0 = std::array::from_fn(|k| real(i, 12 + k));
        }
        let mut p = Permuter::new(&order);
        let (mut x2, mut c2, mut ids2, mut s2) = (x.clone(), c.clone(), ids.clone(), s.clone());
        p.reals(&mut x2);
        p.reals(&mut c2);
        p.ids(&mut ids2);
        p.states::<Snow, 3>(&mut s2);
        assert_eq!(x2, gathered(&x, &order));
        assert_eq!(c2, gathered(&c, &order));
        assert_eq!(ids2, gathered(&ids, &order));
        let bits = |s: &[firn_material::SnowState<3>]| -> Vec<u32> {
            s.iter()
                .flat_map(|s| {
                    let mut w = Vec::new();
                    <Snow as Snapshot<3>>::pack(s, &mut w);
                    w.into_iter().map(f32::to_bits).collect::<Vec<_>>()
                })
                .collect()
        };
        assert_eq!(bits(&s2), bits(&gathered(&s, &order)), "NaN payloads too");
        let fc = FixedCorotated::new(1e4, 0.3, 1000.0).expect("valid constants");
        let mut f = vec![<FixedCorotated as firn_material::Constitutive<3>>::rest_state(&fc); n];
        for (i, f) in f.iter_mut().enumerate() {
            f.f = c[i];
            f.q = [real(i, 4), real(i, 5), real(i, 6), real(i, 7)];
        }
        let mut f2 = f.clone();
        p.states::<FixedCorotated, 3>(&mut f2);
        assert!(
            f2.iter()
                .zip(gathered(&f, &order))
                .all(|(a, b)| a.f == b.f && a.q == b.q)
        );
    }

    #[test]
    fn uniform_arrays_and_counting_ids_take_the_short_way_and_the_same_result() {
        let n = 777;
        let order = shuffled(n, 3);
        let mut p = Permuter::new(&order);
        let zero = vec![Matrix::<3>::zeros(); n];
        let mut c = zero.clone();
        p.reals(&mut c);
        assert_eq!(c, zero);
        // One entry off: the passes run, and the odd entry lands where the order puts it.
        let mut odd = zero.clone();
        odd[n - 1][4] = -0.0;
        let mut c = odd.clone();
        p.reals(&mut c);
        let want = gathered(&odd, &order);
        let bits = |c: &[Matrix<3>]| -> Vec<u32> {
            c.iter()
                .flat_map(|m| m.iter().map(|x| x.to_bits()))
                .collect()
        };
        assert_eq!(bits(&c), bits(&want), "-0.0 is not 0.0");
        for base in [0u32, 1000, u32::MAX - 5] {
            let ids: Vec<u32> = (0..n as u32).map(|k| base.wrapping_add(k)).collect();
            let mut moved = ids.clone();
            p.ids(&mut moved);
            assert_eq!(moved, gathered(&ids, &order), "ids from {base}");
        }
        let mut ids: Vec<u32> = (0..n as u32).collect();
        ids.swap(0, 1);
        let mut moved = ids.clone();
        p.ids(&mut moved);
        assert_eq!(moved, gathered(&ids, &order));
    }
}
