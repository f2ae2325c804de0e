//! The 7x7, sigma 2 Gaussian smoothing ORB applies to each pyramid level
//! before sampling descriptors, computed as OpenCV 5 computes it.
//!
//! OpenCV smooths each level in place inside its pyramid buffer, so its
//! `GaussianBlur` takes the generic separable-filter path rather than the
//! bit-exact fixed-point one: an f32 kernel (the normalised Gaussian
//! rounded to f32), f32 row and column passes, and a final round-to-nearest
//! with saturation. Each pass is evaluated symmetrically
//! (`k3 c + k2 (a2 + b2) + k1 (a1 + b1) + k0 (a0 + b0)`); against OpenCV 5.1
//! on a million-pixel test image this differs by one grey level at about 2
//! pixels in a million (OpenCV's AVX2 build fuses multiply-adds), which is
//! what separates our descriptors from OpenCV's. Borders reflect without
//! repeating the edge pixel (`BORDER_REFLECT_101`). Only the region a
//! caller needs is computed.

use crate::image::{GrayView, Rect};

/// The normalised 7-tap Gaussian with sigma 2 as f32, bit for bit
/// `cv::getGaussianKernel(7, 2, CV_32F)` (checked against the formula in
/// the tests).
pub(crate) const KERNEL: [f32; 7] = [
    f32::from_bits(0x3d8f_afb1),
    f32::from_bits(0x3e06_387e),
    f32::from_bits(0x3e43_4a39),
    f32::from_bits(0x3e5d_4ae0),
    f32::from_bits(0x3e43_4a39),
    f32::from_bits(0x3e06_387e),
    f32::from_bits(0x3d8f_afb1),
];
const RADIUS: usize = 3;

/// Reusable buffers of [`gaussian7`].
#[derive(Debug, Default, Clone)]
pub(crate) struct BlurScratch {
    padded: Vec<f32>,
    rows: [Vec<f32>; 7],
}

/// Index `i` of a signal of length `n` under reflect-101 extension.
fn reflect101(mut i: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let n = n as isize;
    loop {
        if i < 0 {
            i = -i;
        } else if i >= n {
            i = 2 * (n - 1) - i;
        } else {
            return i as usize;
        }
    }
}

/// The symmetric 7-tap sum in the order documented above.
#[inline(always)]
fn taps(t: [f32; 7]) -> f32 {
    let k = KERNEL;
    let mut s = k[3] * t[3];
    s += k[2] * (t[2] + t[4]);
    s += k[1] * (t[1] + t[5]);
    s += k[0] * (t[0] + t[6]);
    s
}

