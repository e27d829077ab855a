//! The single error type of firn-io; every message names the file involved, or for the
//! particle-to-volume rasteriser the input that is wrong.

use std::path::PathBuf;

/// An output/input failure; the `Display` message names the file path involved (or, for
/// [`IoError::InvalidParticles`], the offending input).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// Creating, writing, syncing or renaming a file failed.
    #[error("failed to write {}: {source}", path.display())]
    Write {
        /// The destination file (not the temporary sibling).
        path: PathBuf,
        /// The underlying OS error.
        source: std::io::Error,
    },
    /// Opening or reading a file failed.
    #[error("failed to read {}: {source}", path.display())]
    Read {
        /// The file that could not be read.
        path: PathBuf,
        /// The underlying OS error.
        source: std::io::Error,
    },
    /// PNG encoding or decoding failed (bad image dimensions, a file that is no PNG, an
    /// encoder error, frames of an animation that differ in size).
    #[error("PNG {}: {reason}", path.display())]
    Png {
        /// The destination file, or `<in-memory>` for [`crate::encode_png`].
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A PLY file given to the reader is malformed or uses an unsupported feature.
    #[error("malformed PLY file {}: {reason}", path.display())]
    Ply {
        /// The file being read.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The data handed to a writer is inconsistent (e.g. PLY column lengths differ).
    #[error("invalid data for {}: {reason}", path.display())]
    InvalidData {
        /// The file that was to be written (nothing was written).
        path: PathBuf,
        /// What is inconsistent.
        reason: String,
    },
    /// Particle data or settings handed to the volume rasteriser are inconsistent.
    #[error("invalid particles for volume rasterisation: {reason}")]
    InvalidParticles {
        /// What is wrong (which array, which particle, which setting).
        reason: String,
    },
    /// A part of a volume built in parts (see [`crate::volume_part`]) is malformed or
    /// overlaps another part.
    #[error("malformed volume part: {reason}")]
    MalformedPart {
        /// What is wrong with it.
        reason: String,
    },
    /// The fragments of a preview rendered in parts (see [`crate::PreviewCanvas::composite`])
    /// are malformed.
    #[error("malformed preview part: {reason}")]
    MalformedPreviewPart {
        /// What is wrong with them.
        reason: String,
    },
}

/// Result alias used throughout firn-io.
pub type Result<T> = std::result::Result<T, IoError>;
