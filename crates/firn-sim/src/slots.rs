//! Particle arrays updated in place, in binned order, from parallel block tasks: the one module
//! of the workspace with `unsafe` (see docs/architecture.md, "Unsafe code").
//!
//! G2P visits particles in binned order, block by block in parallel, while the arrays stay in
//! their stored order: binned particle `k` lives in array slot `order[k]`. Each particle is
//! read and written in its own slot, so G2P needs no second copy of the arrays it updates (the
//! double buffers cost 20 B per fluid particle and 68 B per fixed-corotated one). The slots of
//! one block are scattered over the arrays, so safe Rust cannot hand each task `&mut` to just
//! its slots; [`Slots`] does, once it has checked that `order` is a permutation of the slots.

#![allow(unsafe_code)]

use firn_math::{Matrix, Vector};
use rayon::prelude::*;
use std::marker::PhantomData;

/// `order` is not a permutation of `0..len` (an internal error: it is never built from input).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct NotAPermutation;

/// One particle's updatable state, borrowed from its slot.
pub(crate) struct Slot<'s, const D: usize, S> {
    pub x: &'s mut Vector<D>,
    pub v: &'s mut Vector<D>,
    pub c: &'s mut Matrix<D>,
    pub s: &'s mut S,
}

/// Exclusive access to the slots `idx[0..]` of four parallel particle arrays, for a range of
/// binned particles. Built once over the whole order by [`Slots::new`] and split into
/// disjoint ranges of it with [`Slots::split_at`].
pub(crate) struct Slots<'a, const D: usize, S> {
    idx: &'a [u32],
    x: *mut Vector<D>,
    v: *mut Vector<D>,
    c: *mut Matrix<D>,
    s: *mut S,
    _arrays: PhantomData<&'a mut [S]>,
}

// SAFETY: a `Slots` is a set of `&mut` to distinct elements (see `new` and `get`); sending it
// to another thread is sending those `&mut`, which is sound when the elements are `Send`.
unsafe impl<const D: usize, S: Send> Send for Slots<'_, D, S> {}

impl<'a, const D: usize, S> Slots<'a, D, S> {
    /// Access to every slot of the arrays, in the order `order` (binned particle `k` is slot
    /// `order[k]`). Fails unless the four arrays have one entry per entry of `order` and
    /// `order` names each slot exactly once.
    pub fn new(
        order: &'a [u32],
        x: &'a mut [Vector<D>],
        v: &'a mut [Vector<D>],
        c: &'a mut [Matrix<D>],
        s: &'a mut [S],
    ) -> Result<Self, NotAPermutation> {
        let n = order.len();
        if x.len() != n || v.len() != n || c.len() != n || s.len() != n || !is_permutation(order) {
            return Err(NotAPermutation);
        }
        Ok(Slots {
            idx: order,
            x: x.as_mut_ptr(),
            v: v.as_mut_ptr(),
            c: c.as_mut_ptr(),
            s: s.as_mut_ptr(),
            _arrays: PhantomData,
        })
    }

    /// Number of binned particles in this range.
    pub fn len(&self) -> usize {
        self.idx.len()
    }

    /// The range split at binned particle `mid`: two disjoint sets of slots.
    pub fn split_at(self, mid: usize) -> (Self, Self) {
        let (a, b) = self.idx.split_at(mid);
        let part = |idx| Slots { idx, ..self };
        (part(a), part(b))
    }

    /// The state of binned particle `k` of this range, in its slot.
    pub fn get(&mut self, k: usize) -> Slot<'_, D, S> {
        let i = self.idx[k] as usize;
        // SAFETY: `new` checked that `order` is a permutation of `0..n` and that each array
        // has `n` elements, so `i < n` is in bounds of all four, and no other binned position
        // names slot `i`. Every `Slots` derived from one `new` holds a disjoint sub-slice of
        // `order` (`split_at` consumes its input), so no other `Slots` reaches slot `i`; this
        // one hands it out only while `self` is mutably borrowed. The arrays stay mutably
        // borrowed for `'a` by `_arrays`, so nothing else touches them meanwhile.
        unsafe {
            Slot {
                x: &mut *self.x.add(i),
                v: &mut *self.v.add(i),
                c: &mut *self.c.add(i),
                s: &mut *self.s.add(i),
            }
        }
    }
}

/// The most shares [`is_permutation`] splits an order into (each holds a bitset of the slots).
const MAX_SHARES: usize = 8;

