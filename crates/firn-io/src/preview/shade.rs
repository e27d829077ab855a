//! Splatting and shading: the colour and depth canvas, sphere splats with Lambert +
//! hemispherical ambient + specular lighting, the shadow map, the floor (3D) or domain (2D)
//! with its metric grid, the domain outline, and the silhouette outlines that separate
//! pieces at different depths.

use super::camera::{Camera, V3, corners, cross, dot, finite, normalize, scale3, span, sub};
use super::image::Rgb8Image;

/// Background gradient, top row colour.
const BG_TOP: [f32; 3] = [50.0, 53.0, 60.0];
/// Background gradient, bottom row colour.
const BG_BOTTOM: [f32; 3] = [20.0, 21.0, 24.0];
/// Floor / 2D domain fill colour.
const FLOOR: [f32; 3] = [104.0, 107.0, 114.0];
/// Floor grid line colour.
const GRID: [f32; 3] = [128.0, 131.0, 138.0];
/// Domain box outline colour and opacity.
const OUTLINE: ([f32; 3], f32) = ([210.0, 214.0, 222.0], 0.35);
/// Outline opacity where an edge passes in front of a particle (kept faint so it does not
/// hide the material).
const OUTLINE_OVER_PARTICLES: f32 = 0.12;
/// Ambient light strength (scaled by the hemisphere term).
const AMBIENT: f32 = 0.42;
/// Directional light strength.
const DIFFUSE: f32 = 0.78;
/// Specular highlight strength.
const SPECULAR: f32 = 0.22;
/// How much the farthest particles are darkened relative to the nearest (depth cue).
const DEPTH_CUE: f32 = 0.16;
/// Shadow test offset towards the light, in particle radii.
const SHADOW_BIAS_RADII: f32 = 3.0;
/// Largest shadow map side (texels).
const SHADOW_MAX_TEXELS: f32 = 640.0;
/// A particle pixel whose neighbour lies this many particle radii farther away is on a
/// silhouette (the edge of a piece in front of something else) and is darkened.
const SILHOUETTE_GAP_RADII: f32 = 3.0;
/// Brightness kept on silhouette pixels.
const SILHOUETTE_KEEP: f32 = 0.45;

/// An orthographic depth map seen from the light; stores, per texel, the highest sphere
/// surface along the light direction, so points below it are in shadow.
pub(super) struct ShadowMap {
    /// Light-space x axis (world).
    ax: V3,
    /// Light-space y axis (world).
    ay: V3,
    /// Towards the light (world).
    light: V3,
    /// Light-space origin (world).
    centre: V3,
    /// Light-space coordinate of texel (0, 0)'s lower edge.
    x0: f32,
    /// Light-space coordinate of texel (0, 0)'s lower edge.
    y0: f32,
    /// Texels per metre.
    inv_texel: f32,
    /// Map width (texels).
    w: usize,
    /// Map height (texels).
    h: usize,
    /// Height towards the light of the top-most surface per texel; -inf where empty.
    depth: Vec<f32>,
}

