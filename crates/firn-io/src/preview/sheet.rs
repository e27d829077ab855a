//! Many previews at once: the contact sheet (tiles on a grid) and the animation (an APNG,
//! lossless, so colours stay exact).

use std::path::{Path, PathBuf};

use super::image::Rgb8Image;
use super::png_io::check_image;
use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

/// Tiles `images` left to right, top to bottom into a grid `columns` wide (at least 1, at
/// most `images.len()`); each cell is as large as the largest image, smaller images sit in
/// their cell's top-left corner on a black background. No images gives a 0 x 0 image.
pub fn contact_sheet(images: &[Rgb8Image], columns: u32) -> Rgb8Image {
    if images.is_empty() {
        return Rgb8Image::new(0, 0, [0; 3]);
    }
    let n = images.len() as u32;
    let cols = columns.clamp(1, n);
    let rows = n.div_ceil(cols);
    let tw = images.iter().map(|i| i.width).max().unwrap_or(0);
    let th = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut out = Rgb8Image::new(cols * tw, rows * th, [0; 3]);
    let out_row = out.width as usize * 3;
    for (k, img) in images.iter().enumerate() {
        let row_bytes = img.width as usize * 3;
        if img.pixels.len() < row_bytes * img.height as usize {
            continue;
        }
        let (cx, cy) = (k as u32 % cols, k as u32 / cols);
        for y in 0..img.height as usize {
            let dst = (cy as usize * th as usize + y) * out_row + cx as usize * tw as usize * 3;
            out.pixels[dst..dst + row_bytes]
                .copy_from_slice(&img.pixels[y * row_bytes..(y + 1) * row_bytes]);
        }
    }
    out
}

/// Encodes `count` frames as an animated PNG (APNG) shown at `fps` frames per second,
/// looping forever. `frame(k)` gives frame `k` and the file it came from (named in errors);
/// every frame must be as large as the first. Frames are loaded one at a time.
pub fn encode_animation(
    count: usize,
    fps: u16,
    mut frame: impl FnMut(usize) -> Result<(PathBuf, Rgb8Image)>,
) -> Result<Vec<u8>> {
    let err = |path: &Path, reason: String| IoError::Png {
        path: path.to_path_buf(),
        reason,
    };
    let memory = Path::new("<in-memory animation>");
    if count == 0 || fps == 0 {
        return Err(err(
            memory,
            format!("{count} frames at {fps} fps; an animation needs at least one frame and 1 fps"),
        ));
    }
    let frames = u32::try_from(count).map_err(|_| err(memory, format!("{count} frames")))?;
    let (first_path, first) = frame(0)?;
    check_image(&first_path, &first)?;
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, first.width, first.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let apng = |e: png::EncodingError| err(memory, e.to_string());
    enc.set_animated(frames, 0).map_err(apng)?;
    enc.set_frame_delay(1, fps).map_err(apng)?;
    let mut writer = enc.write_header().map_err(apng)?;
    writer
        .write_image_data(&first.pixels)
        .map_err(|e| err(&first_path, e.to_string()))?;
    for k in 1..count {
        let (path, img) = frame(k)?;
        check_image(&path, &img)?;
        if (img.width, img.height) != (first.width, first.height) {
            return Err(err(
                &path,
                format!(
                    "is {}x{}, but the animation's frames are {}x{} (as {})",
                    img.width,
                    img.height,
                    first.width,
                    first.height,
                    first_path.display()
                ),
            ));
        }
        writer
            .write_image_data(&img.pixels)
            .map_err(|e| err(&path, e.to_string()))?;
    }
    writer.finish().map_err(apng)?;
    Ok(out)
}

/// [`encode_animation`] written to `path` atomically (see [`write_atomic`]).
pub fn write_animation(
    path: &Path,
    count: usize,
    fps: u16,
    frame: impl FnMut(usize) -> Result<(PathBuf, Rgb8Image)>,
) -> Result<()> {
    let bytes = encode_animation(count, fps, frame)?;
    write_atomic(path, &bytes)
}
