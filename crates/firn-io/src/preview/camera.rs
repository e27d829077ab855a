//! The preview camera: small vector helpers, the orthographic projection that frames the box,
//! and the key light, which is placed from the camera and the scene.

/// A 3-vector of world or camera coordinates.
pub(super) type V3 = [f32; 3];

pub(super) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(super) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(super) fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(super) fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub(super) fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}
pub(super) fn scale3(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub(super) fn finite(a: V3) -> bool {
    a.iter().all(|v| v.is_finite())
}

/// Fraction of the image left empty on each side.
const MARGIN: f32 = 0.06;
/// 3D camera yaw about world y (degrees; positive looks from the +x side).
pub(super) const YAW_DEG: f32 = 30.0;
/// 3D camera pitch (degrees looking down).
pub(super) const PITCH_DEG: f32 = 25.0;
/// How far the key light is raised above the viewing direction (relative weight of world up).
const LIGHT_RAISE: f32 = 0.9;
/// How far the key light is moved to the side of the material (relative weight).
const LIGHT_SIDE: f32 = 0.5;

/// Orthographic camera: world -> (pixel x, pixel y, depth towards the viewer).
pub(super) struct Camera {
    /// Screen right (world).
    pub right: V3,
    /// Screen up (world).
    pub up: V3,
    /// Towards the viewer (world); depth = dot(p - centre, toward).
    pub toward: V3,
    /// World point at the centre of the framed box.
    pub centre: V3,
    /// Pixels per metre.
    pub scale: f32,
    /// Pixel x of screen-space origin.
    pub ox: f32,
    /// Pixel y of screen-space origin.
    pub oy: f32,
}

impl Camera {
    /// The preview's view of the box `lo..hi` in `w x h` pixels: the x-y plane with y up in
    /// 2D, the oblique view from front-right-above (yaw, pitch) in 3D.
    pub fn view(dim2: bool, lo: V3, hi: V3, w: f32, h: f32) -> Self {
        if dim2 {
            return Camera::frame(
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                lo,
                hi,
                w,
                h,
            );
        }
        let (yaw, pitch) = (YAW_DEG.to_radians(), PITCH_DEG.to_radians());
        let toward = [
            yaw.sin() * pitch.cos(),
            pitch.sin(),
            yaw.cos() * pitch.cos(),
        ];
        let right = [yaw.cos(), 0.0, -yaw.sin()];
        let up = cross(toward, right);
        Camera::frame(right, up, toward, lo, hi, w, h)
    }

    /// Frames the box `lo..hi` into `w x h` pixels for the given view basis.
    fn frame(right: V3, up: V3, toward: V3, lo: V3, hi: V3, w: f32, h: f32) -> Self {
        let centre = scale3(add(lo, hi), 0.5);
        let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for c in corners(lo, hi) {
            let q = sub(c, centre);
            let (sx, sy) = (dot(q, right), dot(q, up));
            x0 = x0.min(sx);
            x1 = x1.max(sx);
            y0 = y0.min(sy);
            y1 = y1.max(sy);
        }
        let usable = 1.0 - 2.0 * MARGIN;
        let scale = (w * usable / (x1 - x0).max(1e-12)).min(h * usable / (y1 - y0).max(1e-12));
        Camera {
            right,
            up,
            toward,
            centre,
            scale,
            ox: 0.5 * w - 0.5 * (x0 + x1) * scale,
            oy: 0.5 * h + 0.5 * (y0 + y1) * scale,
        }
    }

    /// Pixel coordinates (continuous; pixel centres at +0.5) and depth of a world point.
    pub fn project(&self, p: V3) -> (f32, f32, f32) {
        let q = sub(p, self.centre);
        (
            self.ox + dot(q, self.right) * self.scale,
            self.oy - dot(q, self.up) * self.scale,
            dot(q, self.toward),
        )
    }

    /// A world-space direction expressed in camera coordinates (right, up, toward).
    pub fn to_camera(&self, d: V3) -> V3 {
        [dot(d, self.right), dot(d, self.up), dot(d, self.toward)]
    }

    /// The direction towards the key light (world, unit).
    ///
    /// The light comes from behind the viewer, raised towards world up, so every face the
    /// camera sees whose normal does not point down is lit, and the shadows fall behind what
    /// casts them. It is moved to the side of the screen on which the material lies relative
    /// to the colliders (the centroids of their points, `material` and `colliders`, in the box
    /// `lo..hi`), so the collider faces that material strikes, which face the material, get
    /// the most light. Without colliders (or material) it comes from the upper left of the
    /// viewer. In 2D the light is straight over the viewer's left shoulder.
    pub fn key_light(
        &self,
        dim2: bool,
        (lo, hi): (V3, V3),
        material: PointSum,
        colliders: PointSum,
    ) -> V3 {
        if dim2 {
            return normalize([-0.45, 0.55, 0.7]);
        }
        let side = match (material.mean(), colliders.mean()) {
            (Some(m), Some(c)) => {
                // The centroids' offset along screen right, in world units (f64 from the
                // integer sums: the same bits whichever order the points were summed in).
                let along: f64 = (0..3)
                    .map(|k| f64::from(self.right[k]) * f64::from(hi[k] - lo[k]) * (m[k] - c[k]))
                    .sum();
                if along > 0.0 { 1.0 } else { -1.0 }
            }
            _ => -1.0,
        };
        let world_up = [0.0, 1.0, 0.0];
        normalize(add(
            add(self.toward, scale3(world_up, LIGHT_RAISE)),
            scale3(self.right, side * LIGHT_SIDE),
        ))
    }
}

/// Steps of the fixed point in which [`PointSum`] places a point, per side of the box.
const POINT_STEPS: f64 = (1u64 << 24) as f64;

/// The sum of points placed in fixed point in the framing box (`2^24` steps per side,
/// clamped to the box), and their count: what the key light needs to know of the material's
/// centroid. Integer sums are exact, so the sum of parts' sums is the sum of the whole, in
/// any order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointSum {
    /// Sum of the points' fixed-point coordinates, per axis.
    pub sum: [u64; 3],
    /// Number of points summed.
    pub count: u64,
}