impl ShadowMap {
    /// Builds the map from the spheres of world radius `radius` at each of `point_sets`.
    pub fn build(light: V3, lo: V3, hi: V3, point_sets: &[&[V3]], radius: f32) -> Self {
        let a = if light[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let ax = normalize(sub(a, scale3(light, dot(a, light))));
        let ay = cross(light, ax);
        let centre = scale3([lo[0] + hi[0], lo[1] + hi[1], lo[2] + hi[2]], 0.5);
        let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for c in corners(lo, hi) {
            let q = sub(c, centre);
            x0 = x0.min(dot(q, ax));
            x1 = x1.max(dot(q, ax));
            y0 = y0.min(dot(q, ay));
            y1 = y1.max(dot(q, ay));
        }
        // Pad by a particle radius so splats at the box faces land inside the map.
        let pad = radius.max(1e-6);
        x0 -= pad;
        y0 -= pad;
        x1 += pad;
        y1 += pad;
        let extent = (x1 - x0).max(y1 - y0);
        let texel = (extent / SHADOW_MAX_TEXELS).max(0.5 * radius).max(1e-9);
        let inv_texel = 1.0 / texel;
        let w = (((x1 - x0) * inv_texel).ceil() as usize).clamp(1, 4096);
        let h = (((y1 - y0) * inv_texel).ceil() as usize).clamp(1, 4096);
        let mut map = ShadowMap {
            ax,
            ay,
            light,
            centre,
            x0,
            y0,
            inv_texel,
            w,
            h,
            depth: vec![f32::NEG_INFINITY; w * h],
        };
        let r_tex = (radius * inv_texel).max(0.5);
        for &p in point_sets.iter().flat_map(|s| s.iter()) {
            if finite(p) {
                map.splat(p, radius, r_tex);
            }
        }
        map
    }

    /// Raises the map to the top of the sphere at `p` (radius `radius`, `r_tex` texels).
    fn splat(&mut self, p: V3, radius: f32, r_tex: f32) {
        let (tx, ty, d) = self.project(p);
        let (xa, xb) = span(tx, r_tex, self.w);
        let (ya, yb) = span(ty, r_tex, self.h);
        for y in ya..yb {
            let dy = (y as f32 + 0.5 - ty) / r_tex;
            let row = &mut self.depth[y * self.w..(y + 1) * self.w];
            for (x, cell) in row.iter_mut().enumerate().take(xb).skip(xa) {
                let dx = (x as f32 + 0.5 - tx) / r_tex;
                let d2 = dx * dx + dy * dy;
                if d2 <= 1.0 {
                    let top = d + radius * (1.0 - d2).sqrt();
                    if top > *cell {
                        *cell = top;
                    }
                }
            }
        }
    }

    /// The height of each texel's top-most surface (-inf where empty), row by row.
    pub fn heights_mut(&mut self) -> &mut [f32] {
        &mut self.depth
    }

    /// Texel coordinates (continuous) and height towards the light of a world point.
    fn project(&self, p: V3) -> (f32, f32, f32) {
        let q = sub(p, self.centre);
        (
            (dot(q, self.ax) - self.x0) * self.inv_texel,
            (dot(q, self.ay) - self.y0) * self.inv_texel,
            dot(q, self.light),
        )
    }

    /// Fraction (0..1) of a 3x3 texel neighbourhood in which a point at height `d + bias`
    /// towards the light is not covered by a higher surface.
    pub fn lit(&self, p: V3, bias: f32) -> f32 {
        let (tx, ty, d) = self.project(p);
        // Floor without a libm call (exact for the non-integer values that matter here).
        let floor = |v: f32| {
            if v >= 0.0 {
                v as isize
            } else {
                (v as isize).saturating_sub(1)
            }
        };
        let (cx, cy) = (floor(tx), floor(ty));
        let mut lit = 0u32;
        for oy in -1..=1 {
            for ox in -1..=1 {
                let (x, y) = (cx.saturating_add(ox), cy.saturating_add(oy));
                let blocked = x >= 0
                    && y >= 0
                    && (x as usize) < self.w
                    && (y as usize) < self.h
                    && self.depth[y as usize * self.w + x as usize] > d + bias;
                lit += u32::from(!blocked);
            }
        }
        lit as f32 / 9.0
    }
}

/// The colour and depth buffers of a preview being drawn: the background, the floor (3D) or
/// domain (2D) and the particles splatted so far, with the body of each pixel's particle
/// (which orders the fragments of parts, see [`Canvas::composite`]).
pub struct Canvas {
    pub(super) w: usize,
    pub(super) h: usize,
    /// RGB in 0..255 as f32 (converted to bytes at the end).
    pub(super) rgb: Vec<[f32; 3]>,
    /// Depth towards the viewer; -inf where only background.
    pub(super) z: Vec<f32>,
    /// Whether a particle covers the pixel.
    pub(super) particle: Vec<bool>,
    /// The body of the particle that covers the pixel (where `particle`).
    pub(super) body: Vec<u32>,
}

impl Canvas {
    /// A canvas filled with the background gradient.
    pub(super) fn new(w: usize, h: usize) -> Self {
        let mut rgb = Vec::with_capacity(w * h);
        for y in 0..h {
            let t = if h > 1 {
                y as f32 / (h - 1) as f32
            } else {
                0.0
            };
            let c: [f32; 3] = std::array::from_fn(|k| BG_TOP[k] + (BG_BOTTOM[k] - BG_TOP[k]) * t);
            rgb.extend(std::iter::repeat_n(c, w));
        }
        Canvas {
            w,
            h,
            rgb,
            z: vec![f32::NEG_INFINITY; w * h],
            particle: vec![false; w * h],
            body: vec![0; w * h],
        }
    }

    /// Whether the canvas has no pixels.
    pub(super) fn is_empty(&self) -> bool {
        self.w == 0 || self.h == 0
    }

