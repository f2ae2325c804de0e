//! The 7x7, sigma 2 Gaussian smoothing ORB applies to each pyramid level
//! before sampling descriptors, in OpenCV's fixed-point form.
//!
//! OpenCV smooths each level in place inside its pyramid buffer, so its
//! `GaussianBlur` takes the generic separable-filter path: the float kernel
//! is converted to integers with 8 fractional bits (`round(256 k_i)` =
//! `[18, 34, 49, 55, 49, 34, 18]`, which sums to 257, not 256), rows and
//! columns are filtered in integers and the result is rounded once from 16
//! fractional bits and saturated. Borders reflect without repeating the edge
//! pixel (`BORDER_REFLECT_101`). Only the region a caller needs is computed.

use crate::image::{GrayView, Rect};

/// `round(256 * g_i)` of the normalised 7-tap Gaussian with sigma 2.
pub(crate) const KERNEL: [u16; 7] = [18, 34, 49, 55, 49, 34, 18];
const RADIUS: usize = 3;

/// Reusable buffers of [`gaussian7`].
#[derive(Debug, Default, Clone)]
pub(crate) struct BlurScratch {
    padded: Vec<u8>,
    rows: [Vec<u16>; 7],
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

/// Smooths the pixels of `region` (which lies inside `src`), writing
/// `region.width * region.height` values, row-major, into `out`.
pub(crate) fn gaussian7(src: &GrayView<'_>, region: Rect, out: &mut Vec<u8>, s: &mut BlurScratch) {
    let (w, h) = (src.width(), src.height());
    let (rw, rh) = (region.width, region.height);
    out.clear();
    out.resize(rw * rh, 0);
    for r in &mut s.rows {
        r.clear();
        r.resize(rw, 0);
    }
    let interior_x = region.x >= RADIUS && region.right() + RADIUS <= w;
    // Virtual rows region.y - 3 .. region.bottom() + 3, kept in a ring of 7.
    let first = region.y as isize - RADIUS as isize;
    let horizontal = |v: isize, dst: &mut Vec<u16>, padded: &mut Vec<u8>| {
        let row = src.row_unchecked(reflect101(v, h));
        let p: &[u8] = if interior_x {
            &row[region.x - RADIUS..region.right() + RADIUS]
        } else {
            padded.clear();
            let x0 = region.x as isize - RADIUS as isize;
            padded.extend((0..rw + 2 * RADIUS).map(|i| row[reflect101(x0 + i as isize, w)]));
            &padded[..]
        };
        let k = KERNEL;
        for (x, d) in dst.iter_mut().enumerate() {
            // At most 255 * 257 = 65535: exact in u16.
            *d = k[0] * (u16::from(p[x]) + u16::from(p[x + 6]))
                + k[1] * (u16::from(p[x + 1]) + u16::from(p[x + 5]))
                + k[2] * (u16::from(p[x + 2]) + u16::from(p[x + 4]))
                + k[3] * u16::from(p[x + 3]);
        }
    };
    for i in 0..2 * RADIUS {
        horizontal(first + i as isize, &mut s.rows[i], &mut s.padded);
    }
    for y in 0..rh {
        let newest = (y + 2 * RADIUS) % 7;
        horizontal(first + (y + 2 * RADIUS) as isize, &mut s.rows[newest], &mut s.padded);
        let r = |d: usize| &s.rows[(y + d) % 7];
        let (r0, r1, r2, r3, r4, r5, r6) = (r(0), r(1), r(2), r(3), r(4), r(5), r(6));
        let k = KERNEL.map(u32::from);
        let dst = &mut out[y * rw..(y + 1) * rw];
        for x in 0..rw {
            let sum = k[0] * (u32::from(r0[x]) + u32::from(r6[x]))
                + k[1] * (u32::from(r1[x]) + u32::from(r5[x]))
                + k[2] * (u32::from(r2[x]) + u32::from(r4[x]))
                + k[3] * u32::from(r3[x]);
            dst[x] = ((sum + (1 << 15)) >> 16).min(255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_is_the_rounded_gaussian() {
        let g: Vec<f64> = (-3..=3).map(|x: i32| (-f64::from(x * x) / 8.0).exp()).collect();
        let sum: f64 = g.iter().sum();
        let k: Vec<u16> = g.iter().map(|v| ((v / sum) as f32 * 256.0).round() as u16).collect();
        assert_eq!(k, KERNEL);
    }

    #[test]
    fn region_blur_equals_direct_convolution_with_reflection() {
        let (w, h) = (23, 17);
        let data: Vec<u8> = (0..w * h).map(|i| ((i * 131 + (i / w) * 17) % 256) as u8).collect();
        let src = GrayView::from_packed(w, h, &data).unwrap();
        let direct = |x: usize, y: usize| -> u8 {
            let mut sum = 0u32;
            for (j, ky) in KERNEL.iter().enumerate() {
                for (i, kx) in KERNEL.iter().enumerate() {
                    let xx = reflect101(x as isize + i as isize - 3, w);
                    let yy = reflect101(y as isize + j as isize - 3, h);
                    sum += u32::from(*ky) * u32::from(*kx) * u32::from(data[yy * w + xx]);
                }
            }
            ((sum + 32768) >> 16).min(255) as u8
        };
        let mut out = Vec::new();
        let mut s = BlurScratch::default();
        for region in [Rect::new(0, 0, w, h), Rect::new(5, 4, 9, 6), Rect::new(20, 15, 3, 2)] {
            gaussian7(&src, region, &mut out, &mut s);
            for y in 0..region.height {
                for x in 0..region.width {
                    assert_eq!(out[y * region.width + x], direct(region.x + x, region.y + y));
                }
            }
        }
        // White saturates instead of wrapping (the kernel sums to 257^2 / 2^16 > 1).
        let white = vec![255u8; 64];
        let src = GrayView::from_packed(8, 8, &white).unwrap();
        gaussian7(&src, Rect::new(0, 0, 8, 8), &mut out, &mut s);
        assert!(out.iter().all(|&v| v == 255));
        // One-pixel images reflect onto themselves.
        let one = [77u8];
        let src = GrayView::from_packed(1, 1, &one).unwrap();
        gaussian7(&src, Rect::new(0, 0, 1, 1), &mut out, &mut s);
        assert_eq!(out, vec![78]);
    }

    #[test]
    fn reflect_101() {
        let idx: Vec<usize> = (-4..9).map(|i| reflect101(i, 5)).collect();
        assert_eq!(idx, vec![4, 3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1, 0]);
    }
}