impl PointSum {
    /// The sum of the finite `points` in the box of `settings` (repaired as the render
    /// repairs it).
    pub fn of(settings: &super::PreviewSettings, points: &[V3]) -> Self {
        let (lo, hi) = settings.framing();
        Self::in_box(lo, hi, points)
    }

    /// The sum of the finite `points` in the box `lo..hi` (ordered, no zero-size axis but
    /// possibly z in 2D).
    pub(super) fn in_box(lo: V3, hi: V3, points: &[V3]) -> Self {
        let mut out = PointSum::default();
        for p in points.iter().filter(|p| finite(**p)) {
            for k in 0..3 {
                let side = f64::from(hi[k]) - f64::from(lo[k]);
                let t = if side > 0.0 {
                    (f64::from(p[k]) - f64::from(lo[k])) / side
                } else {
                    0.0
                };
                // Saturating cast of a value in 0..=2^24: exact integers, no libm call.
                out.sum[k] += (t * POINT_STEPS).clamp(0.0, POINT_STEPS) as u64;
            }
            out.count += 1;
        }
        out
    }

    /// The mean in box units (0..=1 per axis); `None` without points.
    fn mean(self) -> Option<[f64; 3]> {
        (self.count > 0).then(|| self.sum.map(|s| s as f64 / self.count as f64 / POINT_STEPS))
    }
}

impl std::ops::Add for PointSum {
    type Output = PointSum;

    /// The sum of two sums (of parts of one set of points).
    fn add(self, other: PointSum) -> PointSum {
        PointSum {
            sum: std::array::from_fn(|k| self.sum[k] + other.sum[k]),
            count: self.count + other.count,
        }
    }
}

/// The 8 corners of the box `lo..hi`, index bits (x, y, z).
pub(super) fn corners(lo: V3, hi: V3) -> [V3; 8] {
    std::array::from_fn(|i| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    })
}

/// Orders and repairs the framing box: finite, min <= max, no zero-size axis.
pub(super) fn sanitize_bounds(a: V3, b: V3, dim2: bool) -> (V3, V3) {
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for k in 0..3 {
        let (mut l, mut h) = if a[k].is_finite() && b[k].is_finite() {
            (a[k].min(b[k]), a[k].max(b[k]))
        } else {
            (-1.0, 1.0)
        };
        if dim2 && k == 2 {
            (l, h) = (0.0, 0.0);
        } else if h - l < 1e-6 * (1.0 + l.abs().max(h.abs())) {
            let pad = 0.5 * (1e-3 * (1.0 + l.abs())).max(1e-3);
            (l, h) = (l - pad, h + pad);
        }
        lo[k] = l;
        hi[k] = h;
    }
    (lo, hi)
}

/// Pixel (or texel) index range `[start, end)` whose centres may lie within `r` of `c`,
/// clipped to `0..n`; avoids libm `floor`/`ceil` calls in the hot loops.
#[inline(always)]
pub(super) fn span(c: f32, r: f32, n: usize) -> (usize, usize) {
    let a = c - r;
    let b = c + r;
    let start = if a > 0.0 { (a as usize).min(n) } else { 0 };
    let end = if b > 0.0 {
        (b as usize).saturating_add(1).min(n)
    } else {
        0
    };
    (start, end.max(start))
}