    /// Converts to 8-bit RGB with rounding and clamping.
    pub(super) fn into_image(self) -> Rgb8Image {
        let mut pixels = Vec::with_capacity(self.w * self.h * 3);
        for c in &self.rgb {
            for v in c {
                // Saturating cast; +0.5 rounds to nearest without a libm call.
                pixels.push((v.clamp(0.0, 255.0) + 0.5) as u8);
            }
        }
        Rgb8Image {
            width: self.w as u32,
            height: self.h as u32,
            pixels,
        }
    }

    /// Draws a depth-tested, alpha-blended 1 px line between two projected points.
    fn line(
        &mut self,
        a: (f32, f32, f32),
        b: (f32, f32, f32),
        colour: [f32; 3],
        alpha: f32,
        eps: f32,
    ) {
        let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let t = s as f32 / steps as f32;
            let x = a.0 + (b.0 - a.0) * t;
            let y = a.1 + (b.1 - a.1) * t;
            let d = a.2 + (b.2 - a.2) * t;
            if x < 0.0 || y < 0.0 {
                continue;
            }
            let (xi, yi) = (x as usize, y as usize);
            if xi >= self.w || yi >= self.h {
                continue;
            }
            let i = yi * self.w + xi;
            if d + eps >= self.z[i] {
                let alpha = if self.particle[i] {
                    alpha.min(OUTLINE_OVER_PARTICLES)
                } else {
                    alpha
                };
                let c = &mut self.rgb[i];
                for k in 0..3 {
                    c[k] += (colour[k] - c[k]) * alpha;
                }
            }
        }
    }

    /// Darkens particle pixels next to a pixel more than `gap` (world) farther from the
    /// viewer (or background): the silhouette of every piece in front of another piece, the
    /// floor or the background, so fragments of one colour read as separate pieces.
    pub(super) fn outline_silhouettes(&mut self, gap: f32) {
        let (w, h) = (self.w, self.h);
        let mut edge = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !self.particle[i] {
                    continue;
                }
                let z = self.z[i] - gap;
                edge[i] = (x > 0 && self.z[i - 1] < z)
                    || (x + 1 < w && self.z[i + 1] < z)
                    || (y > 0 && self.z[i - w] < z)
                    || (y + 1 < h && self.z[i + w] < z);
            }
        }
        for (c, _) in self.rgb.iter_mut().zip(&edge).filter(|(_, e)| **e) {
            *c = c.map(|v| v * SILHOUETTE_KEEP);
        }
    }
}

/// Per-render lighting constants, in camera coordinates.
pub(super) struct Lighting {
    /// Towards the light.
    light: V3,
    /// Blinn half vector between light and viewer.
    half: V3,
    /// World up.
    up: V3,
}

impl Lighting {
    /// The lighting of `cam` by a key light towards `light_world`.
    pub fn new(cam: &Camera, light_world: V3) -> Self {
        let light = cam.to_camera(light_world);
        Lighting {
            light,
            half: normalize([light[0], light[1], light[2] + 1.0]),
            up: cam.to_camera([0.0, 1.0, 0.0]),
        }
    }

    /// Shading factor (multiplies the base colour) and additive highlight for normal `n`.
    #[inline(always)]
    fn shade(&self, n: V3, lit: f32) -> (f32, f32) {
        let lambert = dot(n, self.light).max(0.0);
        let hemi = 0.72 + 0.28 * dot(n, self.up);
        let s = dot(n, self.half).max(0.0);
        let s2 = s * s;
        let s4 = s2 * s2;
        let s8 = s4 * s4;
        let s16 = s8 * s8;
        (
            AMBIENT * hemi + DIFFUSE * lambert * lit,
            SPECULAR * 255.0 * s16 * s8 * lit,
        )
    }
}

/// Everything one render's splats share: camera, light, shadows, depth cue, splat size.
pub(super) struct Splatter<'a> {
    pub cam: &'a Camera,
    pub lighting: &'a Lighting,
    pub shadow: Option<&'a ShadowMap>,
    /// Whether this is a 2D render (no depth cue).
    pub dim2: bool,
    /// Depth range of the box (nearest, farthest towards the viewer) for the depth cue.
    pub depth_range: (f32, f32),
    /// World radius of a particle.
    pub radius: f32,
}

