//! The hooks a distributed driver adds to a step (see [`crate::Simulation::step_with`]).
//!
//! One step is the same sequence of passes in a one-process and a distributed run; a
//! [`Halo`] adds the communication between them. [`Serial`] is the one-process halo: it owns
//! every block and every hook does nothing, so `step` is `step_with(dt, &mut Serial)`.

use crate::body::AnyBody;
use crate::transfer::Fault;
use firn_grid::{Ownership, SparseGrid, Tiles};
use firn_material::Failure;

/// A particle singled out for an error report: the first faulty particle, or the fastest one.
/// Ranks compare candidates by `priority` (highest first), then by body and global index.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Body index.
    pub set: usize,
    /// Index in the body's binned order (local to a rank until [`Halo::first_of`] makes it
    /// global).
    pub index: usize,
    /// Higher wins (the squared speed for the fastest particle; 0 for faults).
    pub priority: f32,
    /// What went wrong, for a fault.
    pub fault: Option<Fault>,
    /// The particle's position (m).
    pub position: Vec<f32>,
}

impl Candidate {
    /// Whether `self` comes before `other` in report order.
    pub fn before(&self, other: &Candidate) -> bool {
        if self.priority != other.priority {
            return self.priority > other.priority;
        }
        (self.set, self.index) < (other.set, other.index)
    }

    /// Little-endian bytes (for transports): set, index, priority, the fault's tag and two
    /// values, the position.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(32 + 4 * self.position.len());
        b.extend_from_slice(&(self.set as u64).to_le_bytes());
        b.extend_from_slice(&(self.index as u64).to_le_bytes());
        b.extend_from_slice(&self.priority.to_le_bytes());
        let (tag, value, second) = match self.fault {
            None => (0u32, 0.0f32, 0.0f32),
            Some(Fault::Material(Failure::NonFinite)) => (1, 0.0, 0.0),
            Some(Fault::Material(Failure::Inverted { j })) => (2, j, 0.0),
            Some(Fault::NonFiniteVelocity) => (3, 0.0, 0.0),
            Some(Fault::Runaway(s)) => (4, s, 0.0),
            Some(Fault::LeftDomain) => (5, 0.0, 0.0),
            Some(Fault::Material(Failure::Collapsed { j, floor })) => (6, j, floor),
        };
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&value.to_le_bytes());
        b.extend_from_slice(&second.to_le_bytes());
        for x in &self.position {
            b.extend_from_slice(&x.to_le_bytes());
        }
        b
    }

    /// Read what [`Candidate::to_bytes`] wrote; `None` if the bytes are malformed.
    pub fn from_bytes(b: &[u8]) -> Option<Candidate> {
        let u64_at = |o: usize| Some(u64::from_le_bytes(b.get(o..o + 8)?.try_into().ok()?));
        let u32_at = |o: usize| Some(u32::from_le_bytes(b.get(o..o + 4)?.try_into().ok()?));
        let f32_at = |o: usize| Some(f32::from_bits(u32_at(o)?));
        let (value, second) = (f32_at(24)?, f32_at(28)?);
        let fault = match u32_at(20)? {
            0 => None,
            1 => Some(Fault::Material(Failure::NonFinite)),
            2 => Some(Fault::Material(Failure::Inverted { j: value })),
            3 => Some(Fault::NonFiniteVelocity),
            4 => Some(Fault::Runaway(value)),
            5 => Some(Fault::LeftDomain),
            6 => Some(Fault::Material(Failure::Collapsed {
                j: value,
                floor: second,
            })),
            _ => return None,
        };
        let rest = b.get(32..)?;
        if rest.len() % 4 != 0 {
            return None;
        }
        Some(Candidate {
            set: usize::try_from(u64_at(0)?).ok()?,
            index: usize::try_from(u64_at(8)?).ok()?,
            priority: f32_at(16)?,
            fault,
            position: rest
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        })
    }
}

/// Communication added to a step by a distributed driver. Every rank calls every hook in the
/// same order; hooks that communicate are collective.
///
/// Each exchange has three parts, so that the stepper can overlap the wait with work that
/// needs nothing from other ranks: `post_*` reads what to send from the grid, [`Halo::transfer`]
/// moves the messages (the only hook that waits for other ranks; it touches neither grid nor
/// particles), and `fold_*` writes what arrived into the grid. While the P2G messages travel
/// the stepper updates the owned blocks no other rank writes into; while the velocities
/// travel it runs G2P on the particle blocks that read no ghost block.
pub trait Halo<const D: usize> {
    /// The blocks this rank owns: its grid updates them, its particles live in them, and
    /// emitted particles elsewhere are left to their owners.
    fn ownership(&self) -> Ownership;

