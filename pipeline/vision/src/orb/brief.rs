//! Rotated BRIEF: the 256-bit ORB descriptor ([`Descriptor`]) and its
//! computation on a smoothed pyramid level.
//!
//! Each of the 256 learned point pairs ([`BIT_PATTERN_31`]) is rotated by
//! the keypoint angle, rounded to the nearest pixel (ties to even, as
//! OpenCV's `cvRound`) and compared on the Gaussian-smoothed level: bit `i`
//! is 1 when the first point is darker than the second. Bits are packed as
//! OpenCV packs them (byte `j`, bit `k` holds test `8j + k`), so
//! [`Descriptor::to_bytes`] equals OpenCV's descriptor row.

use crate::orb::pattern::BIT_PATTERN_31;

/// A 256-bit binary ORB descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Descriptor([u64; 4]);

impl Descriptor {
    /// Number of bits.
    pub const BITS: usize = 256;

    /// A descriptor from four little-endian 64-bit words (bit `i` is bit
    /// `i % 64` of word `i / 64`).
    pub const fn from_words(words: [u64; 4]) -> Self {
        Self(words)
    }

    /// The four 64-bit words.
    pub const fn words(&self) -> [u64; 4] {
        self.0
    }

    /// A descriptor from OpenCV's 32-byte row layout.
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        let mut words = [0u64; 4];
        for (w, chunk) in words.iter_mut().zip(bytes.chunks_exact(8)) {
            let mut b = [0u8; 8];
            b.copy_from_slice(chunk);
            *w = u64::from_le_bytes(b);
        }
        Self(words)
    }

    /// The descriptor in OpenCV's 32-byte row layout.
    pub fn to_bytes(&self) -> [u8; 32] {
        let mut out = [0u8; 32];
        for (chunk, w) in out.chunks_exact_mut(8).zip(self.0) {
            chunk.copy_from_slice(&w.to_le_bytes());
        }
        out
    }

    /// Bit `i` (the outcome of test `i`), `None` for `i >= 256`.
    pub fn bit(&self, i: usize) -> Option<bool> {
        (i < Self::BITS).then(|| (self.0[i / 64] >> (i % 64)) & 1 == 1)
    }

    /// Hamming distance: the number of differing bits.
    #[inline]
    pub fn distance(&self, other: &Descriptor) -> u32 {
        (self.0[0] ^ other.0[0]).count_ones()
            + (self.0[1] ^ other.0[1]).count_ones()
            + (self.0[2] ^ other.0[2]).count_ones()
            + (self.0[3] ^ other.0[3]).count_ones()
    }
}

/// Round to nearest, ties to even, for |x| < 2^22 (the sampling offsets are
/// below 19), as an integer: adding 1.5 * 2^23 leaves the rounded value in
/// the low mantissa bits. Unlike `round_ties_even` plus a saturating cast,
/// this vectorises without SSE4.1.
#[inline(always)]
fn round_even(x: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0;
    (x + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32
}

/// The pattern's 512 points as f32 coordinate columns (even index: first
/// point of a pair, odd: second).
const POINTS: ([f32; 512], [f32; 512]) = {
    let (mut xs, mut ys) = ([0f32; 512], [0f32; 512]);
    let mut k = 0;
    while k < 256 {
        let p = BIT_PATTERN_31[k];
        xs[2 * k] = p[0] as f32;
        ys[2 * k] = p[1] as f32;
        xs[2 * k + 1] = p[2] as f32;
        ys[2 * k + 1] = p[3] as f32;
        k += 1;
    }
    (xs, ys)
};

/// The descriptor of the keypoint at index `centre` of `smoothed` (a row-major
/// buffer with row length `stride`) with orientation `angle_deg`. The caller
/// keeps the centre at least 19 pixels from the buffer's edges.
pub(crate) fn describe(
    smoothed: &[u8],
    stride: usize,
    centre: usize,
    angle_deg: f32,
) -> Descriptor {
    // OpenCV converts with the f32 value of the f64 pi / 180.
    let angle = angle_deg * (std::f64::consts::PI / 180.0) as f32;
    let (a, b) = (angle.cos(), angle.sin());
    let (xs, ys) = (&POINTS.0, &POINTS.1);
    let stride = stride as i32;
    let mut offsets = [0i32; 512];
    for ((o, &px), &py) in offsets.iter_mut().zip(xs).zip(ys) {
        let x = round_even(px * a - py * b);
        let y = round_even(px * b + py * a);
        *o = y * stride + x;
    }
    let c = centre as isize;
    let sample = |o: i32| smoothed[(c + o as isize) as usize];
    let mut words = [0u64; 4];
    for (i, o) in offsets.chunks_exact(2).enumerate() {
        let bit = u64::from(sample(o[0]) < sample(o[1]));
        words[i / 64] |= bit << (i % 64);
    }
    Descriptor(words)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_layout_round_trips_and_matches_bit_order() {
        let mut bytes = [0u8; 32];
        bytes[0] = 0b0000_0101; // tests 0 and 2
        bytes[9] = 0b1000_0000; // test 79
        let d = Descriptor::from_bytes(bytes);
        assert_eq!(d.to_bytes(), bytes);
        let set: Vec<usize> = (0..256).filter(|&i| d.bit(i) == Some(true)).collect();
        assert_eq!(set, vec![0, 2, 79]);
        assert_eq!(d.bit(256), None);
        assert_eq!(d.distance(&Descriptor::default()), 3);
        assert_eq!(Descriptor::from_words([u64::MAX; 4]).distance(&d), 253);
    }

    #[test]
    fn rounding_is_ties_to_even() {
        for (x, r) in [
            (0.5f32, 0),
            (1.5, 2),
            (2.5, 2),
            (-0.5, 0),
            (-1.5, -2),
            (1.49, 1),
            (-18.7, -19),
            (18.5, 18),
        ] {
            assert_eq!(round_even(x), r, "{x}");
        }
    }

    #[test]
    fn descriptor_compares_the_pattern_points() {
        // Unrotated, on a horizontal ramp, bit i is x1 < x2.
        let (w, h) = (41, 41);
        let ramp: Vec<u8> = (0..w * h).map(|i| (i % w * 6) as u8).collect();
        let d = describe(&ramp, w, 20 * w + 20, 0.0);
        for (i, p) in BIT_PATTERN_31.iter().enumerate() {
            assert_eq!(d.bit(i), Some(p[0] < p[2]), "bit {i}");
        }
        // Rotated by 90 degrees, (x, y) -> (-y, x): bit i is -y1 < -y2.
        let d = describe(&ramp, w, 20 * w + 20, 90.0);
        for (i, p) in BIT_PATTERN_31.iter().enumerate() {
            assert_eq!(d.bit(i), Some(-p[1] < -p[3]), "bit {i}");
        }
    }
}