impl Splatter<'_> {
    /// Splat radius in pixels (at least one pixel).
    pub fn radius_px(&self, canvas: &Canvas) -> f32 {
        (self.radius * self.cam.scale).clamp(1.0, canvas.w.max(canvas.h) as f32)
    }

    /// Draws one shaded, z-tested sphere (a disc in 2D) of colour `base` at world `p`, a
    /// particle of body `body`.
    pub fn splat(&self, canvas: &mut Canvas, p: V3, base: [u8; 3], body: u32) {
        let (w, h) = (canvas.w, canvas.h);
        let r_px = self.radius_px(canvas);
        let r_world = r_px / self.cam.scale;
        let inv_r = 1.0 / r_px;
        let (cx, cy, d) = self.cam.project(p);
        if cx + r_px < 0.0 || cy + r_px < 0.0 || cx - r_px > w as f32 || cy - r_px > h as f32 {
            return;
        }
        let base = base.map(f32::from);
        // A particle's own sphere reaches `radius` above its centre towards the light, and its
        // neighbours on a surface the light grazes up to about two more: a smaller bias
        // speckles such surfaces with their own shadow.
        let lit = self
            .shadow
            .map_or(1.0, |s| s.lit(p, SHADOW_BIAS_RADII * self.radius));
        let (dmin, dmax) = self.depth_range;
        let cue = if self.dim2 || dmax <= dmin {
            1.0
        } else {
            1.0 - DEPTH_CUE * ((dmax - d) / (dmax - dmin)).clamp(0.0, 1.0)
        };
        let (x0, x1) = span(cx, r_px, w);
        let (y0, y1) = span(cy, r_px, h);
        for y in y0..y1 {
            let dy = (y as f32 + 0.5 - cy) * inv_r;
            let row = y * w;
            for x in x0..x1 {
                let dx = (x as f32 + 0.5 - cx) * inv_r;
                let d2 = dx * dx + dy * dy;
                if d2 > 1.0 {
                    continue;
                }
                let nz = (1.0 - d2).sqrt();
                let depth = d + nz * r_world;
                let idx = row + x;
                if depth <= canvas.z[idx] {
                    continue;
                }
                canvas.z[idx] = depth;
                canvas.particle[idx] = true;
                canvas.body[idx] = body;
                let (f, spec) = self.lighting.shade([dx, -dy, nz], lit);
                let f = f * cue;
                canvas.rgb[idx] = base.map(|c| c * f + spec);
            }
        }
    }
}

/// The faint domain outline (box edges in 3D, the rectangle in 2D), drawn over the
/// particles where it is in front of them.
pub(super) fn draw_domain_outline(
    canvas: &mut Canvas,
    cam: &Camera,
    lo: V3,
    hi: V3,
    dim2: bool,
    eps: f32,
) {
    let cs = corners(lo, hi);
    let edges: &[(usize, usize)] = if dim2 {
        &[(0, 1), (1, 3), (3, 2), (2, 0)]
    } else {
        &[
            (0, 1),
            (2, 3),
            (4, 5),
            (6, 7),
            (0, 2),
            (1, 3),
            (4, 6),
            (5, 7),
            (0, 4),
            (1, 5),
            (2, 6),
            (3, 7),
        ]
    };
    for &(a, b) in edges {
        canvas.line(
            cam.project(cs[a]),
            cam.project(cs[b]),
            OUTLINE.0,
            OUTLINE.1,
            eps,
        );
    }
}

