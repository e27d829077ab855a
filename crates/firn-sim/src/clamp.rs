//! Clamped planes ([`ContactKind::Clamped`]): a sticky plane whose nodes behind it, within the
//! widest stencil's reach, take the mirror image of the velocity in front of it,
//! `v(x0 - k dx) = -v(x0 + k dx)`. The grid then holds the odd extension of the velocity
//! about the plane, and a field that runs linearly through zero at the plane is interpolated
//! exactly: the clamped end of an elastic body is second order in dx, where zeroing the nodes
//! behind the plane (plain sticky) leaves a soft layer of about half a cell and first order
//! (`docs/accuracy.md`, the vibrating bar).
//!
//! The mirror of a node is a node only for a plane along a grid axis, on a node or half way
//! between two, and at rest; [`Mirror::of`] refuses any other clamped collider. A domain face
//! with [`WallKind::Clamped`] is such a plane, on its wall layer's innermost node
//! ([`Mirror::of_wall`]).
//!
//! **Corners.** A node behind several planes (along different axes) takes the image across all
//! of them, its velocity negated once per plane: the odd extension about each plane, so behind
//! two planes `v(x0 - s, y0 - t) = +v(x0 + s, y0 + t)` ([`Mirrors::image`]). Images across
//! planes taken in turn compose the same way, which is what image particles of the corner give.
//!
//! **Distributed runs.** Any particle whose stencil reads a node behind the plane also reads
//! its mirror node in front (the mirror node is nearer to it along the normal, at the same
//! tangential place), so a rank that gathers for that particle holds both. The pass runs
//! twice: over the owned nodes whose mirror is owned, before the owners' velocities are sent
//! (the G2P of particle blocks that read only owned blocks needs nothing else), and over every
//! held node whose mirror is held, once the ghosts have their owners' velocities. Each node a
//! particle reads then has the value one process gives it, bit for bit.

use crate::collider::{Collider, ColliderShape, ContactKind};
use crate::config::{Face, SimConfig, WallKind, Walls};
use crate::error::SimError;
use firn_grid::{BLOCK_SIDE, BlockKey, Channels, SparseGrid, TILE_SIDE, nodes_per_tile};
use firn_math::Real;
use rayon::prelude::*;

/// How far behind a clamped plane nodes take a mirror image, in half cells: two cells, the
/// cubic stencil's reach (the quadratic one reaches one and a half).
const REACH_HALVES: i32 = 4;

/// At most this many clamped planes in a simulation, colliders and domain faces together (a
/// box's six faces twice over).
pub(crate) const MAX_CLAMPED: usize = 12;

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

    /// The mirror of the domain face normal to `axis` (the upper one if `upper`) of a grid with
    /// `cells` cells along that axis, where the face is [`WallKind::Clamped`]: the plane on the
    /// wall layer's innermost node (node `thickness - 1`, or `cells - thickness + 1` on an upper
    /// face), which the wall holds at rest as a sticky one does; the layer's nodes behind it take
    /// the mirror images.
    pub(crate) fn of_wall(walls: &Walls, axis: usize, upper: bool, cells: i32) -> Option<Mirror> {
        if walls.face(axis, upper) != WallKind::Clamped {
            return None;
        }
        let b = walls.thickness as i32;
        Some(if upper {
            Mirror {
                axis,
                side: -1,
                twice: 2 * (cells - b + 1),
            }
        } else {
            Mirror {
                axis,
                side: 1,
                twice: 2 * (b - 1),
            }
        })
    }

    /// Signed distance from the plane of node coordinate `n` along the axis, in half cells,
    /// positive in front.
    #[inline]
    fn ahead(&self, n: i32) -> i32 {
        self.side * (2 * n - self.twice)
    }

    /// The node whose velocity `node` takes the mirror image of, where `node` lies behind the
    /// plane within [`REACH_HALVES`].
    #[inline]
    fn source<const D: usize>(&self, node: &[i32; D]) -> Option<[i32; D]> {
        let d = self.ahead(node[self.axis]);
        (-REACH_HALVES..0).contains(&d).then(|| {
            let mut s = *node;
            s[self.axis] = self.twice - node[self.axis];
            s
        })
    }

    /// Whether a block at block coordinate `c` may hold a node behind the plane within reach
    /// (or on it).
    #[inline]
    fn touches<const D: usize>(&self, c: &[i32; D]) -> bool {
        self.reaches(c[self.axis] * BLOCK_SIDE as i32, BLOCK_SIDE as i32)
    }

    /// Whether the P2G tile of the particle block at `c` may hold a node behind the plane
    /// within reach, or on it.
    #[inline]
    fn touches_tile<const D: usize>(&self, c: &[i32; D]) -> bool {
        self.reaches(c[self.axis] * BLOCK_SIDE as i32, TILE_SIDE as i32)
    }

    /// Whether any of the `len` nodes from `first` along the axis lies behind within reach, or
    /// on the plane (which P2G folds into itself).
    #[inline]
    fn reaches(&self, first: i32, len: i32) -> bool {
        (first..first + len).any(|n| {
            let d = self.ahead(n);
            (-REACH_HALVES..=0).contains(&d)
        })
    }
}

