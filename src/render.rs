//! `firn render`: the previews of a run (`preview_NNNN.png`) as one contact sheet, or as an
//! animation (APNG) of every frame in order.

use firn_io::{FrameStamp, IoError, read_png, read_png_with_text, write_animation, write_png};
use std::path::{Path, PathBuf};

/// Why `firn render` wrote nothing.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A preview could not be read, or the output could not be written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The directory holds no previews.
    #[error("no preview_NNNN.png files in {}: run `firn run` with previews on first", dir.display())]
    NoPreviews {
        /// The directory searched.
        dir: PathBuf,
    },
    /// A frame between the first and the last preview has none.
    #[error(
        "{} is missing: an animation needs every frame from {first} to {last} (is the run still writing it, or was it deleted?)",
        path.display()
    )]
    MissingPreview {
        /// The preview that should be there.
        path: PathBuf,
        /// First frame with a preview.
        first: u32,
        /// Last frame with a preview.
        last: u32,
    },
}

/// Path of frame `frame`'s preview in `dir`.
fn preview_path(dir: &Path, frame: u32) -> PathBuf {
    dir.join(format!("preview_{frame:04}.png"))
}

/// The previews in `dir` (`preview_` + digits + `.png`) with their frame numbers, in frame
/// order; at least one.
fn previews(dir: &Path) -> Result<Vec<(u32, PathBuf)>, RenderError> {
    let rd = std::fs::read_dir(dir).map_err(|source| IoError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<(u32, PathBuf)> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let digits = name.strip_prefix("preview_")?.strip_suffix(".png")?;
            let frame = digits
                .bytes()
                .all(|c| c.is_ascii_digit())
                .then(|| digits.parse().ok())??;
            Some((frame, p))
        })
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(RenderError::NoPreviews {
            dir: dir.to_path_buf(),
        });
    }
    Ok(found)
}

/// A contact sheet of up to `count` previews of the run in `dir`, evenly spaced from the first
/// frame to the last, each shrunk to `width` pixels and stamped with its frame number and time
/// (as the preview recorded them), `columns` per row; written atomically to `out`. Returns the
/// number of frames on the sheet.
pub fn render(
    dir: &Path,
    out: &Path,
    count: usize,
    columns: u32,
    width: u32,
) -> Result<usize, RenderError> {
    let previews = previews(dir)?;
    let count = count.clamp(1, previews.len());
    // Evenly spaced picks that always include the first and the last frame.
    let picks = (0..count).map(|k| {
        let i = if count == 1 {
            previews.len() - 1
        } else {
            k * (previews.len() - 1) / (count - 1)
        };
        &previews[i]
    });
    let mut images = Vec::with_capacity(count);
    for (frame, path) in picks {
        let (img, text) = read_png_with_text(path)?;
        let mut tile = img.shrunk_to(width);
        FrameStamp::from_png_text(&text)
            .unwrap_or(FrameStamp {
                frame: *frame,
                time: None,
            })
            .draw(&mut tile);
        images.push(tile);
    }
    write_png(out, &firn_io::contact_sheet(&images, columns))?;
    Ok(images.len())
}

/// An animation of every preview of the run in `dir`, in frame order, at `fps` frames per
/// second, written atomically to `out` as an APNG (lossless, looping). A frame missing between
/// the first and the last preview is an error naming it. Returns the number of frames.
pub fn animate(dir: &Path, out: &Path, fps: u16) -> Result<usize, RenderError> {
    let previews = previews(dir)?;
    let (first, last) = (previews[0].0, previews[previews.len() - 1].0);
    for (k, frame) in (first..=last).enumerate() {
        if previews.get(k).is_none_or(|(f, _)| *f != frame) {
            return Err(RenderError::MissingPreview {
                path: preview_path(dir, frame),
                first,
                last,
            });
        }
    }
    write_animation(out, previews.len(), fps, |k| {
        let path = &previews[k].1;
        Ok((path.clone(), read_png(path)?))
    })?;
    Ok(previews.len())
}
