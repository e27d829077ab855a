//! Text on previews: labels in the public-domain 8x8 bitmap font of the `font8x8` crate,
//! and the frame stamp (`frame 12  t = 0.250 s`) every preview and contact-sheet tile carries.

use font8x8::UnicodeFonts;

use super::image::Rgb8Image;
use super::png_io::PngText;

/// Glyph cell side (pixels at scale 1).
pub(super) const GLYPH: i64 = 8;
/// Text colour of labels and legends.
pub(super) const INK: [u8; 3] = [236, 238, 242];
/// Colour and opacity of the box behind a label or legend.
pub(super) const BACKING: ([u8; 3], f32) = ([12, 13, 16], 0.72);
/// Space around a label's text inside its box (pixels at scale 1).
const PAD: i64 = 3;
/// `tEXt` keyword of a preview's frame number.
const KEY_FRAME: &str = "firn-frame";
/// `tEXt` keyword of a preview's simulated time (seconds).
const KEY_TIME: &str = "firn-time";

/// Size (pixels) of `text` drawn at `scale`: one line, 8 x 8 cells.
pub(super) fn text_size(text: &str, scale: i64) -> (i64, i64) {
    (text.chars().count() as i64 * GLYPH * scale, GLYPH * scale)
}

/// Draws `text` with its top-left corner at (`x`, `y`), each font pixel `scale` pixels wide,
/// in `colour`; characters the font lacks are drawn as `?`, pixels off the image are skipped.
pub(super) fn draw_text(
    img: &mut Rgb8Image,
    (x, y): (i64, i64),
    text: &str,
    scale: i64,
    colour: [u8; 3],
) {
    for (k, ch) in text.chars().enumerate() {
        let glyph = font8x8::BASIC_FONTS
            .get(ch)
            .or_else(|| font8x8::BASIC_FONTS.get('?'))
            .unwrap_or([0; 8]);
        let gx = x + k as i64 * GLYPH * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..GLYPH {
                if bits & (1 << col) != 0 {
                    let (px, py) = (gx + col * scale, y + row as i64 * scale);
                    for dy in 0..scale {
                        for dx in 0..scale {
                            img.blend(px + dx, py + dy, colour, 1.0);
                        }
                    }
                }
            }
        }
    }
}

/// Draws `text` on a dark translucent box whose top-left corner is at (`x`, `y`); returns
/// the box's size.
pub(super) fn draw_label(
    img: &mut Rgb8Image,
    (x, y): (i64, i64),
    text: &str,
    scale: i64,
) -> (i64, i64) {
    let (tw, th) = text_size(text, scale);
    let pad = PAD * scale.min(2);
    let size = (tw + 2 * pad, th + 2 * pad);
    img.fill_rect((x, y), size, BACKING.0, BACKING.1);
    draw_text(img, (x + pad, y + pad), text, scale, INK);
    size
}

/// The text scale that reads well on an image `height` pixels high: 1 below 360 pixels,
/// 2 up to 1079, then one more per 540.
pub(super) fn text_scale(height: u32) -> i64 {
    if height < 360 {
        1
    } else {
        1 + i64::from(height) / 540 + i64::from(height < 540)
    }
}

/// Which frame a preview shows and at what simulated time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameStamp {
    /// Frame number (0 is the initial state).
    pub frame: u32,
    /// Simulated time (s); `None` when unknown (the tile of a preview that does not record it).
    pub time: Option<f64>,
}

impl FrameStamp {
    /// The stamp's text, `frame 12  t = 0.250 s` (or `frame 12` without a time).
    pub fn label(&self) -> String {
        match self.time {
            Some(t) => format!("frame {}  t = {t:.3} s", self.frame),
            None => format!("frame {}", self.frame),
        }
    }

    /// Draws the stamp in the image's top-left corner, scaled to the image's height.
    pub fn draw(&self, img: &mut Rgb8Image) {
        let scale = text_scale(img.height);
        draw_label(img, (scale * 2, scale * 2), &self.label(), scale);
    }

    /// The PNG `tEXt` chunks that record the stamp in a preview file.
    pub fn to_png_text(&self) -> Vec<PngText> {
        let mut text = vec![(KEY_FRAME.to_string(), self.frame.to_string())];
        if let Some(t) = self.time {
            text.push((KEY_TIME.to_string(), format!("{t:e}")));
        }
        text
    }

    /// The stamp recorded by [`FrameStamp::to_png_text`], if the chunks hold a frame number.
    pub fn from_png_text(text: &[PngText]) -> Option<FrameStamp> {
        let get = |key: &str| text.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        let frame = get(KEY_FRAME)?.parse().ok()?;
        let time = get(KEY_TIME).and_then(|v| v.parse().ok());
        Some(FrameStamp { frame, time })
    }
}
