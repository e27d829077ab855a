//! The simulation state as bytes, for checkpoints that restart to the same bits.
//!
//! What is saved is everything the next step reads that the scene does not already give:
//! time, step count, the speed and wave-speed maxima that set the next `dt`, the divergence
//! guard's limit, the emitters' fractional particle debts, the next particle id, and per body
//! its particles (position, velocity, affine matrix, material state words, see
//! [`firn_material::Snapshot`], and id), in their stored order. The grid is scratch and is not saved;
//! the binning is rebuilt on restore by a full stable sort, which orders particles exactly as
//! the incremental re-binning would have (`firn_grid` tests this).
//!
//! The layout is little-endian and versioned by the caller's container; [`StateReader`]
//! reports a truncated or inconsistent payload instead of panicking.

/// Appends little-endian values to a byte buffer.
#[derive(Debug, Default)]
pub struct StateWriter {
    /// The bytes written so far.
    pub bytes: Vec<u8>,
}

impl StateWriter {
    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// An `f64`, bit for bit.
    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// An `f32`, bit for bit.
    pub fn f32(&mut self, v: f32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes.extend_from_slice(s.as_bytes());
    }
    /// A length-prefixed run of `f32`s.
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(v.len() * 4);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    /// A length-prefixed run of bytes.
    pub fn blob(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.bytes.extend_from_slice(b);
    }
    /// A length-prefixed run of `u32`s.
    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        self.bytes.reserve(v.len() * 4);
        for x in v {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// Reads what a [`StateWriter`] wrote; every read fails cleanly at the end of the data.
#[derive(Debug)]
pub struct StateReader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> StateReader<'a> {
    /// A reader over `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        StateReader { bytes, at: 0 }
    }

    /// Whether every byte was consumed.
    pub fn is_done(&self) -> bool {
        self.at == self.bytes.len()
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        match end {
            Some(end) => {
                let s = &self.bytes[self.at..end];
                self.at = end;
                Ok(s)
            }
            None => Err(format!(
                "state ends at byte {} while reading {what} ({n} more bytes needed)",
                self.bytes.len()
            )),
        }
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let s = self.take(N, what)?;
        let mut a = [0; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    /// A `u32`.
    pub fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    /// A `u64`.
    pub fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    /// An `f64`.
    pub fn f64(&mut self, what: &str) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }
    /// An `f32`.
    pub fn f32(&mut self, what: &str) -> Result<f32, String> {
        Ok(f32::from_le_bytes(self.array(what)?))
    }
    /// A length-prefixed string.
    pub fn str(&mut self, what: &str) -> Result<String, String> {
        let n = self.u64(what)? as usize;
        let s = self.take(n, what)?;
        String::from_utf8(s.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }
    /// A length-prefixed run of bytes (borrowed from the input).
    pub fn blob(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u64(what)?;
        self.take(usize::try_from(n).unwrap_or(usize::MAX), what)
    }
    /// A length-prefixed run of `f32`s, which must hold `expect` values.
    pub fn f32s(&mut self, expect: usize, what: &str) -> Result<Vec<f32>, String> {
        Ok(self
            .words(expect, what)?
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// A length-prefixed run of `u32`s, which must hold `expect` values.
    pub fn u32s(&mut self, expect: usize, what: &str) -> Result<Vec<u32>, String> {
        Ok(self
            .words(expect, what)?
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// The 4-byte words of a length-prefixed run that must hold `expect` values.
    fn words(
        &mut self,
        expect: usize,
        what: &str,
    ) -> Result<std::slice::ChunksExact<'a, u8>, String> {
        let n = self.u64(what)? as usize;
        if n != expect {
            return Err(format!("{what}: {n} values stored, {expect} expected"));
        }
        Ok(self.take(n.saturating_mul(4), what)?.chunks_exact(4))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation_is_an_error() {
        let mut w = StateWriter::default();
        w.u32(7);
        w.f64(-0.1);
        w.str("jelly");
        w.f32s(&[1.5, f32::MIN_POSITIVE, -0.0]);
        w.u32s(&[u32::MAX, 0]);
        w.blob(b"raw");
        let mut r = StateReader::new(&w.bytes);
        assert_eq!(r.u32("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap().to_bits(), (-0.1f64).to_bits());
        assert_eq!(r.str("c").unwrap(), "jelly");
        let v = r.f32s(3, "d").unwrap();
        assert_eq!(v[2].to_bits(), (-0.0f32).to_bits());
        assert_eq!(r.u32s(2, "e").unwrap(), [u32::MAX, 0]);
        assert_eq!(r.blob("f").unwrap(), b"raw");
        assert!(r.is_done());

        let cut = &w.bytes[..w.bytes.len() - 1];
        let mut r = StateReader::new(cut);
        r.u32("a").unwrap();
        r.f64("b").unwrap();
        r.str("c").unwrap();
        r.f32s(3, "d").unwrap();
        r.u32s(2, "ids").unwrap();
        let e = r.blob("raw bytes").unwrap_err();
        assert!(e.contains("raw bytes"), "{e}");
        let mut r = StateReader::new(&w.bytes);
        r.u32("a").unwrap();
        r.f64("b").unwrap();
        r.str("c").unwrap();
        assert!(r.f32s(4, "d").unwrap_err().contains("3 values stored"));
    }
}
