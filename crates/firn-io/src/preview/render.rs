//! The phases of a render, which a whole scene ([`super::render_preview`]) and the parts of a
//! scene rendered apart (one part per rank of a distributed run) share:
//!
//! 1. [`PreviewRender::prepare`]: the camera, the key light (from the material's
//!    [`PointSum`], which parts add up exactly) and the shadow map of the part's particles and
//!    the colliders (parts join their maps by [`PreviewRender::shadow_heights_mut`], a
//!    texel-wise maximum).
//! 2. [`PreviewRender::canvas`] and [`PreviewRender::splat_particles`]: the background and
//!    floor, then the particles in file order.
//! 3. [`PreviewRender::finish`]: the collider points, the silhouettes and the domain outline
//!    (after the other parts' particles are in, [`Canvas::composite`]).

use super::camera::{Camera, PointSum, V3, corners, dot, finite, sub};
use super::shade::{self, Canvas, Lighting, ShadowMap, Splatter, silhouette_gap};
use super::{COLLIDER_COLOUR, PreviewScene, PreviewSettings, Rgb8Image, UNCOLOURED};

/// Body tag of collider points: they are drawn after every part is in, so it orders nothing.
const COLLIDER_BODY: u32 = u32::MAX;

/// One render's camera, light and shadows (its first phase).
pub struct PreviewRender {
    w: usize,
    h: usize,
    dim2: bool,
    /// The framing box, repaired.
    lo: V3,
    hi: V3,
    /// World radius of particles and collider points.
    radius: f32,
    cam: Camera,
    light_world: V3,
    lighting: Lighting,
    /// The shadow map (3D, and only when there are pixels to draw).
    shadow: Option<ShadowMap>,
    /// Depth range of the box (nearest, farthest towards the viewer) for the depth cue.
    depth_range: (f32, f32),
}

impl PreviewRender {
    /// The camera of `settings`, the key light placed from `material` (the [`PointSum`] of
    /// the whole scene's particles; `scene.positions` may be a part of them) and the shadow
    /// map of `scene`'s particles and colliders.
    pub fn prepare(
        settings: &PreviewSettings,
        scene: &PreviewScene<'_>,
        material: PointSum,
    ) -> Self {
        let (w, h) = (settings.width as usize, settings.height as usize);
        let dim2 = settings.dim == 2;
        let (lo, hi) = settings.framing();
        let radius = if scene.radius.is_finite() {
            scene.radius.abs()
        } else {
            0.0
        };
        let cam = Camera::view(dim2, lo, hi, w as f32, h as f32);
        let colliders = PointSum::in_box(lo, hi, scene.colliders);
        let light_world = cam.key_light(dim2, (lo, hi), material, colliders);
        let lighting = Lighting::new(&cam, light_world);
        let (mut dmin, mut dmax) = (f32::MAX, f32::MIN);
        for c in corners(lo, hi) {
            let d = dot(sub(c, cam.centre), cam.toward);
            dmin = dmin.min(d - radius);
            dmax = dmax.max(d + radius);
        }
        let shadow = (!dim2 && w > 0 && h > 0).then(|| {
            ShadowMap::build(
                light_world,
                lo,
                hi,
                &[scene.positions, scene.colliders],
                radius,
            )
        });
        PreviewRender {
            w,
            h,
            dim2,
            lo,
            hi,
            radius,
            cam,
            light_world,
            lighting,
            shadow,
            depth_range: (dmin, dmax),
        }
    }

    /// The shadow map's heights (empty in 2D): a part's map becomes the whole scene's when
    /// every part sets each texel to its maximum over the parts (exact, in any order).
    pub fn shadow_heights_mut(&mut self) -> &mut [f32] {
        self.shadow.as_mut().map_or(&mut [], ShadowMap::heights_mut)
    }

    fn splatter(&self) -> Splatter<'_> {
        Splatter {
            cam: &self.cam,
            lighting: &self.lighting,
            shadow: self.shadow.as_ref(),
            dim2: self.dim2,
            depth_range: self.depth_range,
            radius: self.radius,
        }
    }

    /// A canvas of the background and the lit, shadowed floor (3D) or the domain (2D).
    pub fn canvas(&self) -> Canvas {
        let mut canvas = Canvas::new(self.w, self.h);
        if canvas.is_empty() {
            return canvas;
        }
        if self.dim2 {
            shade::draw_domain_2d(&mut canvas, &self.cam, self.lo, self.hi);
        } else {
            shade::draw_floor(
                &mut canvas,
                &self.cam,
                (self.lo, self.hi),
                self.light_world,
                self.shadow.as_ref(),
                self.radius,
            );
        }
        canvas
    }

    /// Splats `scene`'s particles into `canvas` in their order, each tagged with its body.
    pub fn splat_particles(&self, canvas: &mut Canvas, scene: &PreviewScene<'_>) {
        if canvas.is_empty() {
            return;
        }
        let splatter = self.splatter();
        for (i, &p) in scene.positions.iter().enumerate() {
            if finite(p) {
                let colour = scene.colours.get(i).copied().unwrap_or(UNCOLOURED);
                let body = scene.bodies.get(i).copied().unwrap_or(0);
                splatter.splat(canvas, self.flat(p), colour, body);
            }
        }
    }

    /// The finished image: `colliders` drawn over the canvas's particles, the silhouettes
    /// darkened (3D) and the domain outlined.
    pub fn finish(&self, mut canvas: Canvas, colliders: &[V3]) -> Rgb8Image {
        if canvas.is_empty() {
            return canvas.into_image();
        }
        let splatter = self.splatter();
        for &p in colliders.iter().filter(|p| finite(**p)) {
            splatter.splat(&mut canvas, self.flat(p), COLLIDER_COLOUR, COLLIDER_BODY);
        }
        if !self.dim2 {
            // (In 2D every disc lies in one plane: outlines would only speckle the gaps.)
            let r_world = splatter.radius_px(&canvas) / self.cam.scale;
            canvas.outline_silhouettes(silhouette_gap(r_world));
        }
        let (dmin, dmax) = self.depth_range;
        let eps = 1e-4 * (dmax - dmin).max(1e-9);
        shade::draw_domain_outline(&mut canvas, &self.cam, self.lo, self.hi, self.dim2, eps);
        canvas.into_image()
    }

    /// `p` as drawn: in the x-y plane in 2D.
    fn flat(&self, p: V3) -> V3 {
        if self.dim2 { [p[0], p[1], 0.0] } else { p }
    }
}
