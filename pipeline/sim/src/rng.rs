//! Deterministic randomness: one ChaCha8 stream per subsystem (so that a
//! change in how many numbers one sensor draws never shifts another's), a
//! counter-based hash for per-pixel image noise and procedural textures, and
//! lattice value noise for textures and clouds.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Independent random streams derived from the master seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stream {
    Scene = 1,
    Flight = 2,
    Clocks = 3,
    Extrinsics = 4,
    Sun = 5,
    Avia = 6,
    Mid360 = 7,
    Radar = 8,
    Camera = 9,
    Leica = 10,
    Recorder = 11,
}

/// The ChaCha8 generator of one stream.
pub(crate) fn stream_rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// SplitMix64's finaliser: a bijective 64-bit mixer with full avalanche.
#[inline]
pub(crate) fn mix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A hash of a key and two integer coordinates.
#[inline]
pub(crate) fn hash3(key: u64, a: i64, b: i64) -> u64 {
    mix64(key ^ mix64((a as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93) ^ mix64(b as u64)))
}

/// The top 53 bits of a hash as a uniform number in [0, 1).
#[inline]
pub(crate) fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// 2-D lattice value noise in [0, 1] with quintic interpolation.
pub(crate) fn value_noise(key: u64, x: f64, y: f64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (ix, iy) = (xf as i64, yf as i64);
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let (tx, ty) = (fade(x - xf), fade(y - yf));
    let c = |dx: i64, dy: i64| unit(hash3(key, ix + dx, iy + dy));
    let a = c(0, 0) + (c(1, 0) - c(0, 0)) * tx;
    let b = c(0, 1) + (c(1, 1) - c(0, 1)) * tx;
    a + (b - a) * ty
}

/// Fractal sum of `octaves` value-noise layers (lacunarity 2.03, gain 0.5),
/// normalised to [0, 1], band-limited to a sample footprint of
/// `footprint` noise units: an octave whose period is shorter than about
/// four footprints is faded to its mean, as a box filter over the footprint
/// (a pixel's or a beam's) would average it away. `footprint = 0` keeps
/// every octave.
pub(crate) fn fbm(key: u64, x: f64, y: f64, octaves: u32, footprint: f64) -> f64 {
    let (mut sum, mut norm, mut amp, mut freq) = (0.0, 0.0, 1.0, 1.0);
    for o in 0..octaves {
        let cycles = freq * footprint;
        let keep = (2.0 - 8.0 * cycles).clamp(0.0, 1.0);
        let v = if keep > 0.0 {
            value_noise(key.wrapping_add(u64::from(o) * 0x51ED), x * freq, y * freq)
        } else {
            0.5
        };
        sum += amp * (0.5 + keep * (v - 0.5));
        norm += amp;
        amp *= 0.5;
        freq *= 2.03;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_independent_and_reproducible() {
        let a: u64 = stream_rng(7, Stream::Avia).r#gen();
        let b: u64 = stream_rng(7, Stream::Mid360).r#gen();
        assert_ne!(a, b);
        assert_eq!(a, stream_rng(7, Stream::Avia).r#gen::<u64>());
        assert_ne!(a, stream_rng(8, Stream::Avia).r#gen::<u64>());
    }

    #[test]
    fn value_noise_is_bounded_and_continuous() {
        for i in 0..1000 {
            let x = f64::from(i) * 0.0137;
            let v = fbm(3, x, 2.0 * x, 5, 0.0);
            assert!((0.0..=1.0).contains(&v));
            // a wide footprint averages the detail away
            assert!((fbm(3, x, 2.0 * x, 5, 10.0) - 0.5).abs() < 1e-12);
            assert!((value_noise(3, x, 0.5) - value_noise(3, x + 1e-6, 0.5)).abs() < 1e-4);
        }
    }
}
