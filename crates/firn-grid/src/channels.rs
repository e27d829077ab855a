//! The grid's channel layout: which float channel of a node holds what, named once.
//!
//! | channel | P2G writes | after the grid update |
//! |---|---|---|
//! | [`Channels::MASS`] | mass | mass |
//! | `velocity(a)`, `a < D` | momentum | velocity |
//! | `flip(a)`, `a < D` (FLIP only) | stress force | velocity before forces and gravity |
//!
//! A particle-block tile has the same channels, `8^D` nodes each; G2P reads the channels from
//! [`Channels::VELOCITY`] on ([`Channels::gathered`] of them).

/// The order of a tile's floats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TileOrder {
    /// Channel after channel, `8^D` nodes each: node `t` of channel `c` at `c 8^D + t` (what
    /// P2G writes and the grid folds).
    ChannelMajor,
    /// Node after node, `stride` floats each: channel `c` of node `t` at `stride t + c` (the
    /// vector gather of G2P reads its velocities so, two nodes per 8-lane vector).
    NodeMajor {
        /// Floats per node, at least the channels copied.
        stride: usize,
    },
}

/// The channel layout of a grid of dimension `dim`, with or without FLIP's extra channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channels {
    dim: usize,
    flip: bool,
}

impl Channels {
    /// Mass.
    pub const MASS: usize = 0;
    /// The first momentum (then velocity) channel.
    pub const VELOCITY: usize = 1;

    /// The layout for dimension `dim`; `flip` adds the FLIP channels.
    pub const fn new(dim: usize, flip: bool) -> Self {
        Channels { dim, flip }
    }

    /// Momentum, then velocity, component `a`.
    #[inline(always)]
    pub const fn velocity(self, a: usize) -> usize {
        Self::VELOCITY + a
    }

    /// FLIP's channel of component `a`: the stress force from P2G, then the velocity before
    /// forces and gravity.
    #[inline(always)]
    pub const fn flip(self, a: usize) -> usize {
        Self::VELOCITY + self.dim + a
    }

    /// Whether the FLIP channels are there.
    pub const fn has_flip(self) -> bool {
        self.flip
    }

    /// Channels per node (all of which P2G writes and the ghost exchange sends).
    pub const fn count(self) -> usize {
        1 + self.dim + if self.flip { self.dim } else { 0 }
    }

    /// Channels G2P reads, from [`Channels::VELOCITY`] on (and the velocities a distributed
    /// run copies back to the ghosts).
    pub const fn gathered(self) -> usize {
        self.count() - Self::VELOCITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts() {
        let c = Channels::new(3, false);
        assert_eq!((c.count(), c.gathered(), c.velocity(2)), (4, 3, 3));
        let f = Channels::new(2, true);
        assert_eq!(
            (f.count(), f.gathered(), f.flip(0), f.flip(1)),
            (5, 4, 3, 4)
        );
    }
}
