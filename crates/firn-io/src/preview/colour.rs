//! Colours of previews: distinct colours for bodies (the categorical Tableau 10 scheme) and a
//! perceptual colour map (viridis) over a field's range, with its legend. The schemes come
//! from the `colorous` crate (d3-scale-chromatic's tables).

use super::image::Rgb8Image;
use super::text::{BACKING, GLYPH, INK, draw_text, text_scale, text_size};

/// Colour of particles whose field value is not finite.
const NOT_FINITE: [u8; 3] = [128, 128, 128];
/// Length of the legend's colour bar, in glyph cells.
const BAR_CELLS: i64 = 16;

/// The `k`-th colour of a categorical scheme of ten distinct colours (Tableau 10), repeating
/// after ten.
pub fn categorical(k: usize) -> [u8; 3] {
    let c = colorous::TABLEAU10[k % colorous::TABLEAU10.len()];
    [c.r, c.g, c.b]
}

/// The viridis colour map at `t` in 0..=1 (clamped): dark purple at 0, yellow at 1.
pub fn viridis(t: f32) -> [u8; 3] {
    let c = colorous::VIRIDIS.eval_continuous(f64::from(t));
    [c.r, c.g, c.b]
}

/// A field's values mapped onto viridis between `min` and `max`, with a legend naming the
/// field, its unit and the range.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourScale {
    /// Field name shown on the legend (`speed`, `J`, `damage`, ...).
    pub name: String,
    /// Unit shown on the legend (`m/s`); empty for a ratio or other dimensionless value.
    pub unit: String,
    /// Value at the colour map's dark end.
    pub min: f32,
    /// Value at the colour map's bright end.
    pub max: f32,
}

impl ColourScale {
    /// The scale spanning the finite `values` (0..1 when there are none).
    pub fn fit(name: &str, unit: &str, values: &[f32]) -> ColourScale {
        ColourScale::spanning(name, unit, ColourScale::finite_range(values))
    }

    /// The least and greatest of the finite `values` (`None` when there are none), with
    /// `-0.0` counted as `0.0`: the range of the whole is the least least and the greatest
    /// greatest of its parts', in any order.
    pub fn finite_range(values: &[f32]) -> Option<(f32, f32)> {
        let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
        for &v in values.iter().filter(|v| v.is_finite()) {
            // (+ 0.0 turns -0.0 into 0.0, which min and max could return either of.)
            min = min.min(v + 0.0);
            max = max.max(v + 0.0);
        }
        (min <= max).then_some((min, max))
    }

    /// The scale spanning `range` (from [`ColourScale::finite_range`]; 0..1 when `None`).
    pub fn spanning(name: &str, unit: &str, range: Option<(f32, f32)>) -> ColourScale {
        let (min, max) = range.unwrap_or((0.0, 1.0));
        ColourScale {
            name: name.to_string(),
            unit: unit.to_string(),
            min,
            max,
        }
    }

    /// The colour of value `v`: viridis at `(v - min) / (max - min)`, clamped; the middle of
    /// the map when the range is empty, grey when `v` is not finite.
    pub fn colour(&self, v: f32) -> [u8; 3] {
        if !v.is_finite() {
            return NOT_FINITE;
        }
        let span = self.max - self.min;
        let t = if span > 0.0 && span.is_finite() {
            (v - self.min) / span
        } else {
            0.5
        };
        viridis(t)
    }

    /// The legend's title: `speed (m/s)`, or the name alone without a unit.
    fn title(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} ({})", self.name, self.unit)
        }
    }

    /// Draws the legend in the image's bottom-right corner: the title, then the minimum, a
    /// colour bar from the map's dark end to its bright end, and the maximum.
    pub fn draw_legend(&self, img: &mut Rgb8Image) {
        let s = (text_scale(img.height) - 1).max(1);
        let (lo, hi) = (format_value(self.min), format_value(self.max));
        let title = self.title();
        let pad = 3 * s;
        let (lw, th) = text_size(&lo, s);
        let (hw, _) = text_size(&hi, s);
        let (tw, _) = text_size(&title, s);
        let bar = BAR_CELLS * GLYPH * s;
        let inner_w = (lw + bar + hw + 2 * pad).max(tw);
        let (w, h) = (inner_w + 2 * pad, 2 * th + 3 * pad);
        let (x0, y0) = (
            i64::from(img.width) - w - 2 * s,
            i64::from(img.height) - h - 2 * s,
        );
        img.fill_rect((x0, y0), (w, h), BACKING.0, BACKING.1);
        draw_text(img, (x0 + pad, y0 + pad), &title, s, INK);
        let row = y0 + 2 * pad + th;
        draw_text(img, (x0 + pad, row), &lo, s, INK);
        let bx = x0 + 2 * pad + lw;
        for i in 0..bar {
            let c = viridis(i as f32 / (bar - 1).max(1) as f32);
            for y in row..row + th {
                img.blend(bx + i, y, c, 1.0);
            }
        }
        draw_text(img, (bx + bar + pad, row), &hi, s, INK);
    }
}

/// A legend number: three significant decimals near 1, scientific far from it.
fn format_value(v: f32) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e4).contains(&a) {
        format!("{v:.2e}")
    } else if a < 10.0 {
        format!("{v:.3}")
    } else if a < 100.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.1}")
    }
}