    /// After the local P2G and gather: prepare the ghost-block contributions for their owners.
    /// `tiles` are the bodies' tiles, `tile_channels` floats per node.
    fn post_p2g(&mut self, grid: &SparseGrid<D>, tiles: &[Tiles<'_>], tile_channels: usize);

    /// Send what the last `post_*` prepared and receive what the other ranks sent for it.
    /// Runs on the thread that steps, alongside the step's pool.
    fn transfer(&mut self);

    /// After [`Halo::transfer`] of the P2G messages: fold what arrived into the owned blocks
    /// (adding blocks only others write into), in the one-process order. Only owned blocks
    /// with a source block another rank owns change.
    fn fold_p2g(&mut self, grid: &mut SparseGrid<D>, tiles: &[Tiles<'_>], tile_channels: usize);

    /// Whether the P2G hooks read the tiles: then P2G keeps, besides one wave at a time, the
    /// tiles of the particle blocks next to blocks that other ranks own until the hooks have
    /// run (the only ones they may read, `kept.rs`); otherwise they are given none.
    fn needs_tiles(&self) -> bool;

    /// Whether the stepper runs its independent work while [`Halo::transfer`] waits (`false`:
    /// the transfer first, then the work; the bits are the same either way).
    fn overlaps(&self) -> bool;

    /// After the grid update: prepare the owners' velocity channels for the ghost blocks.
    fn post_velocities(&mut self, grid: &SparseGrid<D>);

    /// After [`Halo::transfer`] of the velocities: copy them into the ghost blocks.
    fn fold_velocities(&mut self, grid: &mut SparseGrid<D>);

    /// Element-wise maximum over all ranks, in place.
    fn max_all(&mut self, v: &mut [f64]);

    /// The first of all ranks' candidates in report order, with its index made global (the
    /// particles of lower ranks come first in a body's binned order); `counts` are this rank's
    /// particle counts per body. Called on every rank when any rank has a candidate.
    fn first_of(&mut self, local: Option<Candidate>, counts: &[usize]) -> Option<Candidate>;

    /// After G2P and re-binning: move particles whose block another rank owns there, so each
    /// rank holds exactly its slice of the one-process binned order (and re-partition, when
    /// the halo decides to).
    fn migrate(&mut self, bodies: &mut [AnyBody<D>]);
}

/// The one-process halo: owns everything, communicates nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl<const D: usize> Halo<D> for Serial {
    fn ownership(&self) -> Ownership {
        Ownership::All
    }
    fn post_p2g(&mut self, _: &SparseGrid<D>, _: &[Tiles<'_>], _: usize) {}
    fn transfer(&mut self) {}
    fn fold_p2g(&mut self, _: &mut SparseGrid<D>, _: &[Tiles<'_>], _: usize) {}
    fn needs_tiles(&self) -> bool {
        false
    }
    fn overlaps(&self) -> bool {
        false
    }
    fn post_velocities(&mut self, _: &SparseGrid<D>) {}
    fn fold_velocities(&mut self, _: &mut SparseGrid<D>) {}
    fn max_all(&mut self, _: &mut [f64]) {}
    fn first_of(&mut self, local: Option<Candidate>, _: &[usize]) -> Option<Candidate> {
        local
    }
    fn migrate(&mut self, _: &mut [AnyBody<D>]) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn candidates_round_trip_and_order() {
        let a = Candidate {
            set: 1,
            index: 7,
            priority: 0.0,
            fault: Some(Fault::Material(Failure::Inverted { j: -0.5 })),
            position: vec![0.25, -1.0, 3.0],
        };
        assert_eq!(Candidate::from_bytes(&a.to_bytes()), Some(a.clone()));
        let b = Candidate {
            set: 0,
            index: 9,
            ..a.clone()
        };
        assert!(b.before(&a) && !a.before(&b));
        let fast = Candidate {
            priority: 2.0,
            ..a.clone()
        };
        assert!(fast.before(&b));
        assert!(Candidate::from_bytes(&a.to_bytes()[..10]).is_none());
    }

    #[test]
    fn every_fault_round_trips_with_its_values() {
        let faults = [
            None,
            Some(Fault::Material(Failure::NonFinite)),
            Some(Fault::Material(Failure::Inverted { j: -0.5 })),
            Some(Fault::NonFiniteVelocity),
            Some(Fault::Runaway(123.0)),
            Some(Fault::LeftDomain),
            Some(Fault::Material(Failure::Collapsed {
                j: 3.5e-3,
                floor: 1e-2,
            })),
        ];
        for fault in faults {
            let c = Candidate {
                set: 2,
                index: 40,
                priority: 0.0,
                fault,
                position: vec![0.5, 0.25],
            };
            assert_eq!(Candidate::from_bytes(&c.to_bytes()), Some(c), "{fault:?}");
        }
        // An unknown tag is malformed.
        let mut bytes = Candidate {
            set: 0,
            index: 0,
            priority: 0.0,
            fault: None,
            position: vec![],
        }
        .to_bytes();
        bytes[20] = 7;
        assert!(Candidate::from_bytes(&bytes).is_none());
    }
}
