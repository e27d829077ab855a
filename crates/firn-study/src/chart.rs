//! Log-log charts of a study, drawn with plotters once as PNG and once as SVG.

use crate::StudyError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The TrueType font of the charts' text (Debian's `fonts-dejavu-core`).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Width and height of every chart (pixels).
const SIZE: (u32, u32) = (900, 620);

/// One line of a chart: its points and its legend entry.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points, joined in order of x; those with a non-positive or non-finite
    /// coordinate are left out.
    pub points: Vec<(f64, f64)>,
    /// Line and marker colour.
    pub colour: RGBColor,
}

/// A chart with logarithmic axes.
pub struct Chart {
    /// File name without extension (`.png` and `.svg` are written).
    pub stem: String,
    /// Caption.
    pub title: String,
    /// X axis description, with its unit.
    pub x_desc: String,
    /// Y axis description, with its unit.
    pub y_desc: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Where the legend goes (the corner the lines leave free).
    pub legend: SeriesLabelPosition,
}

/// Registers [`FONT_PATH`] as plotters' `sans-serif` once per process.
fn register_font() -> Result<(), StudyError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    let done = DONE.get_or_init(|| {
        let bytes = std::fs::read(FONT_PATH).map_err(|e| e.to_string())?;
        plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into()))
            .map_err(|_| "not a usable TrueType font".to_string())
    });
    done.clone().map_err(|reason| StudyError::Font {
        path: PathBuf::from(FONT_PATH),
        reason,
    })
}

fn usable(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite() && p.0 > 0.0 && p.1 > 0.0
}

/// The range of `values` widened by `pad` (a factor) on each side, for a log axis.
fn log_range(values: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return 0.1..10.0;
    }
    lo / pad..hi * pad
}

/// Draws `chart` on `root`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let all = || {
        chart
            .series
            .iter()
            .flat_map(|s| s.points.iter().filter(|p| usable(p)))
    };
    let xs = log_range(all().map(|p| p.0), 1.25);
    // X ticks at the settings the study ran (dx = 1, 0.5, 0.25, ...; 1, 4, 9, 16 ppc).
    let mut ticks: Vec<f64> = all().map(|p| p.0).collect();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    let ys = log_range(all().map(|p| p.1), 2.0);
    let mut c = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(xs.log_scale().with_key_points(ticks), ys.log_scale())?;
    c.configure_mesh()
        .x_desc(&chart.x_desc)
        .y_desc(&chart.y_desc)
        .y_labels(12)
        // Through f32: the shortest digits of a tick (0.3, not 0.30000000000000004).
        .x_label_formatter(&|x| format!("{}", *x as f32))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .light_line_style(RGBColor(238, 238, 238))
        .label_style(("sans-serif", 15))
        .draw()?;
    for s in &chart.series {
        let colour = s.colour;
        let mut pts: Vec<(f64, f64)> = s.points.iter().copied().filter(usable).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        c.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?
            .label(&s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
    }
    c.configure_series_labels()
        .position(chart.legend.clone())
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()
}

/// Writes `chart` into `dir` as `STEM.png` and `STEM.svg` (each atomically); returns both paths.
pub fn write_chart(dir: &Path, chart: &Chart) -> Result<[PathBuf; 2], StudyError> {
    register_font()?;
    let png = dir.join(format!("{}.png", chart.stem));
    let svg = dir.join(format!("{}.svg", chart.stem));
    let failed = |path: &Path, reason: String| StudyError::Chart {
        path: path.to_path_buf(),
        reason,
    };
    let mut image = firn_io::Rgb8Image::new(SIZE.0, SIZE.1, [255, 255, 255]);
    {
        let root = BitMapBackend::with_buffer(&mut image.pixels, SIZE).into_drawing_area();
        draw(&root, chart).map_err(|e| failed(&png, e.to_string()))?;
    }
    // Encoded by firn-io's PNG writer (plotters' own encoder would pull in the image crate).
    firn_io::write_png(&png, &image)?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        draw(&root, chart).map_err(|e| failed(&svg, e.to_string()))?;
    }
    firn_io::write_atomic(&svg, text.as_bytes())?;
    Ok([png, svg])
}
