//! The charts of a study (x-y lines and markers, each axis linear or logarithmic), drawn with
//! plotters once as PNG and once as SVG.

use crate::StudyError;
use firn_math::KernelKind;
use firn_sim::Transfer;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The TrueType font of the charts' text (Debian's `fonts-dejavu-core`).
pub const FONT_PATH: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// The most distinct x values a log axis puts a tick at.
const MAX_KEY_TICKS: usize = 8;

/// Width and height of every chart (pixels).
const SIZE: (u32, u32) = (900, 620);

/// How an axis maps its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    /// Logarithmic: non-positive values are left out.
    Log,
    /// Linear.
    Linear,
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A line through the points in order of x, with a marker at each.
    Line,
    /// A line through the points in the order given, without markers (time histories).
    Path,
    /// Markers only (a scatter of points).
    Markers,
    /// Larger hollow markers over the others (marking a subset, such as a Pareto front).
    Rings,
}

/// One series of a chart: its points and its legend entry.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points; those with a non-finite coordinate, or a non-positive one on a
    /// logarithmic axis, are left out.
    pub points: Vec<(f64, f64)>,
    /// Line and marker colour.
    pub colour: RGBColor,
    /// How it is drawn.
    pub style: Style,
    /// Text written next to each point (empty: none); as many as `points` or none.
    pub labels: Vec<String>,
}

impl Series {
    /// A line with markers, unlabelled.
    pub fn line(label: String, points: Vec<(f64, f64)>, colour: RGBColor) -> Series {
        Series {
            label,
            points,
            colour,
            style: Style::Line,
            labels: Vec::new(),
        }
    }

    /// A path through the points in the order given, without markers, unlabelled.
    pub fn path(label: String, points: Vec<(f64, f64)>, colour: RGBColor) -> Series {
        Series {
            label,
            points,
            colour,
            style: Style::Path,
            labels: Vec::new(),
        }
    }
}

/// A chart.
pub struct Chart {
    /// File name without extension (`.png` and `.svg` are written).
    pub stem: String,
    /// Caption.
    pub title: String,
    /// X axis description, with its unit.
    pub x_desc: String,
    /// Y axis description, with its unit.
    pub y_desc: String,
    /// The x axis's scale.
    pub x_scale: Scale,
    /// The y axis's scale.
    pub y_scale: Scale,
    /// The series.
    pub series: Vec<Series>,
    /// Where the legend goes (the corner the lines leave free).
    pub legend: SeriesLabelPosition,
}

/// A colour per (kernel, transfer): blue, orange, green, purple for MLS, APIC, PIC, FLIP;
/// darker for cubic.
pub(crate) fn colour(kernel: KernelKind, transfer: Transfer) -> RGBColor {
    let base = match transfer {
        Transfer::Apic => (230, 120, 20),
        Transfer::Pic => (40, 160, 60),
        Transfer::Flip { .. } => (150, 60, 200),
        Transfer::Mls => (30, 100, 220),
    };
    match kernel {
        KernelKind::Quadratic => RGBColor(base.0, base.1, base.2),
        KernelKind::Cubic => RGBColor(base.0 / 2, base.1 / 2, base.2 / 2),
    }
}