/// `x` rounded half to even and saturated to a byte, for |x| < 2^22:
/// adding 1.5 * 2^23 leaves the rounded integer in the low mantissa bits,
/// so the conversion is integer arithmetic that vectorises (a saturating
/// `as u8` of a float does not, and `round_ties_even` needs SSE4.1).
#[inline(always)]
fn to_byte(x: f32) -> u8 {
    const MAGIC: f32 = 12_582_912.0;
    let rounded = (x + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32;
    rounded.clamp(0, 255) as u8
}

/// Smooths the pixels of `region` (which lies inside `src`), writing
/// `region.width * region.height` values, row-major, into `out`.
pub(crate) fn gaussian7(src: &GrayView<'_>, region: Rect, out: &mut Vec<u8>, s: &mut BlurScratch) {
    let (w, h) = (src.width(), src.height());
    let (rw, rh) = (region.width, region.height);
    out.clear();
    out.resize(rw * rh, 0);
    for r in &mut s.rows {
        r.clear();
        r.resize(rw, 0.0);
    }
    s.padded.resize(rw + 2 * RADIUS, 0.0);
    let interior_x = region.x >= RADIUS && region.right() + RADIUS <= w;
    // Virtual rows region.y - 3 .. region.bottom() + 3, kept in a ring of 7.
    let first = region.y as isize - RADIUS as isize;
    let horizontal = |v: isize, dst: &mut Vec<f32>, padded: &mut Vec<f32>| {
        let row = src.row_unchecked(reflect101(v, h));
        if interior_x {
            let p = &row[region.x - RADIUS..region.right() + RADIUS];
            for (d, &x) in padded.iter_mut().zip(p) {
                *d = f32::from(x);
            }
        } else {
            let x0 = region.x as isize - RADIUS as isize;
            for (i, d) in padded.iter_mut().enumerate() {
                *d = f32::from(row[reflect101(x0 + i as isize, w)]);
            }
        }
        for (x, d) in dst.iter_mut().enumerate() {
            let p = &padded[x..x + 7];
            *d = taps([p[0], p[1], p[2], p[3], p[4], p[5], p[6]]);
        }
    };
    for i in 0..2 * RADIUS {
        horizontal(first + i as isize, &mut s.rows[i], &mut s.padded);
    }
    for y in 0..rh {
        let newest = (y + 2 * RADIUS) % 7;
        horizontal(
            first + (y + 2 * RADIUS) as isize,
            &mut s.rows[newest],
            &mut s.padded,
        );
        let r = |d: usize| &s.rows[(y + d) % 7][..rw];
        let (r0, r1, r2, r3, r4, r5, r6) = (r(0), r(1), r(2), r(3), r(4), r(5), r(6));
        let dst = &mut out[y * rw..(y + 1) * rw];
        for x in 0..rw {
            let v = taps([r0[x], r1[x], r2[x], r3[x], r4[x], r5[x], r6[x]]);
            dst[x] = to_byte(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_the_normalised_gaussian() {
        let g: Vec<f64> = (-3..=3)
            .map(|x: i32| (-f64::from(x * x) / 8.0).exp())
            .collect();
        let sum: f64 = g.iter().sum();
        for (k, v) in KERNEL.iter().zip(&g) {
            assert_eq!(*k, (v / sum) as f32);
        }
    }

    #[test]
    fn region_blur_equals_direct_separable_convolution() {
        let (w, h) = (23, 17);
        let data: Vec<u8> = (0..w * h)
            .map(|i| ((i * 131 + (i / w) * 17) % 256) as u8)
            .collect();
        let src = GrayView::from_packed(w, h, &data).unwrap();
        let px = |x: isize, y: isize| f32::from(data[reflect101(y, h) * w + reflect101(x, w)]);
        let direct = |x: usize, y: usize| -> u8 {
            let (x, y) = (x as isize, y as isize);
            let row = |yy: isize| taps(std::array::from_fn(|i| px(x + i as isize - 3, yy)));
            let v = taps(std::array::from_fn(|j| row(y + j as isize - 3)));
            v.round_ties_even().clamp(0.0, 255.0) as u8
        };
        let mut out = Vec::new();
        let mut s = BlurScratch::default();
        for region in [
            Rect::new(0, 0, w, h),
            Rect::new(5, 4, 9, 6),
            Rect::new(20, 15, 3, 2),
        ] {
            gaussian7(&src, region, &mut out, &mut s);
            for y in 0..region.height {
                for x in 0..region.width {
                    assert_eq!(
                        out[y * region.width + x],
                        direct(region.x + x, region.y + y)
                    );
                }
            }
        }
        // Flat images stay flat, white stays white, one pixel reflects onto itself.
        let white = vec![255u8; 64];
        let src = GrayView::from_packed(8, 8, &white).unwrap();
        gaussian7(&src, Rect::new(0, 0, 8, 8), &mut out, &mut s);
        assert!(out.iter().all(|&v| v == 255));
        let one = [77u8];
        let src = GrayView::from_packed(1, 1, &one).unwrap();
        gaussian7(&src, Rect::new(0, 0, 1, 1), &mut out, &mut s);
        assert_eq!(out, vec![77]);
    }

    #[test]
    fn byte_conversion_rounds_half_to_even_and_saturates() {
        for (x, b) in [
            (0.5f32, 0),
            (1.5, 2),
            (2.5, 2),
            (254.49, 254),
            (254.5, 254),
            (255.7, 255),
            (-3.0, 0),
            (1e6, 255),
        ] {
            assert_eq!(to_byte(x), b, "{x}");
        }
    }

    #[test]
    fn reflect_101() {
        let idx: Vec<usize> = (-4..9).map(|i| reflect101(i, 5)).collect();
        assert_eq!(idx, vec![4, 3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1, 0]);
    }
}
