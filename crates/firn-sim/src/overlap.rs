//! Overlapping a distributed step's halo exchanges with the work that needs nothing from other
//! ranks.
//!
//! A step exchanges twice: ghost-block P2G contributions go to their owners, and the owners'
//! velocities come back to the ghosts. Neither message is needed everywhere:
//!
//! - an owned grid block none of whose sources (the particle blocks `G - {0,1}^D`, see the halo
//!   geometry in `docs/architecture.md`) is owned elsewhere receives nothing, so its sums are
//!   final after the local fold and its grid update can run while the contributions travel
//!   ([`final_after_local_fold`]);
//! - a particle block whose `2^D` target blocks are all owned reads no ghost velocity, so its
//!   G2P can run while the velocities travel ([`reads_only_owned`]).
//!
//! Blocks are independent in the grid update, particles in G2P, and G2P's outcomes merge by
//! maximum and by lowest index, so splitting either pass in two changes no bit.
//! [`overlapped`] runs the work on the step's pool while the halo's transfer waits on the
//! calling thread, which is the only thread that communicates (MPI is initialised
//! `Funneled`).

use crate::halo::Halo;
use firn_grid::{BlockKey, Ownership, SparseGrid, offset};
use rayon::ThreadPool;

/// Per grid slot: whether the block is owned and every block that writes into it is owned too,
/// so that no other rank contributes to it.
pub(crate) fn final_after_local_fold<const D: usize>(
    grid: &SparseGrid<D>,
    own: Ownership,
) -> Vec<bool> {
    grid.coords()
        .iter()
        .zip(grid.owned())
        .map(|(c, &owned)| {
            let lowest = c.map(|x| x - 1);
            owned && (0..1usize << D).all(|o| own.owns(BlockKey::from_coord(offset(lowest, o))))
        })
        .collect()
}

/// Per particle block of tile set `set` (`blocks` of them): whether all the grid blocks it
/// reads are owned.
pub(crate) fn reads_only_owned<const D: usize>(
    grid: &SparseGrid<D>,
    set: usize,
    blocks: usize,
) -> Vec<bool> {
    let owned = grid.owned();
    (0..blocks)
        .map(|b| grid.targets(set, b).iter().all(|&s| owned[s as usize]))
        .collect()
}

/// Run `work` on `pool` while `halo.transfer()` runs on this thread; when the halo does not
/// overlap, the transfer first and then the work. Returns what `work` returns.
pub(crate) fn overlapped<const D: usize, R: Send>(
    pool: &ThreadPool,
    halo: &mut dyn Halo<D>,
    work: impl FnOnce() -> R + Send,
) -> R {
    if !halo.overlaps() {
        halo.transfer();
        return pool.install(work);
    }
    let mut out = None;
    pool.in_place_scope(|s| {
        s.spawn(|_| out = Some(work()));
        halo.transfer();
    });
    out.expect("the scope ran the spawned work")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::halo::{Candidate, Serial};
    use crate::{AnyBody, Halo};
    use std::sync::{Mutex, mpsc};
    use std::time::Duration;

    /// A halo whose transfer runs `on_transfer`; every other hook does nothing.
    struct Probe<'a> {
        overlaps: bool,
        on_transfer: Box<dyn FnMut() + 'a>,
    }

    impl Halo<2> for Probe<'_> {
        fn ownership(&self) -> Ownership {
            Ownership::All
        }
        fn post_p2g(&mut self, _: &SparseGrid<2>, _: &[firn_grid::Tiles<'_>], _: usize) {}
        fn transfer(&mut self) {
            (self.on_transfer)();
        }
        fn fold_p2g(&mut self, _: &mut SparseGrid<2>, _: &[firn_grid::Tiles<'_>], _: usize) {}
        fn needs_tiles(&self) -> bool {
            false
        }
        fn overlaps(&self) -> bool {
            self.overlaps
        }
        fn post_velocities(&mut self, _: &SparseGrid<2>) {}
        fn fold_velocities(&mut self, _: &mut SparseGrid<2>) {}
        fn max_all(&mut self, _: &mut [f64]) {}
        fn first_of(&mut self, c: Option<Candidate>, _: &[usize]) -> Option<Candidate> {
            c
        }
        fn migrate(&mut self, _: &mut [AnyBody<2>]) {}
    }

    fn pool() -> ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
    }

    #[test]
    fn the_work_runs_while_the_transfer_waits() {
        // The transfer waits for a message that only the work sends: run one after the other,
        // it would wait in vain (here: time out and say so).
        let (tx, rx) = mpsc::channel();
        let heard = Mutex::new(false);
        let mut halo = Probe {
            overlaps: true,
            on_transfer: Box::new(|| {
                *heard.lock().unwrap() = rx.recv_timeout(Duration::from_secs(20)).is_ok();
            }),
        };
        let got = overlapped(&pool(), &mut halo, move || {
            tx.send(()).unwrap();
            7
        });
        drop(halo);
        assert_eq!(got, 7);
        assert!(
            *heard.lock().unwrap(),
            "the transfer waited for the work in vain"
        );
    }

    #[test]
    fn without_overlap_the_transfer_comes_first() {
        let log = Mutex::new(Vec::new());
        let mut halo = Probe {
            overlaps: false,
            on_transfer: Box::new(|| log.lock().unwrap().push("transfer")),
        };
        overlapped(&pool(), &mut halo, || log.lock().unwrap().push("work"));
        drop(halo);
        assert_eq!(*log.lock().unwrap(), ["transfer", "work"]);
        // The serial halo neither overlaps nor waits.
        assert_eq!(overlapped::<2, _>(&pool(), &mut Serial, || 3), 3);
    }

    #[test]
    fn blocks_next_to_another_ranks_range_are_not_final_and_their_particles_not_interior() {
        // Particle blocks (0..4, 0) in 2D, grid blocks (0..5, 0..2). In Morton order
        // (0,0) < (1,0) < (0,1) < (1,1) < (2,0), so the range [key(0,0), key(2,0)) owns the
        // four blocks with x, y in {0, 1}; blocks at x = -1 or y = -1 belong to nobody here.
        let mut grid = SparseGrid::<2>::new(3);
        let pblocks: Vec<[i32; 2]> = (0..4).map(|x| [x, 0]).collect();
        let own = Ownership::MortonRange {
            lo: BlockKey::from_coord([0, 0]),
            hi: BlockKey::from_coord([2, 0]),
        };
        grid.set_ownership(own);
        grid.rebuild(&[&pblocks]);
        let fin = final_after_local_fold(&grid, own);
        for (s, c) in grid.coords().iter().enumerate() {
            let owned = grid.owned()[s];
            // Only (1, 1) has all its sources c - {0,1}^2 owned; (0, y) has sources at x = -1,
            // (1, 0) at y = -1.
            let expect = owned && *c == [1, 1];
            assert_eq!(fin[s], expect, "block {c:?}");
        }
        let interior = reads_only_owned(&grid, 0, pblocks.len());
        // Particle block (0, 0) reads (0..=1, 0..=1), all owned; (1, 0) reads x = 2, not owned.
        assert_eq!(interior, [true, false, false, false]);
    }
}
