//! Grid update: momentum to velocity, gravity, domain walls and colliders.

use crate::collider::Collider;
use crate::config::{WallKind, Walls};
use firn_grid::{BLOCK_SIDE, Channels, SparseGrid};
use firn_math::{Real, Vector};
use rayon::prelude::*;

/// Constants of one grid update.
pub(crate) struct GridCtx<'a, const D: usize> {
    pub origin: Vector<D>,
    pub dx: Real,
    pub dt: Real,
    pub time: Real,
    pub gravity: Vector<D>,
    pub cells: [i32; D],
    pub walls: Walls,
    pub colliders: &'a [Collider<D>],
    /// FLIP: the [`Channels::flip`] channels hold the stress force on entry and the velocity
    /// before forces and gravity on exit.
    pub keep_old: bool,
}

/// Update every owned block (with `select`, one flag per slot, only the flagged ones among
/// them): `v = p / m + dt g` (Jiang 2016, eq. 177), then walls and colliders. Channels
/// `1 ..= D` hold momentum on entry and velocity on exit. For FLIP the stress force arrives
/// separately: `v_old = p / m`, `v = (p + f) / m + dt g`. Blocks are independent, so updating
/// them in several calls gives the same bits as one.
pub(crate) fn update_grid<const D: usize>(
    grid: &mut SparseGrid<D>,
    ctx: &GridCtx<'_, D>,
    select: Option<&[bool]>,
) {
    let np = SparseGrid::<D>::NODES;
    let ch = Channels::new(D, ctx.keep_old);
    let stride = grid.stride();
    let (data, coords, owned) = grid.data_mut();
    data.par_chunks_mut(stride)
        .zip(coords.par_iter())
        .zip(owned.par_iter())
        .enumerate()
        .for_each(|(slot, ((block, coord), &own))| {
            if !own || select.is_some_and(|s| !s[slot]) {
                return;
            }
            for l in 0..np {
                let m = block[Channels::MASS * np + l];
                let mut v = Vector::<D>::zeros();
                if m > 0.0 {
                    for a in 0..D {
                        v[a] = block[ch.velocity(a) * np + l] / m;
                    }
                }
                if ctx.keep_old {
                    for a in 0..D {
                        let f = block[ch.flip(a) * np + l];
                        block[ch.flip(a) * np + l] = v[a];
                        if m > 0.0 {
                            v[a] += f / m;
                        }
                    }
                }
                if m > 0.0 {
                    v += ctx.gravity * ctx.dt;
                    let mut node = [0i32; D];
                    let mut rest = l;
                    for a in 0..D {
                        node[a] = coord[a] * BLOCK_SIDE as i32 + (rest % BLOCK_SIDE) as i32;
                        rest /= BLOCK_SIDE;
                    }
                    apply_walls(&mut v, &node, ctx);
                    if !ctx.colliders.is_empty() {
                        let mut xw = ctx.origin;
                        for a in 0..D {
                            xw[a] += node[a] as Real * ctx.dx;
                        }
                        for c in ctx.colliders {
                            let (phi, n) = c.sdf(&xw, ctx.time);
                            if phi <= 0.0 {
                                v = c.project(&v, &n);
                            }
                        }
                    }
                }
                for a in 0..D {
                    block[ch.velocity(a) * np + l] = v[a];
                }
            }
        });
}

/// Domain walls: nodes within `thickness` of a face (Jiang 2016, sec. 10.1), each face with its
/// own condition. A corner node takes the conditions of all its faces; each zeroes its own
/// components (sticky all of them), so the order does not matter.
#[inline(always)]
fn apply_walls<const D: usize>(v: &mut Vector<D>, node: &[i32; D], ctx: &GridCtx<'_, D>) {
    let b = ctx.walls.thickness as i32;
    for a in 0..D {
        let low = node[a] < b;
        let high = node[a] > ctx.cells[a] - b;
        if !(low || high) {
            continue;
        }
        match ctx.walls.face(a, high) {
            // A clamped face's nodes behind its plane take their images after the update.
            WallKind::Sticky | WallKind::Clamped => *v = Vector::<D>::zeros(),
            WallKind::Slip => v[a] = 0.0,
            WallKind::Separate => {
                if (low && v[a] < 0.0) || (high && v[a] > 0.0) {
                    v[a] = 0.0;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Vector3;

    fn ctx(walls: Walls) -> GridCtx<'static, 3> {
        GridCtx {
            origin: Vector3::zeros(),
            dx: 0.1,
            dt: 1e-3,
            time: 0.0,
            gravity: Vector3::zeros(),
            cells: [20; 3],
            walls,
            colliders: &[],
            keep_old: false,
        }
    }

    #[test]
    fn each_face_applies_its_own_condition() {
        let mut walls = Walls {
            kind: WallKind::Sticky,
            ..Walls::default()
        };
        walls.faces[0][0] = Some(WallKind::Slip);
        walls.faces[2][1] = Some(WallKind::Separate);
        let c = ctx(walls);
        let v0 = Vector3::new(-1.0, 2.0, 3.0);
        // Lower x face: slip keeps the tangential velocity.
        let mut v = v0;
        apply_walls(&mut v, &[1, 10, 10], &c);
        assert_eq!(v, Vector3::new(0.0, 2.0, 3.0));
        // Upper x face: not overridden, sticky.
        let mut v = v0;
        apply_walls(&mut v, &[19, 10, 10], &c);
        assert_eq!(v, Vector3::zeros());
        // Upper z face: separate stops only motion into it.
        let mut v = v0;
        apply_walls(&mut v, &[10, 10, 19], &c);
        assert_eq!(v, Vector3::new(-1.0, 2.0, 0.0));
        let mut v = Vector3::new(-1.0, 2.0, -3.0);
        apply_walls(&mut v, &[10, 10, 19], &c);
        assert_eq!(v, Vector3::new(-1.0, 2.0, -3.0));
        // Corner of the slip x wall and the sticky floor: the floor wins.
        let mut v = v0;
        apply_walls(&mut v, &[1, 1, 10], &c);
        assert_eq!(v, Vector3::zeros());
        // Interior: untouched.
        let mut v = v0;
        apply_walls(&mut v, &[10, 10, 10], &c);
        assert_eq!(v, v0);
    }
}
