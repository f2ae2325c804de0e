//! Appearance cue for a target that does not move in the image (a hovering
//! drone has no ORB or event motion): centre–surround contrast at the
//! target's expected size, which the LiDAR track gives (its extent and
//! range).
//!
//! With a box of half-width `a` (about half the expected size) and the ring
//! around it out to half-width `3a + 1`, the response is the mean of the box
//! minus the mean of the ring. Local extrema whose |response| stands out from
//! the crop's robust response spread (median absolute deviation) by
//! `min_snr` — and are the strongest within the ring's reach — are blobs;
//! their position is the contrast-weighted centroid of
//! the box. Dark and bright targets alike (the sign is kept), so a dark
//! airframe on the sky by day and its LEDs by night are both found.

use nalgebra::Vector2;
use uavcast_vision::{GrayView, Rect};

/// One blob, image coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blob {
    pub position_px: Vector2<f64>,
    /// Centre minus surround, grey levels (negative: darker than around).
    pub contrast: f64,
    /// |contrast| over the crop's robust response spread.
    pub snr: f64,
}

struct Integral {
    w: usize,
    sums: Vec<f64>,
}

impl Integral {
    fn new(view: &GrayView<'_>, rect: Rect) -> Self {
        let w = rect.width + 1;
        let mut sums = vec![0.0; w * (rect.height + 1)];
        for y in 0..rect.height {
            let row = view.row(rect.y + y).unwrap_or(&[]);
            let mut acc = 0.0;
            for x in 0..rect.width {
                acc += f64::from(row.get(rect.x + x).copied().unwrap_or(0));
                sums[(y + 1) * w + x + 1] = sums[y * w + x + 1] + acc;
            }
        }
        Self { w, sums }
    }

    /// Sum over `[x0, x1) × [y0, y1)` (crop coordinates).
    fn sum(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> f64 {
        let s = |x: usize, y: usize| self.sums[y * self.w + x];
        s(x1, y1) - s(x0, y1) - s(x1, y0) + s(x0, y0)
    }
}

/// Blobs of about `size_px` in `rect` of `view`, strongest first.
pub fn find_blobs(view: &GrayView<'_>, rect: Rect, size_px: f64, min_snr: f64, max_blobs: usize) -> Vec<Blob> {
    let a = ((size_px / 2.0).round() as usize).clamp(1, 12);
    let b = 3 * a + 1;
    if rect.width <= 2 * b + 2 || rect.height <= 2 * b + 2 {
        return Vec::new();
    }
    let integral = Integral::new(view, rect);
    let (w, h) = (rect.width - 2 * b, rect.height - 2 * b);
    let inner_n = ((2 * a + 1) * (2 * a + 1)) as f64;
    let outer_n = ((2 * b + 1) * (2 * b + 1)) as f64 - inner_n;
    let mut response = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let (cx, cy) = (x + b, y + b);
            let inner = integral.sum(cx - a, cy - a, cx + a + 1, cy + a + 1);
            let outer = integral.sum(cx - b, cy - b, cx + b + 1, cy + b + 1) - inner;
            response[y * w + x] = inner / inner_n - outer / outer_n;
        }
    }
    let mut abs: Vec<f64> = response.iter().map(|r| r.abs()).collect();
    let mid = abs.len() / 2;
    abs.select_nth_unstable_by(mid, f64::total_cmp);
    // MAD of a zero-median response, as a Gaussian σ.
    let spread = (abs[mid] * 1.4826).max(0.5);
    let mut blobs = Vec::new();
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let r = response[y * w + x];
            if r.abs() < min_snr * spread {
                continue;
            }
            // The strongest |response| within the ring's reach: this also
            // drops the opposite-sign side lobes a target casts on the ring
            // of its neighbours.
            let reach = b as i64;
            let is_peak = (-reach..=reach).all(|dy| {
                (-reach..=reach).all(|dx| {
                    let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                    if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 || (dx == 0 && dy == 0) {
                        return true;
                    }
                    let o = response[yy as usize * w + xx as usize].abs();
                    o < r.abs() || (o == r.abs() && (dy, dx) > (0, 0))
                })
            });
            if !is_peak {
                continue;
            }
            // Contrast-weighted centroid over the box.
            let (cx, cy) = (x + b, y + b);
            let background = (integral.sum(cx - b, cy - b, cx + b + 1, cy + b + 1)
                - integral.sum(cx - a, cy - a, cx + a + 1, cy + a + 1))
                / outer_n;
            let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
            for yy in cy - a..=cy + a {
                let row = view.row(rect.y + yy).unwrap_or(&[]);
                for xx in cx - a..=cx + a {
                    let d = f64::from(row.get(rect.x + xx).copied().unwrap_or(0)) - background;
                    let wgt = (d * r.signum()).max(0.0);
                    sx += wgt * xx as f64;
                    sy += wgt * yy as f64;
                    sw += wgt;
                }
            }
            if sw <= 0.0 {
                continue;
            }
            blobs.push(Blob {
                position_px: Vector2::new(rect.x as f64 + sx / sw, rect.y as f64 + sy / sw),
                contrast: r,
                snr: r.abs() / spread,
            });
        }
    }
    blobs.sort_by(|p, q| q.snr.total_cmp(&p.snr));
    blobs.truncate(max_blobs);
    blobs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_small_dark_target_on_a_noisy_sky_at_subpixel_accuracy() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let (w, h) = (80u32, 60u32);
        let (tx, ty) = (41.3, 27.6);
        let img = image::GrayImage::from_fn(w, h, |x, y| {
            // A 4 px dark square, anti-aliased by area, on a gradient sky with noise.
            let cover = |p: f64, c: f64| ((p + 1.0).min(c + 2.0) - p.max(c - 2.0)).clamp(0.0, 1.0);
            let f = cover(f64::from(x), tx) * cover(f64::from(y), ty);
            let sky = 170.0 + 0.3 * f64::from(y) + rng.r#gen::<f64>() * 6.0 - 3.0;
            image::Luma([(sky * (1.0 - f) + 60.0 * f).round() as u8])
        });
        let view = GrayView::try_from_image(&img).unwrap();
        let blobs = find_blobs(&view, Rect::new(0, 0, 80, 60), 4.0, 6.0, 5);
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        let b = blobs[0];
        assert!(b.contrast < -50.0, "{b:?}");
        // The square covers [t − 2, t + 2] with pixel x spanning [x, x + 1]:
        // its centre in pixel-centre coordinates is t − 0.5.
        let centre = Vector2::new(tx - 0.5, ty - 0.5);
        assert!((b.position_px - centre).norm() < 0.35, "{:?} vs {centre:?}", b.position_px);
    }
}
