//! The 8-bit RGB image every preview, legend, stamp and contact sheet is drawn into.

/// An 8-bit RGB image, rows top to bottom, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rgb8Image {
    /// Width (pixels).
    pub width: u32,
    /// Height (pixels).
    pub height: u32,
    /// Row-major RGB bytes, `width * height * 3` long.
    pub pixels: Vec<u8>,
}

impl Rgb8Image {
    /// A `width x height` image filled with `colour`.
    pub fn new(width: u32, height: u32, colour: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut pixels = Vec::with_capacity(n * 3);
        for _ in 0..n {
            pixels.extend_from_slice(&colour);
        }
        Rgb8Image {
            width,
            height,
            pixels,
        }
    }

    /// This image scaled to `width` pixels wide (aspect kept) by averaging boxes of source
    /// pixels; an image already at most `width` wide is returned unchanged.
    pub fn shrunk_to(&self, width: u32) -> Rgb8Image {
        if width == 0 || width >= self.width {
            return self.clone();
        }
        let height = ((self.height as u64 * width as u64) / self.width as u64).max(1) as u32;
        let mut out = Rgb8Image::new(width, height, [0; 3]);
        let (sw, sh) = (self.width as usize, self.height as usize);
        for y in 0..height as usize {
            let (y0, y1) = (
                y * sh / height as usize,
                ((y + 1) * sh / height as usize).max(y * sh / height as usize + 1),
            );
            for x in 0..width as usize {
                let (x0, x1) = (
                    x * sw / width as usize,
                    ((x + 1) * sw / width as usize).max(x * sw / width as usize + 1),
                );
                let mut sum = [0u32; 3];
                for yy in y0..y1 {
                    for xx in x0..x1 {
                        let i = (yy * sw + xx) * 3;
                        for k in 0..3 {
                            sum[k] += self.pixels[i + k] as u32;
                        }
                    }
                }
                let n = ((y1 - y0) * (x1 - x0)) as u32;
                let o = (y * width as usize + x) * 3;
                for k in 0..3 {
                    out.pixels[o + k] = ((sum[k] + n / 2) / n) as u8;
                }
            }
        }
        out
    }

    /// The RGB value at column `x`, row `y` (row 0 is the top); panics if out of range.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        assert!(x < self.width && y < self.height, "pixel out of range");
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// Blends `colour` over the pixel at (`x`, `y`) with opacity `alpha` (0..1); pixels
    /// outside the image are left alone.
    pub(crate) fn blend(&mut self, x: i64, y: i64, colour: [u8; 3], alpha: f32) {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 3;
        let Some(px) = self.pixels.get_mut(i..i + 3) else {
            return;
        };
        for (p, c) in px.iter_mut().zip(colour) {
            let v = f32::from(*p) + (f32::from(c) - f32::from(*p)) * alpha;
            *p = (v.clamp(0.0, 255.0) + 0.5) as u8;
        }
    }

    /// Blends `colour` over the rectangle `x0..x0 + w`, `y0..y0 + h` (clipped to the image).
    pub(crate) fn fill_rect(
        &mut self,
        (x0, y0): (i64, i64),
        (w, h): (i64, i64),
        colour: [u8; 3],
        alpha: f32,
    ) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.blend(x, y, colour, alpha);
            }
        }
    }
}
