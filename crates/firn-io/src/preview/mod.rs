//! Shaded PNG previews of particle clouds that a person can look at while a run progresses,
//! plus PNG encoding, contact sheets and animations.
//!
//! 3D: an oblique orthographic camera looks down at the framed box from the front-right-above
//! (yaw 30 deg, pitch 25 deg; world **y is up**, x to the right, +z towards the viewer).
//! Particles are z-buffered sphere splats with Lambert + hemispherical ambient + a small
//! specular term, lit by one directional key light that casts soft shadows (an orthographic
//! shadow map) on the particles, the colliders and a light floor plane at `bounds_min.y` with
//! a faint metric grid. The key light comes from behind the viewer, raised, and moved to the
//! side on which the material lies relative to the colliders (`key_light` in `camera.rs`), so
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
//! Rendering is single-threaded and deterministic (same inputs, same bytes). A scene can also
//! be rendered in parts that never meet, one per rank of a distributed run, and joined into
//! the same bytes: [`PreviewRender`] is the render's phases, which [`render_preview`] runs
//! on the whole scene; parts add up their [`PointSum`]s, join their shadow maps by a
//! texel-wise maximum and send their covered pixels to one canvas
//! ([`PreviewCanvas::composite`]).
//!
//! Files: `camera` (projection, key light), `render` (the phases of a render), `shade`
//! (splats, shadows, floor, outlines), `composite` (joining parts' canvases), `colour` (body
//! colours, colour map, legend), `text` (bitmap-font labels, frame stamp), `sheet` (contact
//! sheet, animation), `image` and `png_io` (the image type and PNG files).

mod camera;
mod colour;
mod composite;
mod image;
mod png_io;
mod render;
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

pub use camera::PointSum;
pub use render::PreviewRender;
pub use shade::Canvas as PreviewCanvas;

use camera::sanitize_bounds;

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

impl PreviewSettings {
    /// The box to frame, ordered and repaired (finite, no zero-size axis; z flat in 2D).
    fn framing(&self) -> ([f32; 3], [f32; 3]) {
        sanitize_bounds(self.bounds_min, self.bounds_max, self.dim == 2)
    }
}

/// What a preview draws: the material's particles, each in its own colour, and points on
/// the colliders' surfaces, drawn in [`COLLIDER_COLOUR`].
#[derive(Debug, Clone, Copy)]
pub struct PreviewScene<'a> {
    /// Particle positions (m); non-finite ones are skipped.
    pub positions: &'a [[f32; 3]],
    /// Colour of each particle; particles beyond its length are drawn light grey.
    pub colours: &'a [[u8; 3]],
    /// Body of each particle (its index among the scene's bodies), which orders fragments of
    /// equal depth when parts rendered apart are joined ([`PreviewCanvas::composite`]); a
    /// whole render does not depend on it. Particles beyond its length count as body 0.
    pub bodies: &'a [u32],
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
/// the module docs for the camera and lighting, and [`PreviewRender`] for the phases, which
/// a scene rendered in parts shares.
pub fn render_preview(settings: &PreviewSettings, scene: &PreviewScene<'_>) -> Rgb8Image {
    let render = PreviewRender::prepare(settings, scene, PointSum::of(settings, scene.positions));
    let mut canvas = render.canvas();
    render.splat_particles(&mut canvas, scene);
    render.finish(canvas, scene.colliders)
}