/// The checks of a configuration's clamped planes: every clamped collider has a mirror
/// ([`Mirror::of`]), there are at most [`MAX_CLAMPED`] with the clamped domain faces, and two
/// planes along one axis lie more than twice the images' reach apart (4 cells), so that no
/// node's image is taken across both (that would need the endless images of two parallel
/// mirrors).
pub(crate) fn check<const D: usize>(config: &SimConfig<D>) -> Result<(), SimError> {
    let cells = config.cells();
    let mut planes: Vec<(String, Mirror)> = (0..D)
        .flat_map(|a| [(a, false), (a, true)])
        .filter_map(|(a, upper)| {
            let m = Mirror::of_wall(&config.walls, a, upper, cells[a])?;
            Some((format!("the domain face {}", Face::of(a, upper)), m))
        })
        .collect();
    let refuse = |k: usize, reason: String| SimError::Config {
        field: "contact",
        value: format!("\"clamped\" (collider {k})"),
        reason,
    };
    for (k, c) in config.colliders.iter().enumerate() {
        match Mirror::of(c, &config.domain_min, config.dx) {
            Err(reason) => return Err(refuse(k, reason)),
            Ok(None) => continue,
            Ok(Some(_)) if planes.len() == MAX_CLAMPED => {
                return Err(refuse(
                    k,
                    format!(
                        "at most {MAX_CLAMPED} clamped planes (colliders and clamped domain \
                         faces together) are supported"
                    ),
                ));
            }
            Ok(Some(m)) => planes.push((format!("collider {k}"), m)),
        }
    }
    for (i, (name, m)) in planes.iter().enumerate() {
        for (other, n) in &planes[..i] {
            if m.axis == n.axis && (m.twice - n.twice).abs() <= 2 * REACH_HALVES {
                return Err(SimError::Config {
                    field: "contact",
                    value: format!("\"clamped\" ({name} and {other})"),
                    reason: format!(
                        "two clamped planes along axis {} must lie more than 4 cells apart; \
                         these lie {} cells apart",
                        m.axis,
                        (m.twice - n.twice).abs() as Real / 2.0
                    ),
                });
            }
        }
    }
    Ok(())
}

/// The mirrors of a simulation's clamped planes (a plain value, so the step's constants stay
/// `Copy`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Mirrors {
    planes: [Mirror; MAX_CLAMPED],
    len: usize,
}

impl Mirrors {
    /// The mirrors of the clamped domain faces of `walls` on a grid of `cells` cells, lower
    /// then upper face per axis, then of the clamped colliders among `colliders` (those
    /// [`Mirror::of`] accepts), the first [`MAX_CLAMPED`] (`SimConfig::check` refuses more).
    pub(crate) fn of<const D: usize>(
        walls: &Walls,
        cells: &[i32; D],
        colliders: &[Collider<D>],
        origin: &[Real; D],
        dx: Real,
    ) -> Mirrors {
        let faces = (0..D).flat_map(|a| {
            [false, true]
                .into_iter()
                .filter_map(move |upper| Mirror::of_wall(walls, a, upper, cells[a]))
        });
        let planes = colliders
            .iter()
            .filter_map(|c| Mirror::of(c, origin, dx).ok().flatten());
        let mut m = Mirrors::default();
        for mirror in faces.chain(planes).take(MAX_CLAMPED) {
            m.planes[m.len] = mirror;
            m.len += 1;
        }
        m
    }

    /// The mirrors, the domain faces' first, then the colliders' in file order.
    pub(crate) fn as_slice(&self) -> &[Mirror] {
        &self.planes[..self.len]
    }

