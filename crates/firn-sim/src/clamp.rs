//! Clamped planes ([`ContactKind::Clamped`]): a sticky plane whose nodes behind it, within the
//! widest stencil's reach, take the mirror image of the velocity in front of it,
//! `v(x0 - k dx) = -v(x0 + k dx)`. The grid then holds the odd extension of the velocity
//! about the plane, and a field that runs linearly through zero at the plane is interpolated
//! exactly: the clamped end of an elastic body is second order in dx, where zeroing the nodes
//! behind the plane (plain sticky) leaves a soft layer of about half a cell and first order
//! (`docs/accuracy.md`, the vibrating bar).
//!
//! The mirror of a node is a node only for a plane along a grid axis, on a node or half way
//! between two, and at rest; [`Mirror::of`] refuses any other clamped collider.
//!
//! **Distributed runs.** Any particle whose stencil reads a node behind the plane also reads
//! its mirror node in front (the mirror node is nearer to it along the normal, at the same
//! tangential place), so a rank that gathers for that particle holds both. The pass runs
//! twice: over the owned nodes whose mirror is owned, before the owners' velocities are sent
//! (the G2P of particle blocks that read only owned blocks needs nothing else), and over every
//! held node whose mirror is held, once the ghosts have their owners' velocities. Each node a
//! particle reads then has the value one process gives it, bit for bit.

use crate::collider::{Collider, ColliderShape, ContactKind};
use firn_grid::{BLOCK_SIDE, BlockKey, Channels, SparseGrid, TILE_SIDE, nodes_per_tile};
use firn_math::Real;
use rayon::prelude::*;

/// How far behind a clamped plane nodes take a mirror image, in half cells: two cells, the
/// cubic stencil's reach (the quadratic one reaches one and a half).
const REACH_HALVES: i32 = 4;

/// At most this many clamped planes in a simulation (a box's six faces).
pub(crate) const MAX_CLAMPED: usize = 6;

/// A clamped plane in grid terms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Mirror {
    /// The grid axis the plane's normal lies along.
    axis: usize,
    /// `+1` where the material lies on the plane's `+axis` side, `-1` on its `-axis` side.
    side: i32,
    /// Twice the plane's position in nodes along `axis` (even on a node, odd half way).
    twice: i32,
}

impl Mirror {
    /// The mirror of collider `c` on a grid of spacing `dx` whose node 0 lies at `origin`:
    /// `Ok(None)` for a collider that is not clamped, `Err` with the reason for a clamped one
    /// that cannot have a mirror.
    pub(crate) fn of<const D: usize>(
        c: &Collider<D>,
        origin: &[Real; D],
        dx: Real,
    ) -> Result<Option<Mirror>, String> {
        if c.kind != ContactKind::Clamped {
            return Ok(None);
        }
        let ColliderShape::Plane { point, normal } = &c.shape else {
            return Err("a clamped collider must be a plane".into());
        };
        let mut axes = (0..D).filter(|&a| normal[a] != 0.0);
        let axis = match (axes.next(), axes.next()) {
            (Some(a), None) if normal[a].abs() == 1.0 => Some(a),
            _ => None,
        };
        let Some(axis) = axis else {
            return Err(format!(
                "a clamped plane's normal must lie along a grid axis, not {normal:?}"
            ));
        };
        if c.velocity.iter().any(|v| *v != 0.0) {
            return Err(format!(
                "a clamped plane must be at rest, not moving at {:?} m/s",
                c.velocity
            ));
        }
        let halves = 2.0 * (point[axis] - origin[axis]) / dx;
        let twice = halves.round();
        if !((halves - twice).abs() <= 1e-3 && twice.abs() < (i32::MAX / 4) as Real) {
            return Err(format!(
                "a clamped plane must lie on a grid node or half way between two: its point's \
                 coordinate {} along axis {axis} is {:.4} cells from the domain's corner",
                point[axis],
                halves / 2.0
            ));
        }
        Ok(Some(Mirror {
            axis,
            side: normal[axis].signum() as i32,
            twice: twice as i32,
        }))
    }

    /// The node whose velocity `node` takes the mirror image of, where `node` lies behind the
    /// plane within [`REACH_HALVES`].
    #[inline]
    fn source<const D: usize>(&self, node: &[i32; D]) -> Option<[i32; D]> {
        // Signed distance from the plane in half cells, positive in front.
        let d = self.side * (2 * node[self.axis] - self.twice);
        (-REACH_HALVES..0).contains(&d).then(|| {
            let mut s = *node;
            s[self.axis] = self.twice - node[self.axis];
            s
        })
    }

