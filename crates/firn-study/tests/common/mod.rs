//! What every study's test checks of its files: the CSV and JSON hold the same points, and
//! each chart decodes as PNG and SVG.

use firn_study::{Point, StudyOptions, StudyReport, read_points_csv, run_study, write_outputs};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Runs study `name`'s quick sweep on 2 threads, checking that progress counts every point
/// once and that its total never grows and ends exact (a study whose plan shrinks as it runs,
/// like the stability bisection, may start from an upper bound), and writes it into the test's
/// temporary directory.
pub fn run_quick(name: &str) -> (StudyReport, PathBuf) {
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a pool"),
    );
    let opts = StudyOptions { quick: true, pool };
    let (mut seen, mut last_total) = (0, usize::MAX);
    let report = run_study(name, &opts, &mut |p| {
        seen += 1;
        assert_eq!(p.done, seen);
        assert!(p.total >= p.done, "{} of {}", p.done, p.total);
        assert!(p.total <= last_total, "the total never grows");
        last_total = p.total;
    })
    .expect("the quick study runs");
    assert_eq!(seen, report.points.len());
    assert_eq!(last_total, seen, "the last point's total is exact");
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("study-{name}-quick"));
    write_outputs(&report, &dir).expect("the outputs are written");
    (report, dir)
}

/// `points.csv` and `points.json` in `dir` hold `report`'s points, to the bit.
pub fn assert_files_agree(report: &StudyReport, dir: &Path) {
    let path = dir.join("points.csv");
    let csv = std::fs::read(&path).expect("points.csv reads");
    let from_csv = read_points_csv(&csv, &path).expect("every CSV row is a point");
    let json = std::fs::read(dir.join("points.json")).expect("points.json reads");
    let from_json: Vec<Point> = serde_json::from_slice(&json).expect("points.json parses");
    assert_eq!(from_csv, from_json);
    assert_eq!(from_csv, report.points);
    assert!(
        from_csv
            .iter()
            .all(|p| p.particle_steps == p.particles * p.substeps)
    );
    // FLIP's fraction is a column of its own: set for FLIP runs, in [0, 1], absent otherwise.
    for p in &from_csv {
        let flip = p.transfer.starts_with("flip");
        assert_eq!(
            p.flip_alpha.is_some(),
            flip,
            "{}: {}",
            p.problem,
            p.settings()
        );
        assert!(p.flip_alpha.is_none_or(|a| (0.0..=1.0).contains(&a)));
    }
}

/// `STEM.png` in `dir` decodes to an x-y chart's 900 x 620 image that is not blank, and
/// `STEM.svg` is well-formed XML with an `svg` root; returns the SVG's texts.
pub fn decode_chart(dir: &Path, stem: &str) -> Vec<String> {
    decode_figure(dir, stem, (900, 620))
}

/// `STEM.png` in `dir` decodes to an image of `size` that is not blank, and `STEM.svg` is
/// well-formed XML with an `svg` root; returns the SVG's texts, trimmed.
pub fn decode_figure(dir: &Path, stem: &str, size: (u32, u32)) -> Vec<String> {
    let file = std::fs::File::open(dir.join(format!("{stem}.png"))).expect("the PNG opens");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut buf).expect("a PNG frame");
    assert_eq!((info.width, info.height), size, "{stem}");
    let pixels = &buf[..info.buffer_size()];
    assert!(pixels.iter().any(|&b| b < 128), "{stem}.png is blank");

    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).expect("the SVG reads");
    let mut reader = quick_xml::Reader::from_str(&svg);
    let (mut root, mut texts) = (None, Vec::new());
    loop {
        match reader.read_event().expect("the SVG is well-formed XML") {
            quick_xml::events::Event::Start(e) if root.is_none() => {
                root = Some(String::from_utf8_lossy(e.name().as_ref()).into_owned());
            }
            quick_xml::events::Event::Text(t) => {
                texts.push(t.unescape().expect("text").trim().to_string());
            }
            quick_xml::events::Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!(root.as_deref(), Some("svg"), "{stem}.svg");
    texts
}
