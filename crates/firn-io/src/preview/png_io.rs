//! PNG reading and writing of [`Rgb8Image`]s, with optional `tEXt` metadata (a preview
//! records its frame number and simulated time this way, for `firn render`).

use std::path::{Path, PathBuf};

use super::image::Rgb8Image;
use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

/// A `tEXt` chunk: keyword and text (Latin-1; keywords 1..=79 characters).
pub type PngText = (String, String);

/// Reads an 8-bit RGB or RGBA PNG (alpha is dropped), e.g. a preview for a contact sheet.
pub fn read_png(path: &Path) -> Result<Rgb8Image> {
    read_png_with_text(path).map(|(img, _)| img)
}

/// [`read_png`], plus the file's uncompressed `tEXt` chunks before the image data.
pub fn read_png_with_text(path: &Path) -> Result<(Rgb8Image, Vec<PngText>)> {
    let err = |reason: String| IoError::Png {
        path: PathBuf::from(path),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|source| IoError::Read {
        path: PathBuf::from(path),
        source,
    })?;
    let dec = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = dec.read_info().map_err(|e| err(e.to_string()))?;
    let text = reader
        .info()
        .uncompressed_latin1_text
        .iter()
        .map(|t| (t.keyword.clone(), t.text.clone()))
        .collect();
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| err("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| err(e.to_string()))?;
    buf.truncate(info.buffer_size());
    let channels = match (info.color_type, info.bit_depth) {
        (png::ColorType::Rgb, png::BitDepth::Eight) => 3,
        (png::ColorType::Rgba, png::BitDepth::Eight) => 4,
        (c, d) => {
            return Err(err(format!(
                "{c:?} at {d:?} bits; 8-bit RGB or RGBA expected"
            )));
        }
    };
    let pixels = if channels == 3 {
        buf
    } else {
        buf.chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect()
    };
    let img = Rgb8Image {
        width: info.width,
        height: info.height,
        pixels,
    };
    Ok((img, text))
}

/// Encodes an image as an 8-bit RGB PNG file image.
///
/// Fails (with path `<in-memory>`) if the size is zero or `pixels` is not `width*height*3`.
pub fn encode_png(img: &Rgb8Image) -> Result<Vec<u8>> {
    encode_png_for(Path::new("<in-memory>"), img, &[])
}

/// Checks that `img` can be encoded: non-zero size, `width * height * 3` bytes.
pub(super) fn check_image(path: &Path, img: &Rgb8Image) -> Result<()> {
    let err = |reason: String| IoError::Png {
        path: PathBuf::from(path),
        reason,
    };
    let expected = img.width as usize * img.height as usize * 3;
    if img.width == 0 || img.height == 0 {
        return Err(err(format!(
            "image is {}x{}; PNG needs a non-zero size",
            img.width, img.height
        )));
    }
    if img.pixels.len() != expected {
        return Err(err(format!(
            "pixel buffer has {} bytes, expected {expected} for {}x{} RGB",
            img.pixels.len(),
            img.width,
            img.height
        )));
    }
    Ok(())
}

/// [`encode_png`] with `tEXt` chunks and errors attributed to `path`.
fn encode_png_for(path: &Path, img: &Rgb8Image, text: &[PngText]) -> Result<Vec<u8>> {
    let err = |reason: String| IoError::Png {
        path: PathBuf::from(path),
        reason,
    };
    check_image(path, img)?;
    let mut out = Vec::with_capacity(img.pixels.len() / 4 + 1024);
    let mut enc = png::Encoder::new(&mut out, img.width, img.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    for (keyword, value) in text {
        enc.add_text_chunk(keyword.clone(), value.clone())
            .map_err(|e| err(format!("text chunk {keyword:?}: {e}")))?;
    }
    let mut writer = enc.write_header().map_err(|e| err(e.to_string()))?;
    writer
        .write_image_data(&img.pixels)
        .map_err(|e| err(e.to_string()))?;
    writer.finish().map_err(|e| err(e.to_string()))?;
    Ok(out)
}

/// Writes an image to `path` as PNG, atomically (see [`write_atomic`]).
pub fn write_png(path: &Path, img: &Rgb8Image) -> Result<()> {
    write_png_with_text(path, img, &[])
}

/// [`write_png`] with `tEXt` chunks (read back by [`read_png_with_text`]).
pub fn write_png_with_text(path: &Path, img: &Rgb8Image, text: &[PngText]) -> Result<()> {
    let bytes = encode_png_for(path, img, text)?;
    write_atomic(path, &bytes)
}
