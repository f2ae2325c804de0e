//! The ORB scale pyramid: level sizes and scales (computed in the same
//! floating-point steps as OpenCV's ORB) and the bit-exact bilinear
//! downscaling each level is made with (OpenCV's `INTER_LINEAR_EXACT`).
//!
//! Level `l` has scale `s_l = scale_factor^l` and size `round(W / s_l)` x
//! `round(H / s_l)`; it is resized from level `l - 1`, not from the input.
//! The bilinear weights are fixed point with 8 fractional bits per axis;
//! each output is the exact weighted sum of its four inputs, rounded once
//! (half up) from 16 fractional bits. Because the sum is exact, the vertical
//! pass may run first (on whole rows, where it vectorises) without changing
//! a single output value.

use crate::image::GrayView;

/// Size and scale of one pyramid level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LevelGeometry {
    /// `scale_factor^level` as f32: level coordinates times this are image
    /// coordinates.
    pub scale: f32,
    pub width: usize,
    pub height: usize,
}

/// Geometry of levels `0..n_levels` of a `width`x`height` image; stops early
/// at the first level that would have a zero side.
pub(crate) fn level_geometry(
    width: usize,
    height: usize,
    scale_factor: f32,
    n_levels: usize,
) -> Vec<LevelGeometry> {
    let mut out = Vec::with_capacity(n_levels);
    for level in 0..n_levels {
        let scale = f64::from(scale_factor).powf(level as f64) as f32;
        let inv = 1.0f32 / scale;
        let w = (width as f32 * inv).round_ties_even();
        let h = (height as f32 * inv).round_ties_even();
        if !(w >= 1.0 && h >= 1.0) {
            break;
        }
        out.push(LevelGeometry {
            scale,
            width: w as usize,
            height: h as usize,
        });
    }
    out
}

/// One tap pair of the bilinear filter along an axis: source indices and
/// weights in 1/256 (`w0 + w1 == 256`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tap {
    i0: usize,
    i1: usize,
    w0: u16,
    w1: u16,
}

/// Taps mapping `src` samples onto `dst` samples, pixel centres aligned
/// (`f = (d + 0.5) * src / dst - 0.5`), clamped at both ends.
fn axis_taps(src: usize, dst: usize, taps: &mut Vec<Tap>) {
    taps.clear();
    let inv_scale = dst as f64 / src as f64;
    let scale = 1.0 / inv_scale;
    for d in 0..dst {
        let f = scale * (d as f64 + 0.5) - 0.5;
        let i = f.floor();
        let tap = if i >= 0.0 && src > 1 {
            let i0 = i as usize;
            if i0 < src - 1 {
                let w1 = ((f - i) * 256.0).round_ties_even() as u16;
                Tap {
                    i0,
                    i1: i0 + 1,
                    w0: 256 - w1,
                    w1,
                }
            } else {
                Tap {
                    i0: src - 1,
                    i1: src - 1,
                    w0: 256,
                    w1: 0,
                }
            }
        } else {
            Tap {
                i0: 0,
                i1: 0,
                w0: 256,
                w1: 0,
            }
        };
        taps.push(tap);
    }
}

/// Reusable buffers of [`resize_linear_exact`].
#[derive(Debug, Default, Clone)]
pub(crate) struct ResizeScratch {
    x_taps: Vec<Tap>,
    /// `x_taps` packed small for the per-output loop: (i0, i1, [w0, w1]).
    x_pairs: Vec<(u32, u32, [u16; 2])>,
    y_taps: Vec<Tap>,
    column_sums: Vec<u16>,
}

