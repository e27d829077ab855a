//! Shaded PNG previews of particle clouds that a person can look at while a run progresses,
//! plus PNG encoding, contact sheets and animations.
//!
//! 3D: an oblique orthographic camera looks down at the framed box from the front-right-above
//! (yaw 30 deg, pitch 25 deg; world **y is up**, x to the right, +z towards the viewer).
//! Particles are z-buffered sphere splats with Lambert + hemispherical ambient + a small
//! specular term, lit by one directional key light that casts soft shadows (an orthographic
//! shadow map) on the particles, the colliders and a light floor plane at `bounds_min.y` with
//! a faint metric grid. The key light comes from behind the viewer, raised, and moved to the
//! side on which the material lies relative to the colliders ([`camera`]'s `key_light`), so
//! the faces that material strikes are lit and shadows fall behind what casts them. Every
//! piece's silhouette against what lies behind it is darkened (3D), so fragments of one body
//! read as separate pieces. The domain box is outlined faintly and the background is a dark grey
//! gradient.
//!
//! 2D: an orthographic x-y view with y up; particles are shaded discs on a faint domain
//! rectangle with the same grid.
//!
//! Overlays drawn after the render: the frame stamp ([`FrameStamp`], top left) and the legend
//! of a field's colour map ([`ColourScale`], bottom right).
//!
//! Rendering is single-threaded and deterministic (same inputs, same bytes).
//!
//! Files: `camera` (projection, key light), `shade` (splats, shadows, floor, outlines),
//! `colour` (body colours, colour map, legend), `text` (bitmap-font labels, frame stamp),
//! `sheet` (contact sheet, animation), `image` and `png_io` (the image type and PNG files).

mod camera;
mod colour;
mod image;
mod png_io;
mod shade;
mod sheet;
mod text;

#[cfg(test)]
mod tests;

pub use colour::{ColourScale, categorical, viridis};
pub use image::Rgb8Image;
pub use png_io::{
    PngText, encode_png, read_png, read_png_with_text, write_png, write_png_with_text,
};
pub use sheet::{contact_sheet, encode_animation, write_animation};
pub use text::FrameStamp;

use camera::{Camera, corners, dot, finite, sanitize_bounds, sub};
use shade::{Canvas, Lighting, ShadowMap, Splatter, silhouette_gap};

/// Camera / framing for previews: the world-space box to frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewSettings {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Minimum corner of the box to frame (metres); in 3D its y is the floor height.
    pub bounds_min: [f32; 3],
    /// Maximum corner of the box to frame (metres).
    pub bounds_max: [f32; 3],
    /// Spatial dimension: 2 renders the x-y plane (z ignored), anything else renders 3D.
    pub dim: usize,
}

/// What a preview draws: the material's particles, each in its own colour, and points on
/// the colliders' surfaces, drawn in [`COLLIDER_COLOUR`].
#[derive(Debug, Clone, Copy)]
pub struct PreviewScene<'a> {
    /// Particle positions (m); non-finite ones are skipped.
    pub positions: &'a [[f32; 3]],
    /// Colour of each particle; particles beyond its length are drawn light grey.
    pub colours: &'a [[u8; 3]],
    /// Points on collider surfaces (m).
    pub colliders: &'a [[f32; 3]],
    /// World radius of particles and collider points (m), drawn at least 1 pixel wide.
    pub radius: f32,
}

/// Colour of collider points.
pub const COLLIDER_COLOUR: [u8; 3] = [128, 132, 140];
/// Colour of particles that [`PreviewScene::colours`] does not cover.
const UNCOLOURED: [u8; 3] = [200, 200, 200];

/// Renders particles as shaded sphere splats (3D) or discs (2D) into a preview image; see
/// the module docs for the camera and lighting.
pub fn render_preview(settings: &PreviewSettings, scene: &PreviewScene<'_>) -> Rgb8Image {
    let (w, h) = (settings.width as usize, settings.height as usize);
    let mut canvas = Canvas::new(w, h);
    if w == 0 || h == 0 {
        return canvas.into_image();
    }
    let dim2 = settings.dim == 2;
    let (lo, hi) = sanitize_bounds(settings.bounds_min, settings.bounds_max, dim2);
    let radius = if scene.radius.is_finite() {
        scene.radius.abs()
    } else {
        0.0
    };
    let cam = Camera::view(dim2, lo, hi, w as f32, h as f32);
    let light_world = cam.key_light(dim2, scene.positions, scene.colliders);
    let lighting = Lighting::new(&cam, light_world);

    let (mut dmin, mut dmax) = (f32::MAX, f32::MIN);
    for c in corners(lo, hi) {
        let d = dot(sub(c, cam.centre), cam.toward);
        dmin = dmin.min(d - radius);
        dmax = dmax.max(d + radius);
    }
    let shadow = (!dim2).then(|| {
        ShadowMap::build(
            light_world,
            lo,
            hi,
            &[scene.positions, scene.colliders],
            radius,
        )
    });
    if dim2 {
        shade::draw_domain_2d(&mut canvas, &cam, lo, hi);
    } else {
        shade::draw_floor(
            &mut canvas,
            &cam,
            (lo, hi),
            light_world,
            shadow.as_ref(),
            radius,
        );
    }
    let splatter = Splatter {
        cam: &cam,
        lighting: &lighting,
        shadow: shadow.as_ref(),
        dim2,
        depth_range: (dmin, dmax),
        radius,
    };
    let flat = |p: [f32; 3]| if dim2 { [p[0], p[1], 0.0] } else { p };
    for (i, &p) in scene.positions.iter().enumerate() {
        if finite(p) {
            let colour = scene.colours.get(i).copied().unwrap_or(UNCOLOURED);
            splatter.splat(&mut canvas, flat(p), colour);
        }
    }
    for &p in scene.colliders.iter().filter(|p| finite(**p)) {
        splatter.splat(&mut canvas, flat(p), COLLIDER_COLOUR);
    }
    if !dim2 {
        // (In 2D every disc lies in one plane: outlines would only speckle the gaps.)
        let r_world = splatter.radius_px(&canvas) / cam.scale;
        canvas.outline_silhouettes(silhouette_gap(r_world));
    }
    let eps = 1e-4 * (dmax - dmin).max(1e-9);
    shade::draw_domain_outline(&mut canvas, &cam, lo, hi, dim2, eps);
    canvas.into_image()
}