/// Registers [`FONT_PATH`] as plotters' `sans-serif` once per process.
pub(crate) fn register_font() -> Result<(), StudyError> {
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

/// Whether `p` can be drawn on `chart`'s axes.
fn usable(chart: &Chart, p: &(f64, f64)) -> bool {
    let fits = |v: f64, scale| v.is_finite() && (scale == Scale::Linear || v > 0.0);
    fits(p.0, chart.x_scale) && fits(p.1, chart.y_scale)
}

/// The range of `values` widened on each side for `scale`: by the factor `pad` on a log axis,
/// by `pad - 1` of the span on a linear one.
fn range(values: impl Iterator<Item = f64>, scale: Scale, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    match scale {
        _ if lo > hi => 0.1..10.0,
        Scale::Log => lo / pad..hi * pad,
        Scale::Linear => {
            let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
            let m = 0.5 * (pad - 1.0) * span;
            lo - m..hi + m
        }
    }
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
            .flat_map(|s| s.points.iter().filter(|p| usable(chart, p)))
    };
    let xs = range(all().map(|p| p.0), chart.x_scale, 1.25);
    let ys = range(all().map(|p| p.1), chart.y_scale, 2.0);
    // X ticks of a log axis at the settings the study ran (dx = 1, 0.5, 0.25, ...; 1, 4, 9 ppc)
    // when there are few; decades otherwise (measured values such as wall times).
    let mut ticks: Vec<f64> = all().map(|p| p.0).collect();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    if ticks.len() > MAX_KEY_TICKS {
        let (lo, hi) = (
            xs.start.log10().floor() as i32,
            xs.end.log10().ceil() as i32,
        );
        ticks = (lo..=hi).map(|k| 10f64.powi(k)).collect();
    }
    let log_x = xs.clone().log_scale().with_key_points(ticks);
    let ys_linear = range(all().map(|p| p.1), chart.y_scale, 1.2);
    match (chart.x_scale, chart.y_scale) {
        (Scale::Log, Scale::Log) => plot(root, chart, log_x, ys.log_scale()),
        (Scale::Log, Scale::Linear) => plot(root, chart, log_x, ys_linear),
        (Scale::Linear, Scale::Log) => plot(root, chart, xs, ys.log_scale()),
        (Scale::Linear, Scale::Linear) => plot(root, chart, xs, ys_linear),
    }
}

/// A tick label: the shortest digits (through f32: 0.3, not 0.30000000000000004), or
/// scientific notation on a log axis spanning decades.
fn tick(v: f64, scale: Scale) -> String {
    match scale {
        Scale::Log if !(1e-2..1e4).contains(&v.abs()) => format!("{v:.0e}"),
        _ => format!("{}", v as f32),
    }
}

/// Draws `chart` on axes `x` and `y`.
fn plot<DB, X, Y>(
    root: &DrawingArea<DB, Shift>,
    chart: &Chart,
    x: X,
    y: Y,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut c = ChartBuilder::on(root)
        .caption(&chart.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)?;
    let (xs, ys) = (chart.x_scale, chart.y_scale);
    c.configure_mesh()
        .x_desc(&chart.x_desc)
        .y_desc(&chart.y_desc)
        .y_labels(12)
        .x_label_formatter(&|v| tick(*v, xs))
        .y_label_formatter(&|v| match ys {
            Scale::Log => format!("{v:.0e}"),
            Scale::Linear => tick(*v, ys),
        })
        .light_line_style(RGBColor(238, 238, 238))
        .label_style(("sans-serif", 15))
        .draw()?;
    for s in &chart.series {
        let colour = s.colour;
        let mut pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .copied()
            .filter(|p| usable(chart, p))
            .collect();
        if s.style == Style::Line {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        let legend = move |(x, y): (i32, i32)| -> DynElement<'static, DB, (i32, i32)> {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)).into_dyn()
        };
        let ring = move |(x, y): (i32, i32)| -> DynElement<'static, DB, (i32, i32)> {
            Circle::new((x + 10, y), 6, colour.stroke_width(2)).into_dyn()
        };
        let dot = move |(x, y): (i32, i32)| -> DynElement<'static, DB, (i32, i32)> {
            Circle::new((x + 10, y), 4, colour.filled()).into_dyn()
        };
        match s.style {
            Style::Line | Style::Path => {
                c.draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?
                    .label(&s.label)
                    .legend(legend);
                if s.style == Style::Line {
                    c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
                }
            }
            Style::Markers => {
                c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, colour.filled())))?
                    .label(&s.label)
                    .legend(dot);
            }
            Style::Rings => {
                c.draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 7, colour.stroke_width(2))),
                )?
                .label(&s.label)
                .legend(ring);
            }
        }
        let labelled = s
            .points
            .iter()
            .zip(&s.labels)
            .filter(|(p, _)| usable(chart, p));
        c.draw_series(labelled.map(|(&p, text)| {
            EmptyElement::at(p) + Text::new(text.clone(), (8, -14), ("sans-serif", 12))
        }))?;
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