/// Whether `order` holds each of `0..order.len()` exactly once: one bit per slot, set once.
/// Each of the pool's threads marks the slots of its share of `order` in a bitset of its own
/// (a slot named twice in one share fails there); the bitsets are then merged, and a slot
/// marked in two of them fails the merge. At most [`MAX_SHARES`] shares, so the bitsets hold
/// at most one byte per slot. The check ran serially before, and was the longest serial part
/// of a step (1.4% of a 2-thread fluid-1m step's samples).
fn is_permutation(order: &[u32]) -> bool {
    let n = order.len();
    let shares = rayon::current_num_threads().clamp(1, MAX_SHARES);
    let share = n.div_ceil(shares).max(1 << 16);
    let marked = |part: &[u32]| -> Option<Vec<u64>> {
        let mut seen = vec![0u64; n.div_ceil(64)];
        for &i in part {
            let i = i as usize;
            if i >= n {
                return None;
            }
            let (w, bit) = (i / 64, 1u64 << (i % 64));
            if seen[w] & bit != 0 {
                return None;
            }
            seen[w] |= bit;
        }
        Some(seen)
    };
    let merged = order.par_chunks(share).map(marked).reduce(
        || Some(Vec::new()),
        |a, b| {
            let (mut a, b) = (a?, b?);
            if a.len() < b.len() {
                return merge(b, &a);
            }
            merge(std::mem::take(&mut a), &b)
        },
    );
    merged.is_some()
}

/// `a | b`, or `None` where a bit is set in both (`b` no longer than `a`).
fn merge(mut a: Vec<u64>, b: &[u64]) -> Option<Vec<u64>> {
    for (x, y) in a.iter_mut().zip(b) {
        if *x & *y != 0 {
            return None;
        }
        *x |= *y;
    }
    Some(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arrays(n: usize) -> (Vec<Vector<3>>, Vec<Vector<3>>, Vec<Matrix<3>>, Vec<f32>) {
        (
            vec![Vector::<3>::zeros(); n],
            vec![Vector::<3>::zeros(); n],
            vec![Matrix::<3>::zeros(); n],
            vec![0.0; n],
        )
    }

    #[test]
    fn an_order_that_names_a_slot_twice_is_refused() {
        let (mut x, mut v, mut c, mut s) = arrays(4);
        let twice = [0, 2, 2, 3];
        assert!(Slots::new(&twice, &mut x, &mut v, &mut c, &mut s).is_err());
        let outside = [0, 1, 4, 3];
        assert!(Slots::new(&outside, &mut x, &mut v, &mut c, &mut s).is_err());
        let short = [0, 1, 2];
        assert!(Slots::new(&short, &mut x, &mut v, &mut c, &mut s).is_err());
    }

    /// On 4 threads an order of 300 000 slots is checked in 4 shares: a slot named in two
    /// shares is caught by the merge, one named twice in a share by its own bitset, and a
    /// shuffled permutation passes.
    #[test]
    fn a_slot_named_in_two_shares_of_a_parallel_check_is_refused() {
        let n = 300_000u32;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        // A permutation mixing slots across the whole range: k -> 7919 k mod n (7919 is prime
        // and does not divide n).
        let good: Vec<u32> = (0..n)
            .map(|k| (u64::from(k) * 7919 % u64::from(n)) as u32)
            .collect();
        let mut across = good.clone();
        across[n as usize - 1] = good[0];
        let mut within = good.clone();
        within[1] = good[0];
        let mut outside = good.clone();
        outside[200_000] = n;
        pool.install(|| {
            assert!(is_permutation(&good));
            assert!(!is_permutation(&across));
            assert!(!is_permutation(&within));
            assert!(!is_permutation(&outside));
        });
    }

    #[test]
    fn split_ranges_write_their_own_slots_in_parallel() {
        let n = 1000;
        let order: Vec<u32> = (0..n as u32).map(|k| (k * 7919) % n as u32).collect();
        let (mut x, mut v, mut c, mut s) = arrays(n);
        let slots = Slots::new(&order, &mut x, &mut v, &mut c, &mut s).expect("permutation");
        let (mut a, mut b) = slots.split_at(300);
        let fill = |p: &mut Slots<'_, 3, f32>, base: usize| {
            for k in 0..p.len() {
                let slot = p.get(k);
                *slot.s = (base + k) as f32;
                slot.x[0] = (base + k) as f32;
            }
        };
        rayon::join(|| fill(&mut a, 0), || fill(&mut b, 300));
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(s[i as usize], k as f32);
            assert_eq!(x[i as usize][0], k as f32);
        }
    }
}