    /// Whether a block at block coordinate `c` may hold a node behind the plane within reach.
    #[inline]
    fn touches<const D: usize>(&self, c: &[i32; D]) -> bool {
        self.reaches(c[self.axis] * BLOCK_SIDE as i32, BLOCK_SIDE as i32)
    }

    /// Whether the P2G tile of the particle block at `c` may hold a node behind the plane
    /// within reach.
    #[inline]
    fn touches_tile<const D: usize>(&self, c: &[i32; D]) -> bool {
        self.reaches(c[self.axis] * BLOCK_SIDE as i32, TILE_SIDE as i32)
    }

    /// Whether any of the `len` nodes from `first` along the axis lies behind within reach.
    #[inline]
    fn reaches(&self, first: i32, len: i32) -> bool {
        (first..first + len).any(|n| {
            let d = self.side * (2 * n - self.twice);
            (-REACH_HALVES..0).contains(&d)
        })
    }
}

/// The mirrors of a simulation's clamped planes (a plain value, so the step's constants stay
/// `Copy`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Mirrors {
    planes: [Mirror; MAX_CLAMPED],
    len: usize,
}

impl Mirrors {
    /// The mirrors of the clamped colliders among `colliders` (those [`Mirror::of`] accepts,
    /// the first [`MAX_CLAMPED`]; `SimConfig::check` refuses more).
    pub(crate) fn of<const D: usize>(
        colliders: &[Collider<D>],
        origin: &[Real; D],
        dx: Real,
    ) -> Mirrors {
        let mut m = Mirrors::default();
        for c in colliders {
            if let Ok(Some(mirror)) = Mirror::of(c, origin, dx)
                && m.len < MAX_CLAMPED
            {
                m.planes[m.len] = mirror;
                m.len += 1;
            }
        }
        m
    }

    /// The mirrors, in collider order.
    pub(crate) fn as_slice(&self) -> &[Mirror] {
        &self.planes[..self.len]
    }

    /// The mirror node of `node` if it lies behind exactly one plane within reach and its
    /// mirror behind none; a node behind two planes (a corner), or whose mirror is behind
    /// another, has none and stays sticky.
    #[inline]
    fn source<const D: usize>(&self, node: [i32; D]) -> Option<[i32; D]> {
        let mut sources = self.as_slice().iter().filter_map(|m| m.source(&node));
        let source = sources.next()?;
        let alone = sources.next().is_none();
        let front = self.as_slice().iter().all(|m| m.source(&source).is_none());
        (alone && front).then_some(source)
    }
}

/// Folds the P2G contributions of a tile's nodes behind clamped planes into their mirror nodes,
/// the method of images on the grid: an image particle behind the plane (the mirror image of
/// a particle in front, with the velocity, the affine velocity's image and the stress of the
/// odd extension `u(x0 - s) = -u(x0 + s)`) gives its mirror node what the particle gives the
/// node behind, with the momentum and force negated. `tile` is the P2G tile of the particle
/// block at block coordinate `block` (`channels` channels of `8^D` nodes; mass first). Every
/// node a particle reaches behind a plane has its mirror in the particle's stencil, so in the
/// same tile; a node whose mirror falls outside the tile holds no contribution. Tiles are folded
/// before they are summed into the grid, so a distributed run sums the same values.
pub(crate) fn fold_tile<const D: usize>(
    tile: &mut [f32],
    block: &[i32; D],
    mirrors: &Mirrors,
    channels: usize,
) {
    if mirrors.len == 0 || !mirrors.as_slice().iter().any(|m| m.touches_tile(block)) {
        return;
    }
    let nt = nodes_per_tile(D);
    let side = TILE_SIDE as i32;
    let index = |node: &[i32; D]| {
        let (mut t, mut stride) = (0usize, 1usize);
        for a in 0..D {
            let local = node[a] - block[a] * BLOCK_SIDE as i32;
            if !(0..side).contains(&local) {
                return None;
            }
            t += local as usize * stride;
            stride *= TILE_SIDE;
        }
        Some(t)
    };
    for t in 0..nt {
        let mut node = [0i32; D];
        let mut rest = t;
        for a in 0..D {
            node[a] = block[a] * BLOCK_SIDE as i32 + (rest % TILE_SIDE) as i32;
            rest /= TILE_SIDE;
        }
        let Some(s) = mirrors.source(node).and_then(|source| index(&source)) else {
            continue;
        };
        tile[s] += tile[t];
        for c in 1..channels {
            tile[c * nt + s] -= tile[c * nt + t];
        }
    }
}

