//! What can go wrong in a study, one variant per operation.

use std::path::PathBuf;

/// The error of running a study or writing its outputs.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// No study has this name.
    #[error("unknown study `{0}`; known: {known}", known = crate::study_names().join(", "))]
    UnknownStudy(String),
    /// A point's simulation could not be set up or failed.
    #[error("{problem} at {settings}: {source}")]
    Point {
        /// The problem the point runs.
        problem: String,
        /// The point's settings, in words.
        settings: String,
        /// What failed (boxed: a simulation error is large).
        source: Box<firn_validate::ValidateError>,
    },
    /// The output directory could not be created.
    #[error("cannot create the output directory {}: {source}", path.display())]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The points could not be written as CSV.
    #[error("cannot write the points as CSV for {}: {source}", path.display())]
    Csv {
        /// The CSV file.
        path: PathBuf,
        /// The CSV writer's error.
        source: csv::Error,
    },
    /// A `points.csv` could not be read back.
    #[error("{}:{line}: {reason}", path.display())]
    CsvRead {
        /// The CSV file.
        path: PathBuf,
        /// The line (1 is the header).
        line: u64,
        /// What is wrong with it.
        reason: String,
    },
    /// A study's points could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The points or the summary could not be written or read as JSON.
    #[error("JSON of {}: {source}", path.display())]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// The serialiser's error.
        source: serde_json::Error,
    },
    /// The font for the charts' text could not be read or is not a TrueType font.
    #[error("cannot use the chart font {}: {reason} (Debian: apt-get install fonts-dejavu-core)", path.display())]
    Font {
        /// The font file.
        path: PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// A chart could not be drawn.
    #[error("cannot draw the chart {}: {reason}", path.display())]
    Chart {
        /// The chart's file.
        path: PathBuf,
        /// The plotting library's error.
        reason: String,
    },
    /// A tolerance that is not a positive number.
    #[error("the tolerance must be a positive fraction (2% or 0.02), not {0}")]
    Tolerance(f64),
    /// The study has no point of a problem.
    #[error("the study has no measured point of `{0}`")]
    NoEvidence(String),
    /// No point of the study meets the tolerance.
    #[error(
        "no setting the study measured meets {tolerance} on {problem}: the best is {best:.3e} \
         ({settings}, {cells} cells); loosen the tolerance, or run `firn study pareto` with finer \
         settings"
    )]
    Unreachable {
        /// The problem.
        problem: String,
        /// The tolerance asked for.
        tolerance: f64,
        /// The smallest error measured.
        best: f64,
        /// Its settings.
        settings: String,
        /// Its cells across the length scale.
        cells: f64,
    },
    /// An output file could not be written.
    #[error(transparent)]
    Write(#[from] firn_io::IoError),
}