    /// The image of `node` where it lies behind one or more planes within reach: the node
    /// reached by mirroring it across each of them, and `-1` for an odd number of planes, `+1`
    /// for an even one (the sign its velocity takes). `None` for a node in front of every plane,
    /// and for one whose image would lie behind a plane too (two planes along the same axis
    /// within reach of one node, or of a node and its image): such a node keeps the sticky zero.
    #[inline]
    fn image<const D: usize>(&self, node: [i32; D]) -> Option<([i32; D], Real)> {
        let planes = self.as_slice();
        let (mut image, mut sign, mut axes) = (node, 1.0, 0u32);
        for m in planes {
            if let Some(s) = m.source(&node) {
                if axes & (1 << m.axis) != 0 {
                    return None;
                }
                axes |= 1 << m.axis;
                image[m.axis] = s[m.axis];
                sign = -sign;
            }
        }
        let front = planes.iter().all(|m| m.source(&image).is_none());
        (axes != 0 && front).then_some((image, sign))
    }
}

/// Folds the P2G contributions of a tile's nodes behind clamped planes into their mirror nodes,
/// the method of images on the grid: an image particle behind the plane (the mirror image of
/// a particle in front, with the velocity, the affine velocity's image and the stress of the
/// odd extension `u(x0 - s) = -u(x0 + s)`) gives its mirror node what the particle gives the
/// node behind, with the momentum and force negated; a node on the plane is its own mirror
/// (its mass doubles and its momentum and force cancel, as its images' do). The planes are
/// folded one after another, each over the whole tile, which composes the images behind a
/// corner: behind two planes, the image across both, with the momentum kept. `tile` is the
/// P2G tile of the particle block at block coordinate `block` (`channels` channels of `8^D`
/// nodes; mass first). Every node a particle reaches behind a plane has its mirror in the
/// particle's stencil, so in the same tile; a node whose mirror falls outside the tile holds
/// no contribution. Tiles are folded before they are summed into the grid, so a distributed
/// run sums the same values.
pub(crate) fn fold_tile<const D: usize>(
    tile: &mut [f32],
    block: &[i32; D],
    mirrors: &Mirrors,
    channels: usize,
) {
    let nt = nodes_per_tile(D);
    let side = TILE_SIDE as i32;
    for m in mirrors.as_slice() {
        if !m.touches_tile(block) {
            continue;
        }
        let first = block[m.axis] * BLOCK_SIDE as i32;
        let stride = TILE_SIDE.pow(m.axis as u32);
        for t in 0..nt {
            let local = ((t / stride) % TILE_SIDE) as i32;
            let d = m.ahead(first + local);
            if !(-REACH_HALVES..=0).contains(&d) {
                continue;
            }
            let mirror = m.twice - (first + local) - first;
            if !(0..side).contains(&mirror) {
                continue;
            }
            let s = t - local as usize * stride + mirror as usize * stride;
            tile[s] += tile[t];
            for c in 1..channels {
                tile[c * nt + s] -= tile[c * nt + t];
            }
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
/// slot is accepted too; behind a corner, to the velocity of its image across every plane it
/// lies behind, negated once per plane ([`Mirrors::image`]; a node without an image keeps the
/// sticky zero). `final_at(slot)` says whether a slot holds its final grid velocities.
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
                let (image, sign) = mirrors.image(node)?;
                let (s, ls) = locate(g, &image).filter(|(s, _)| final_at(*s))?;
                let from = g.block(s);
                let v = channels.iter().map(|c| sign * from[c * np + ls]).collect();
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
    /// negated; behind two planes, to the image across both, momentum kept; a node whose mirror
    /// is outside the tile gives nothing.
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
        // on +x: nodes 4, 5 fold into 8, 7 (tile columns 0, 1 into 4, 3), and node 6 (column
        // 2) into itself.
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
            let on = at(2, y);
            assert_eq!(tile[on], 2.0 * before[on]);
            for c in 1..3 {
                assert_eq!(tile[c * nt + on], 0.0, "on the plane");
            }
            for x in [0, 1, 5, 6, 7] {
                for c in 0..3 {
                    let t = c * nt + at(x, y);
                    assert_eq!(tile[t], before[t], "x {x}");
                }
            }
        }
        // A second plane along y through the same tile, on node y = 2, material on +y: node
        // (8, 3) takes (4, 3)'s image across the first plane, (8, 1)'s across the second and,
        // with the sign kept, the image across both of (4, 1), which lies behind both (the
        // planes folded in turn: first x, then y).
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
        let corner = at(4, 3);
        let (x_only, y_only, both) = (at(0, 3), at(4, 1), at(0, 1));
        assert_eq!(
            tile[corner],
            (before[corner] + before[x_only]) + (before[y_only] + before[both])
        );
        for c in 1..3 {
            let ch = |t: usize| before[c * nt + t];
            assert_eq!(
                tile[c * nt + corner],
                ch(corner) + ch(both) - ch(y_only) - ch(x_only)
            );
        }
        // Behind both at (4, 0): its image is (8, 4), tile column 4, row 4, which also takes
        // the images of (4, 4) and (8, 0).
        assert_eq!(
            tile[at(4, 4)],
            before[at(4, 4)] + before[at(0, 0)] + before[at(4, 0)] + before[at(0, 4)]
        );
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

    #[test]
    fn a_node_behind_a_corner_takes_the_image_across_every_plane_with_one_sign_per_plane() {
        let plane = |axis, side, twice| Mirror { axis, side, twice };
        let mut planes = [Mirror::default(); MAX_CLAMPED];
        // Three faces of a box's corner: on nodes x = 4, y = 4 (material on +), and half way
        // at z = 9.5 (material on -z).
        planes[..3].copy_from_slice(&[plane(0, 1, 8), plane(1, 1, 8), plane(2, -1, 19)]);
        let m = Mirrors { planes, len: 3 };
        assert_eq!(m.image([5, 6, 7]), None, "in front of every plane");
        assert_eq!(m.image([4, 6, 7]), None, "on a plane");
        assert_eq!(m.image([3, 6, 7]), Some(([5, 6, 7], -1.0)));
        assert_eq!(m.image([3, 2, 7]), Some(([5, 6, 7], 1.0)));
        assert_eq!(m.image([2, 3, 10]), Some(([6, 5, 9], -1.0)));
        assert_eq!(m.image([3, 3, 11]), Some(([5, 5, 8], -1.0)));
        // Farther behind than the reach: no image.
        assert_eq!(m.image([1, 6, 7]), None);
        // Two planes along one axis within reach of a node: it keeps the sticky zero.
        planes[3] = plane(0, -1, 5);
        let m = Mirrors { planes, len: 4 };
        assert_eq!(m.image([3, 6, 7]), None);
        // ... and so does a node whose image would lie behind another plane.
        planes[3] = plane(0, -1, 9);
        let m = Mirrors { planes, len: 4 };
        assert_eq!(m.image([3, 6, 7]), None);
    }

    #[test]
    fn a_clamped_domain_face_is_a_plane_on_its_wall_layers_innermost_node() {
        let mut walls = Walls {
            kind: WallKind::Clamped,
            thickness: 4,
            ..Walls::default()
        };
        walls.faces[1][1] = Some(WallKind::Sticky);
        assert_eq!(
            Mirror::of_wall(&walls, 0, false, 40),
            Some(Mirror {
                axis: 0,
                side: 1,
                twice: 6
            })
        );
        assert_eq!(
            Mirror::of_wall(&walls, 0, true, 40),
            Some(Mirror {
                axis: 0,
                side: -1,
                twice: 74
            })
        );
        assert_eq!(Mirror::of_wall(&walls, 1, true, 40), None);
        // Nodes 0 .. 3 are the layer: 3 is on the plane, 1 and 2 mirror 5 and 4, and 0 lies
        // beyond the reach (the cubic stencil's two cells).
        let low = Mirror::of_wall(&walls, 0, false, 40).unwrap();
        assert_eq!(low.source(&[2, 9]), Some([4, 9]));
        assert_eq!(low.source(&[1, 9]), Some([5, 9]));
        assert_eq!(low.source(&[3, 9]), None);
        assert_eq!(low.source(&[0, 9]), None);
        let high = Mirror::of_wall(&walls, 0, true, 40).unwrap();
        assert_eq!(high.source(&[38, 9]), Some([36, 9]));
        assert_eq!(high.source(&[37, 9]), None);
        // The faces come before the colliders, lower before upper.
        let m = Mirrors::of::<2>(&walls, &[40, 40], &[], &[0.0; 2], 0.25);
        assert_eq!(
            m.as_slice(),
            &[low, high, Mirror::of_wall(&walls, 1, false, 40).unwrap()]
        );
    }
}