/// The block slot and the node inside it of grid node `node`.
#[inline]
fn locate<const D: usize>(grid: &SparseGrid<D>, node: &[i32; D]) -> Option<(usize, usize)> {
    let side = BLOCK_SIDE as i32;
    let mut block = [0i32; D];
    let (mut l, mut stride) = (0usize, 1usize);
    for a in 0..D {
        block[a] = node[a].div_euclid(side);
        l += node[a].rem_euclid(side) as usize * stride;
        stride *= BLOCK_SIDE;
    }
    grid.slot(BlockKey::from_coord(block))
        .map(|s| (s as usize, l))
}

/// Sets each node behind a clamped plane, in the slots `final_at` accepts, to the negated
/// velocity (and, for FLIP, the negated old velocity) of its mirror node, where the mirror's
/// slot is accepted too and the mirror is not itself behind a clamped plane (a node behind
/// two planes, or whose mirror is behind another, keeps the sticky zero). `final_at(slot)`
/// says whether a slot holds its final grid velocities.
pub(crate) fn mirror_clamped<const D: usize>(
    grid: &mut SparseGrid<D>,
    mirrors: &Mirrors,
    keep_old: bool,
    final_at: impl Fn(usize) -> bool + Sync,
) {
    if mirrors.len == 0 {
        return;
    }
    let np = SparseGrid::<D>::NODES;
    let ch = Channels::new(D, keep_old);
    let mut channels: Vec<usize> = (0..D).map(|a| ch.velocity(a)).collect();
    if keep_old {
        channels.extend((0..D).map(|a| ch.flip(a)));
    }
    let g = &*grid;
    let writes: Vec<(usize, usize, Vec<Real>)> = (0..g.num_blocks())
        .into_par_iter()
        .filter(|&slot| {
            final_at(slot)
                && mirrors
                    .as_slice()
                    .iter()
                    .any(|m| m.touches(&g.coords()[slot]))
        })
        .flat_map_iter(|slot| {
            let coord = g.coords()[slot];
            let (channels, final_at) = (&channels, &final_at);
            (0..np).filter_map(move |l| {
                let mut node = [0i32; D];
                let mut rest = l;
                for a in 0..D {
                    node[a] = coord[a] * BLOCK_SIDE as i32 + (rest % BLOCK_SIDE) as i32;
                    rest /= BLOCK_SIDE;
                }
                let source = mirrors.source(node)?;
                let (s, ls) = locate(g, &source).filter(|(s, _)| final_at(*s))?;
                let from = g.block(s);
                let v = channels.iter().map(|c| -from[c * np + ls]).collect();
                Some((slot, l, v))
            })
        })
        .collect();
    for (slot, l, v) in writes {
        let block = grid.block_mut(slot);
        for (c, v) in channels.iter().zip(v) {
            block[c * np + l] = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(point: [Real; 2], normal: [Real; 2], kind: ContactKind) -> Collider<2> {
        Collider {
            shape: ColliderShape::Plane { point, normal },
            kind,
            friction: 0.0,
            velocity: [0.0, 0.0],
        }
    }

    #[test]
    fn only_planes_along_an_axis_on_a_node_or_half_way_and_at_rest_are_clamped() {
        let o = [0.0, 0.0];
        let c = plane([0.5, 0.0], [1.0, 0.0], ContactKind::Clamped);
        let m = Mirror::of(&c, &o, 0.25).unwrap().unwrap();
        assert_eq!(
            m,
            Mirror {
                axis: 0,
                side: 1,
                twice: 4
            }
        );
        let c = plane([0.0, 0.625], [0.0, -1.0], ContactKind::Clamped);
        let m = Mirror::of(&c, &o, 0.25).unwrap().unwrap();
        assert_eq!(
            m,
            Mirror {
                axis: 1,
                side: -1,
                twice: 5
            }
        );
        assert_eq!(
            Mirror::of(
                &plane([0.5, 0.0], [1.0, 0.0], ContactKind::Sticky),
                &o,
                0.25
            ),
            Ok(None)
        );
        for normal in [[0.6, 0.8], [1.0, 1e-9], [0.0, 0.0]] {
            let tilted = plane([0.5, 0.0], normal, ContactKind::Clamped);
            let why = Mirror::of(&tilted, &o, 0.25).unwrap_err();
            assert!(why.contains("grid axis"), "{why}");
        }
        let off = plane([0.55, 0.0], [1.0, 0.0], ContactKind::Clamped);
        assert!(Mirror::of(&off, &o, 0.25).unwrap_err().contains("half way"));
        let moving = Collider {
            velocity: [0.0, 1.0],
            ..c
        };
        assert!(
            Mirror::of(&moving, &o, 0.25)
                .unwrap_err()
                .contains("at rest")
        );
        let sphere = Collider {
            shape: ColliderShape::Sphere {
                centre: [0.5, 0.5],
                radius: 0.1,
            },
            ..moving
        };
        assert!(Mirror::of(&sphere, &o, 0.25).unwrap_err().contains("plane"));
    }

    /// A tile's contributions behind a plane go to their mirror nodes: mass added, momentum
    /// negated; a node behind two planes and a node whose mirror is outside the tile give
    /// nothing.
    #[test]
    fn a_tile_folds_the_nodes_behind_a_plane_into_their_mirrors() {
        let nt = nodes_per_tile(2);
        let at = |x: usize, y: usize| x + TILE_SIDE * y;
        let mut tile = vec![0.0; 3 * nt];
        for (i, v) in tile.iter_mut().enumerate() {
            *v = (i % 7) as Real + 1.0;
        }
        let before = tile.clone();
        // Tile of block (1, 0): nodes x = 4..12. A floor-like plane on node x = 6, material
        // on +x: nodes 4, 5 fold into 8, 7 (tile columns 0, 1 into 4, 3).
        let mirrors = Mirrors {
            planes: [Mirror {
                axis: 0,
                side: 1,
                twice: 12,
            }; MAX_CLAMPED],
            len: 1,
        };
        fold_tile(&mut tile, &[1, 0], &mirrors, 3);
        for y in 0..TILE_SIDE {
            for (t, s) in [(0, 4), (1, 3)] {
                let (t, s) = (at(t, y), at(s, y));
                assert_eq!(tile[s], before[s] + before[t]);
                for c in 1..3 {
                    assert_eq!(tile[c * nt + s], before[c * nt + s] - before[c * nt + t]);
                }
            }
            for x in [0, 1, 2, 5, 6, 7] {
                assert_eq!(tile[at(x, y)], before[at(x, y)], "x {x}");
            }
        }
        // A second plane along y through the same tile: the corner nodes give nothing.
        let mut tile = before.clone();
        let mut planes = [Mirror {
            axis: 0,
            side: 1,
            twice: 12,
        }; MAX_CLAMPED];
        planes[1] = Mirror {
            axis: 1,
            side: 1,
            twice: 4,
        };
        fold_tile(&mut tile, &[1, 0], &Mirrors { planes, len: 2 }, 3);
        // Node (8, 3) mirrors (4, 3) across the first plane and (8, 1) across the second.
        let corner = at(4, 3);
        assert_eq!(
            tile[corner],
            before[corner] + before[at(4, 1)] + before[at(0, 3)]
        );
        // Node (4, 0) lies behind both: its mirror (8, 0) gets nothing from it.
        assert_eq!(tile[at(4, 0)], before[at(4, 0)], "behind both planes");
        // A plane whose mirrors fall outside the tile: nothing moves.
        let mut tile = before.clone();
        let far = Mirrors {
            planes: [Mirror {
                axis: 0,
                side: -1,
                twice: 23,
            }; MAX_CLAMPED],
            len: 1,
        };
        fold_tile(&mut tile, &[1, 0], &far, 3);
        assert_eq!(tile, before);
    }

    #[test]
    fn nodes_behind_a_plane_within_two_cells_mirror_the_nodes_in_front() {
        // On node 4, material on the +x side: nodes 2 and 3 mirror 6 and 5.
        let m = Mirror {
            axis: 0,
            side: 1,
            twice: 8,
        };
        assert_eq!(m.source(&[3, 7]), Some([5, 7]));
        assert_eq!(m.source(&[2, 7]), Some([6, 7]));
        assert_eq!(m.source(&[1, 7]), None);
        assert_eq!(m.source(&[4, 7]), None);
        assert_eq!(m.source(&[5, 7]), None);
        // Half way between nodes 4 and 5, material on the -x side: 5 and 6 mirror 4 and 3.
        let m = Mirror {
            axis: 0,
            side: -1,
            twice: 9,
        };
        assert_eq!(m.source(&[5, 0]), Some([4, 0]));
        assert_eq!(m.source(&[6, 0]), Some([3, 0]));
        assert_eq!(m.source(&[7, 0]), None);
        assert_eq!(m.source(&[4, 0]), None);
        assert!(m.touches(&[1, 0]) && !m.touches(&[0, 0]) && !m.touches(&[2, 0]));
    }
}
