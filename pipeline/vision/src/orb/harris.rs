//! Harris corner response at FAST corners, used by ORB to rank them.
//!
//! Gradients are 3x3 Sobel; the structure tensor sums them over a 7x7 block
//! around the corner; the response is `det - k * trace^2` with `k = 0.04`,
//! scaled by `(1 / (4 * 7 * 255))^4` and evaluated in f32 in the same
//! operation order as OpenCV's ORB, so the ranking (and its ties) agree.

use crate::image::GrayView;

const BLOCK: usize = 7;
const HARRIS_K: f32 = 0.04;

/// Harris response at `(x, y)`; the caller keeps `(x, y)` at least 4 pixels
/// from every edge.
pub(crate) fn harris_response(img: &GrayView<'_>, x: usize, y: usize) -> f32 {
    let r = BLOCK / 2;
    let stride = img.stride();
    let data = img.data();
    let (mut a, mut b, mut c) = (0i32, 0i32, 0i32);
    for yy in y - r..=y + r {
        let up = &data[(yy - 1) * stride..];
        let mid = &data[yy * stride..];
        let down = &data[(yy + 1) * stride..];
        for xx in x - r..=x + r {
            let p = |row: &[u8], dx: usize| i32::from(row[xx + dx - 1]);
            let ix =
                (p(mid, 2) - p(mid, 0)) * 2 + (p(up, 2) - p(up, 0)) + (p(down, 2) - p(down, 0));
            let iy =
                (p(down, 1) - p(up, 1)) * 2 + (p(down, 0) - p(up, 0)) + (p(down, 2) - p(up, 2));
            a += ix * ix;
            b += iy * iy;
            c += ix * iy;
        }
    }
    let scale = 1.0f32 / ((1 << 2) as f32 * BLOCK as f32 * 255.0);
    let scale_sq_sq = scale * scale * scale * scale;
    let (a, b, c) = (a as f32, b as f32, c as f32);
    (a * b - c * c - HARRIS_K * (a + b) * (a + b)) * scale_sq_sq
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_beats_edge_beats_flat() {
        let (w, h) = (30, 30);
        let img_of = |f: &dyn Fn(usize, usize) -> u8| -> Vec<u8> {
            (0..w * h).map(|i| f(i % w, i / w)).collect()
        };
        let corner = img_of(&|x, y| if x >= 15 && y >= 15 { 200 } else { 20 });
        let edge = img_of(&|x, _| if x >= 15 { 200 } else { 20 });
        let flat = img_of(&|_, _| 90);
        let resp = |d: &[u8]| harris_response(&GrayView::from_packed(w, h, d).unwrap(), 15, 15);
        let (rc, re, rf) = (resp(&corner), resp(&edge), resp(&flat));
        assert!(rc > 0.0, "{rc}");
        assert!(re < 0.0, "{re}");
        assert_eq!(rf, 0.0);
    }
}