/// Resizes `src` to `dst_w`x`dst_h` into `out` (packed), bit-exact with
/// OpenCV's `resize(..., INTER_LINEAR_EXACT)` for 8-bit images.
pub(crate) fn resize_linear_exact(
    src: &GrayView<'_>,
    dst_w: usize,
    dst_h: usize,
    out: &mut Vec<u8>,
    s: &mut ResizeScratch,
) {
    out.clear();
    out.resize(dst_w * dst_h, 0);
    axis_taps(src.width(), dst_w, &mut s.x_taps);
    axis_taps(src.height(), dst_h, &mut s.y_taps);
    s.x_pairs.clear();
    s.x_pairs.extend(
        s.x_taps
            .iter()
            .map(|t| (t.i0 as u32, t.i1 as u32, [t.w0, t.w1])),
    );
    s.column_sums.clear();
    s.column_sums.resize(src.width(), 0);
    for (y, ty) in s.y_taps.iter().enumerate() {
        // Vertical pass over whole rows (8 fractional bits, exact in u16:
        // at most 255 * 256).
        let r0 = src.row_unchecked(ty.i0);
        let r1 = src.row_unchecked(ty.i1);
        for ((v, &a), &b) in s.column_sums.iter_mut().zip(r0).zip(r1) {
            *v = ty.w0 * u16::from(a) + ty.w1 * u16::from(b);
        }
        // Horizontal pass (16 fractional bits), one rounding.
        let row = &mut out[y * dst_w..(y + 1) * dst_w];
        let v = &s.column_sums;
        for (o, tx) in row.iter_mut().zip(&s.x_pairs) {
            let (i0, i1, w) = (tx.0 as usize, tx.1 as usize, tx.2);
            let sum = u32::from(w[0]) * u32::from(v[i0]) + u32::from(w[1]) * u32::from(v[i1]);
            *o = ((sum + (1 << 15)) >> 16) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_follows_float_rounding() {
        let g = level_geometry(1280, 720, 1.2, 8);
        let sizes: Vec<_> = g.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(
            sizes,
            vec![
                (1280, 720),
                (1067, 600),
                (889, 500),
                (741, 417),
                (617, 347),
                (514, 289),
                (429, 241),
                (357, 201)
            ]
        );
        assert_eq!(g[0].scale, 1.0);
        assert!((g[7].scale - 1.2f32.powi(7)).abs() < 1e-5);
        // A 2-pixel image runs out of levels instead of making empty ones.
        assert_eq!(level_geometry(2, 2, 2.0, 8).len(), 2);
    }

    #[test]
    fn taps_clamp_and_sum_to_one() {
        let mut taps = Vec::new();
        axis_taps(320, 267, &mut taps);
        assert_eq!(taps.len(), 267);
        assert!(taps.iter().all(|t| t.w0 + t.w1 == 256 && t.i1 < 320));
        assert_eq!((taps[266].i0, taps[266].i1), (318, 319));
        // Upscaling clamps the outputs beyond the first and last input centres.
        axis_taps(2, 8, &mut taps);
        assert_eq!(
            taps[0],
            Tap {
                i0: 0,
                i1: 0,
                w0: 256,
                w1: 0
            }
        );
        assert_eq!(
            taps[7],
            Tap {
                i0: 1,
                i1: 1,
                w0: 256,
                w1: 0
            }
        );
        assert_eq!(
            taps[3],
            Tap {
                i0: 0,
                i1: 1,
                w0: 160,
                w1: 96
            }
        );
        axis_taps(1, 3, &mut taps);
        assert!(taps.iter().all(|t| t.i0 == 0 && t.i1 == 0));
    }

    #[test]
    fn resize_is_exact_bilinear_with_one_rounding() {
        // Compare with the four-tap sum evaluated directly.
        let (w, h) = (37, 23);
        let data: Vec<u8> = (0..w * h)
            .map(|i| ((i * 97 + i / w * 31) % 256) as u8)
            .collect();
        let src = GrayView::from_packed(w, h, &data).unwrap();
        let (dw, dh) = (31, 19);
        let mut out = Vec::new();
        resize_linear_exact(&src, dw, dh, &mut out, &mut ResizeScratch::default());
        let (mut tx, mut ty) = (Vec::new(), Vec::new());
        axis_taps(w, dw, &mut tx);
        axis_taps(h, dh, &mut ty);
        for y in 0..dh {
            for x in 0..dw {
                let p = |xx: usize, yy: usize| u32::from(data[yy * w + xx]);
                let (a, b) = (tx[x], ty[y]);
                let sum = u32::from(b.w0)
                    * (u32::from(a.w0) * p(a.i0, b.i0) + u32::from(a.w1) * p(a.i1, b.i0))
                    + u32::from(b.w1)
                        * (u32::from(a.w0) * p(a.i0, b.i1) + u32::from(a.w1) * p(a.i1, b.i1));
                assert_eq!(u32::from(out[y * dw + x]), (sum + 32768) >> 16);
            }
        }
        // A constant image stays constant.
        let flat = vec![201u8; 50 * 40];
        let src = GrayView::from_packed(50, 40, &flat).unwrap();
        resize_linear_exact(&src, 42, 33, &mut out, &mut ResizeScratch::default());
        assert!(out.iter().all(|&v| v == 201));
    }
}
