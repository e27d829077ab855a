//! Heatmaps: a table of values, one coloured cell per (row, column) with its value written in
//! it and a colour bar, drawn with plotters as PNG and SVG like the x-y charts.

use crate::StudyError;
use crate::chart::register_font;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// Width and height of every heatmap (pixels).
const SIZE: (u32, u32) = (1000, 560);
/// Left margin (row names), top (title, column names), right (colour bar), bottom (note).
const MARGIN: (i32, i32, i32, i32) = (110, 110, 130, 50);
/// Colour of a cell without a value.
const EMPTY: RGBColor = RGBColor(200, 200, 200);

/// A heatmap.
#[derive(Clone, Debug, PartialEq)]
pub struct Heatmap {
    /// File name without extension (`.png` and `.svg` are written).
    pub stem: String,
    /// Caption.
    pub title: String,
    /// The rows' names, top to bottom.
    pub rows: Vec<String>,
    /// The columns' names, left to right; a `/` splits a name onto two lines.
    pub columns: Vec<String>,
    /// `values[row][column]`: the cell's colour on the colour bar; `None` is drawn grey.
    pub values: Vec<Vec<Option<f64>>>,
    /// `texts[row][column]`: what is written in the cell.
    pub texts: Vec<Vec<String>>,
    /// What the colour bar shows, with its unit.
    pub value_desc: String,
    /// A line under the table (what grey cells and marks mean).
    pub note: String,
}

impl Heatmap {
    /// The range of the finite values (`0..1` when there are none, widened when flat).
    fn range(&self) -> (f64, f64) {
        let (lo, hi) = self
            .values
            .iter()
            .flatten()
            .flatten()
            .filter(|v| v.is_finite())
            .fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        match () {
            _ if lo > hi => (0.0, 1.0),
            _ if hi - lo < 1e-12 => (lo - 0.5, hi + 0.5),
            _ => (lo, hi),
        }
    }
}

/// The viridis colour of `t` in 0..=1.
fn colour(t: f64) -> RGBColor {
    let [r, g, b] = firn_io::viridis(t as f32);
    RGBColor(r, g, b)
}

/// Black or white, whichever reads on `c`.
fn ink_on(c: RGBColor) -> RGBColor {
    let luma = 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
    if luma > 140.0 { BLACK } else { WHITE }
}

/// Draws `h` on `root`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    h: &Heatmap,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (w, ht) = (SIZE.0 as i32, SIZE.1 as i32);
    let (left, top, right, bottom) = MARGIN;
    let centred = |size: u32| {
        ("sans-serif", size)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center))
    };
    root.draw(&Text::new(h.title.clone(), (w / 2, 24), centred(22)))?;
    let (ncol, nrow) = (h.columns.len().max(1) as i32, h.rows.len().max(1) as i32);
    let cw = (w - left - right) / ncol;
    let ch = (ht - top - bottom) / nrow;
    for (j, name) in h.columns.iter().enumerate() {
        let x = left + j as i32 * cw + cw / 2;
        for (k, line) in name.split('/').enumerate() {
            let y = top - 46 + 20 * k as i32;
            root.draw(&Text::new(line.to_string(), (x, y), centred(15)))?;
        }
    }
    let right_aligned = ("sans-serif", 16)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Right, VPos::Center));
    let (lo, hi) = h.range();
    for (i, name) in h.rows.iter().enumerate() {
        let y0 = top + i as i32 * ch;
        root.draw(&Text::new(
            name.clone(),
            (left - 10, y0 + ch / 2),
            right_aligned.clone(),
        ))?;
        for j in 0..h.columns.len() {
            let x0 = left + j as i32 * cw;
            let value = h.values.get(i).and_then(|r| r.get(j)).copied().flatten();
            let fill = value
                .filter(|v| v.is_finite())
                .map_or(EMPTY, |v| colour((v - lo) / (hi - lo)));
            root.draw(&Rectangle::new(
                [(x0 + 1, y0 + 1), (x0 + cw - 1, y0 + ch - 1)],
                fill.filled(),
            ))?;
            let text = h.texts.get(i).and_then(|r| r.get(j)).cloned();
            let style = ("sans-serif", 18)
                .into_font()
                .color(&ink_on(fill))
                .pos(Pos::new(HPos::Center, VPos::Center));
            root.draw(&Text::new(
                text.unwrap_or_default(),
                (x0 + cw / 2, y0 + ch / 2),
                style,
            ))?;
        }
    }
    // The colour bar: 100 bands from lo (bottom) to hi (top), five ticks.
    let (bx, by0, by1) = (w - right + 30, top, ht - bottom);
    let bands = 100;
    for k in 0..bands {
        let t = f64::from(k) / f64::from(bands);
        let ya = by1 - ((by1 - by0) as f64 * (t + 1.0 / f64::from(bands))).round() as i32;
        let yb = by1 - ((by1 - by0) as f64 * t).round() as i32;
        root.draw(&Rectangle::new(
            [(bx, ya), (bx + 24, yb)],
            colour(t + 0.5 / f64::from(bands)).filled(),
        ))?;
    }
    let tick_style = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for k in 0..=4 {
        let t = f64::from(k) / 4.0;
        let y = by1 - ((by1 - by0) as f64 * t).round() as i32;
        root.draw(&PathElement::new(vec![(bx + 24, y), (bx + 30, y)], BLACK))?;
        let v = lo + t * (hi - lo);
        root.draw(&Text::new(
            format!("{v:.2}"),
            (bx + 34, y),
            tick_style.clone(),
        ))?;
    }
    root.draw(&Text::new(
        h.value_desc.clone(),
        (bx + 12, top - 20),
        centred(14),
    ))?;
    root.draw(&Text::new(
        h.note.clone(),
        (left + (w - left - right) / 2, ht - bottom / 2),
        centred(14),
    ))?;
    root.present()
}

/// Writes `h` into `dir` as `STEM.png` and `STEM.svg` (each atomically); returns both paths.
pub fn write_heatmap(dir: &Path, h: &Heatmap) -> Result<[PathBuf; 2], StudyError> {
    register_font()?;
    let png = dir.join(format!("{}.png", h.stem));
    let svg = dir.join(format!("{}.svg", h.stem));
    let failed = |path: &Path, reason: String| StudyError::Chart {
        path: path.to_path_buf(),
        reason,
    };
    let mut image = firn_io::Rgb8Image::new(SIZE.0, SIZE.1, [255, 255, 255]);
    {
        let root = BitMapBackend::with_buffer(&mut image.pixels, SIZE).into_drawing_area();
        draw(&root, h).map_err(|e| failed(&png, e.to_string()))?;
    }
    firn_io::write_png(&png, &image)?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        draw(&root, h).map_err(|e| failed(&svg, e.to_string()))?;
    }
    firn_io::write_atomic(&svg, text.as_bytes())?;
    Ok([png, svg])
}