/// A "nice" grid spacing (1, 2 or 5 times a power of ten metres) giving about ten cells
/// across `extent` metres.
fn grid_spacing(extent: f32) -> f32 {
    let raw = (extent / 10.0).max(1e-12);
    let pow = 10f32.powf(raw.log10().floor());
    let m = raw / pow;
    pow * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

/// Grid line intensity (0..1) at coordinate `v` with spacing `g` and pixel footprint `fp`.
#[inline(always)]
fn grid_line(v: f32, g: f32, fp: f32) -> f32 {
    let f = (v / g).rem_euclid(1.0);
    let dist = f.min(1.0 - f) * g;
    (1.0 - dist / fp.max(1e-12)).clamp(0.0, 1.0)
}

/// Fills the floor plane `y = lo.y` (3D) with a lit, shadowed grey and a faint metric grid,
/// writing its depth so particles are z-tested against it.
pub(super) fn draw_floor(
    canvas: &mut Canvas,
    cam: &Camera,
    (lo, hi): (V3, V3),
    light_world: V3,
    shadow: Option<&ShadowMap>,
    radius: f32,
) {
    let c = cam.centre;
    let (r, u, t) = (cam.right, cam.up, cam.toward);
    if t[1].abs() < 1e-6 {
        return;
    }
    // World point on the floor under screen offset (sx, sy) metres from the centre.
    let floor_point = |sx: f32, sy: f32| -> (V3, f32) {
        let depth = (lo[1] - c[1] - sx * r[1] - sy * u[1]) / t[1];
        (
            [
                c[0] + sx * r[0] + sy * u[0] + depth * t[0],
                lo[1],
                c[2] + sx * r[2] + sy * u[2] + depth * t[2],
            ],
            depth,
        )
    };
    let inv = 1.0 / cam.scale;
    // Pixel footprint on the floor along x and z (the mapping is affine).
    let (p00, _) = floor_point(0.0, 0.0);
    let (p10, _) = floor_point(inv, 0.0);
    let (p01, _) = floor_point(0.0, inv);
    let fpx = (p10[0] - p00[0]).abs() + (p01[0] - p00[0]).abs();
    let fpz = (p10[2] - p00[2]).abs() + (p01[2] - p00[2]).abs();
    let g = grid_spacing((hi[0] - lo[0]).max(hi[2] - lo[2]));

    let (mut xa, mut xb, mut ya, mut yb) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for k in 0..4 {
        let q = [
            if k & 1 == 0 { lo[0] } else { hi[0] },
            lo[1],
            if k & 2 == 0 { lo[2] } else { hi[2] },
        ];
        let (px, py, _) = cam.project(q);
        xa = xa.min(px);
        xb = xb.max(px);
        ya = ya.min(py);
        yb = yb.max(py);
    }
    let x0 = xa.floor().max(0.0) as usize;
    let x1 = (xb.ceil().max(0.0) as usize).min(canvas.w);
    let y0 = ya.floor().max(0.0) as usize;
    let y1 = (yb.ceil().max(0.0) as usize).min(canvas.h);
    let lambert = light_world[1].max(0.0);
    let bias = 0.05 * radius + 1e-6;
    for y in y0..y1 {
        let sy = (cam.oy - (y as f32 + 0.5)) * inv;
        for x in x0..x1 {
            let sx = (x as f32 + 0.5 - cam.ox) * inv;
            let (p, depth) = floor_point(sx, sy);
            if p[0] < lo[0] || p[0] > hi[0] || p[2] < lo[2] || p[2] > hi[2] {
                continue;
            }
            let lit = shadow.map_or(1.0, |s| s.lit(p, bias));
            let line = grid_line(p[0] - lo[0], g, fpx).max(grid_line(p[2] - lo[2], g, fpz));
            let f = 0.55 + 0.45 * lambert * lit;
            let idx = y * canvas.w + x;
            canvas.rgb[idx] = std::array::from_fn(|k| (FLOOR[k] + (GRID[k] - FLOOR[k]) * line) * f);
            canvas.z[idx] = depth;
        }
    }
}

/// Fills the 2D domain rectangle with the floor colour and a faint metric grid (no depth).
pub(super) fn draw_domain_2d(canvas: &mut Canvas, cam: &Camera, lo: V3, hi: V3) {
    let (ax, ay, _) = cam.project([lo[0], hi[1], 0.0]);
    let (bx, by, _) = cam.project([hi[0], lo[1], 0.0]);
    let x0 = ax.round().max(0.0) as usize;
    let x1 = (bx.round().max(0.0) as usize).min(canvas.w);
    let y0 = ay.round().max(0.0) as usize;
    let y1 = (by.round().max(0.0) as usize).min(canvas.h);
    let g = grid_spacing((hi[0] - lo[0]).max(hi[1] - lo[1]));
    let fp = 1.0 / cam.scale;
    for y in y0..y1 {
        let wy = (cam.oy - (y as f32 + 0.5)) * fp + cam.centre[1];
        let ly = grid_line(wy - lo[1], g, fp);
        for x in x0..x1 {
            let wx = (x as f32 + 0.5 - cam.ox) * fp + cam.centre[0];
            let line = grid_line(wx - lo[0], g, fp).max(ly);
            let idx = y * canvas.w + x;
            canvas.rgb[idx] =
                std::array::from_fn(|k| (FLOOR[k] + (GRID[k] - FLOOR[k]) * line) * 0.62);
        }
    }
}

/// World depth gap that marks a silhouette for particles of world radius `radius`.
pub(super) fn silhouette_gap(radius: f32) -> f32 {
    SILHOUETTE_GAP_RADII * radius
}
