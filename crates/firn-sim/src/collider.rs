//! Analytic colliders with Coulomb friction (Stomakhin et al. 2013, sec. 8).

use firn_math::{Real, Vector};

/// Shape of an analytic collider, in its position at time zero.
#[derive(Clone, Debug, PartialEq)]
pub enum ColliderShape<const D: usize> {
    /// Half-space `{(x - point) . normal <= 0}` (normal points out of the solid, into the domain).
    Plane {
        /// A point on the plane (m).
        point: [Real; D],
        /// Outward unit normal.
        normal: [Real; D],
    },
    /// Solid axis-aligned box.
    Box {
        /// Lower corner (m).
        min: [Real; D],
        /// Upper corner (m).
        max: [Real; D],
    },
    /// Solid sphere (disc in 2D).
    Sphere {
        /// Centre (m).
        centre: [Real; D],
        /// Radius (m).
        radius: Real,
    },
}

/// How grid velocities inside a collider are treated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ContactKind {
    /// Velocity set to the collider's.
    Sticky,
    /// Normal relative velocity removed; friction on the tangential part.
    Slip,
    /// Only approaching normal velocity removed; friction while in contact.
    #[default]
    Separate,
    /// Sticky, with the nodes behind the plane (within two cells) set to the mirror image of
    /// the velocity in front, so that an elastic body's clamped end converges at second order
    /// in dx (`clamp.rs`). Only for a plane along a grid axis, on a node or half way between
    /// two, at rest.
    Clamped,
}

/// An analytic collider moving with constant velocity.
#[derive(Clone, Debug, PartialEq)]
pub struct Collider<const D: usize> {
    /// Geometry at time zero.
    pub shape: ColliderShape<D>,
    /// Contact treatment.
    pub kind: ContactKind,
    /// Coulomb friction coefficient (>= 0).
    pub friction: Real,
    /// Constant velocity (m/s); the shape translates by `velocity * t`.
    pub velocity: [Real; D],
}

impl<const D: usize> Collider<D> {
    /// Signed distance (m, negative inside) and outward normal at world point `x` at time `t` (s).
    #[inline]
    pub fn sdf(&self, x: &Vector<D>, t: Real) -> (Real, Vector<D>) {
        let shift = Vector::<D>::from(self.velocity) * t;
        let p = x - shift;
        match &self.shape {
            ColliderShape::Plane { point, normal } => {
                let n = Vector::<D>::from(*normal);
                ((p - Vector::<D>::from(*point)).dot(&n), n)
            }
            ColliderShape::Sphere { centre, radius } => {
                let r = p - Vector::<D>::from(*centre);
                let d = r.norm();
                let n = if d > 0.0 { r / d } else { Vector::<D>::zeros() };
                (d - radius, n)
            }
            ColliderShape::Box { min, max } => {
                let lo = Vector::<D>::from(*min);
                let hi = Vector::<D>::from(*max);
                let c = (lo + hi) * 0.5;
                let h = (hi - lo) * 0.5;
                let q = (p - c).abs() - h;
                let outside = q.map(|v| v.max(0.0));
                let out_len = outside.norm();
                if out_len > 0.0 {
                    let mut n = outside.component_mul(&(p - c).map(|v| v.signum()));
                    n /= out_len;
                    (out_len, n)
                } else {
                    let (axis, depth) = q.argmax();
                    let mut n = Vector::<D>::zeros();
                    n[axis] = (p[axis] - c[axis]).signum();
                    (depth, n)
                }
            }
        }
    }

    /// Project a grid velocity `v` (m/s) at a node inside the collider (Stomakhin 2013, sec. 8).
    #[inline]
    pub fn project(&self, v: &Vector<D>, n: &Vector<D>) -> Vector<D> {
        let vc = Vector::<D>::from(self.velocity);
        let rel = v - vc;
        let vn = rel.dot(n);
        let out = match self.kind {
            ContactKind::Sticky | ContactKind::Clamped => Vector::<D>::zeros(),
            ContactKind::Separate if vn >= 0.0 => rel,
            ContactKind::Separate | ContactKind::Slip => {
                let vt = rel - n * vn;
                let t = vt.norm();
                // Reached with vn < 0 for `separate`; any sign for `slip`.
                let push = vn.abs();
                if t <= self.friction * push {
                    Vector::<D>::zeros()
                } else {
                    vt * (1.0 - self.friction * push / t)
                }
            }
        };
        out + vc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firn_math::Vector2;

    fn floor(kind: ContactKind, friction: Real) -> Collider<2> {
        Collider {
            shape: ColliderShape::Plane {
                point: [0.0, 0.1],
                normal: [0.0, 1.0],
            },
            kind,
            friction,
            velocity: [0.0, 0.0],
        }
    }

    #[test]
    fn plane_distance_and_projection() {
        let c = floor(ContactKind::Separate, 0.0);
        let (phi, n) = c.sdf(&Vector2::new(0.3, 0.05), 0.0);
        assert!((phi + 0.05).abs() < 1e-6 && n == Vector2::new(0.0, 1.0));
        let v = c.project(&Vector2::new(1.0, -2.0), &n);
        assert_eq!(v, Vector2::new(1.0, 0.0));
        // Leaving the floor is allowed with `separate`.
        let v = c.project(&Vector2::new(1.0, 2.0), &n);
        assert_eq!(v, Vector2::new(1.0, 2.0));
    }

    #[test]
    fn coulomb_friction_sticks_or_slides() {
        let c = floor(ContactKind::Separate, 0.5);
        let n = Vector2::new(0.0, 1.0);
        // |vt| = 1 <= mu |vn| = 1.5: sticks.
        assert_eq!(c.project(&Vector2::new(1.0, -3.0), &n), Vector2::zeros());
        // |vt| = 4 > 1: slides with |vt| reduced by mu |vn| = 1.
        let v = c.project(&Vector2::new(4.0, -2.0), &n);
        assert!((v - Vector2::new(3.0, 0.0)).norm() < 1e-6);
    }

    #[test]
    fn moving_sphere_and_box_distances() {
        let s = Collider::<2> {
            shape: ColliderShape::Sphere {
                centre: [0.5, 0.5],
                radius: 0.1,
            },
            kind: ContactKind::Sticky,
            friction: 0.0,
            velocity: [1.0, 0.0],
        };
        let (phi, _) = s.sdf(&Vector2::new(1.5, 0.5), 1.0);
        assert!((phi + 0.1).abs() < 1e-6);
        assert_eq!(
            s.project(&Vector2::new(3.0, 3.0), &Vector2::new(1.0, 0.0)),
            Vector2::new(1.0, 0.0)
        );
        let b = Collider::<2> {
            shape: ColliderShape::Box {
                min: [0.0, 0.0],
                max: [1.0, 1.0],
            },
            kind: ContactKind::Slip,
            friction: 0.0,
            velocity: [0.0, 0.0],
        };
        let (phi, n) = b.sdf(&Vector2::new(0.9, 0.5), 0.0);
        assert!((phi + 0.1).abs() < 1e-6 && n == Vector2::new(1.0, 0.0));
        let (phi, _) = b.sdf(&Vector2::new(1.3, 1.4), 0.0);
        assert!((phi - 0.5).abs() < 1e-6);
    }
}
