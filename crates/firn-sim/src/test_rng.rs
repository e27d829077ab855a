//! Deterministic pseudo-random numbers for the kernels' unit tests.

/// A linear congruential generator (Knuth's MMIX constants).
pub(crate) struct Lcg(pub u64);

impl Lcg {
    /// The next number in [0, 1).
    pub fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }

    /// The next number in [-1, 1).
    pub fn signed(&mut self) -> f32 {
        2.0 * self.next() - 1.0
    }
}
