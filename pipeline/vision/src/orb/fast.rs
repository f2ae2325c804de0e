//! FAST-9 corners (segment test on the 16-pixel Bresenham circle of radius 3)
//! with non-maximum suppression, scored and suppressed exactly as OpenCV's
//! `FAST(..., nonmaxSuppression = true)` does.
//!
//! A pixel `p` is a corner when 9 contiguous circle pixels are all brighter
//! than `p + t` or all darker than `p - t`. Its score is the largest `t'`
//! for which it is still a corner, minus one: `max over 9-arcs of
//! min |circle - p| - 1` (OpenCV's convention). A corner survives
//! suppression when its score is strictly greater than those of all 8
//! neighbours (non-corners score 0).
//!
//! This module holds the detector (row ring buffers and suppression); the
//! 16-lane row scan is in `fast_scan`.

use crate::error::VisionError;
use crate::image::GrayView;
use crate::orb::fast_scan::score_row;

/// One FAST corner in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FastCorner {
    /// Column.
    pub x: u32,
    /// Row.
    pub y: u32,
    /// Corner score (see the module documentation).
    pub score: u8,
}

/// Circle offsets `(dx, dy)`, in order around the circle.
pub(crate) const CIRCLE: [(isize, isize); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];

/// FAST-9 corners of the whole image with non-maximum suppression,
/// identical to OpenCV's `cv::FAST(image, kps, threshold, true)` (corners
/// from 3 pixels off the border), in raster order.
pub fn fast_corners(image: GrayView<'_>, threshold: u8) -> Result<Vec<FastCorner>, VisionError> {
    image.validate()?;
    let mut out = Vec::new();
    detect(&image, threshold, 3, &mut out, &mut FastScratch::default());
    Ok(out)
}

/// Reusable row buffers of the detector.
#[derive(Debug, Default, Clone)]
pub(crate) struct FastScratch {
    scores: [Vec<u8>; 3],
    candidates: [Vec<u32>; 3],
}

/// Corners at least `border` (>= 3) pixels from every edge, after
/// suppression against all neighbours (also those nearer the edge, as when
/// OpenCV filters the full-image result by border afterwards).
pub(crate) fn detect(
    img: &GrayView<'_>,
    threshold: u8,
    border: usize,
    out: &mut Vec<FastCorner>,
    s: &mut FastScratch,
) {
    out.clear();
    let (w, h) = (img.width(), img.height());
    let b = border.max(3);
    if w <= 2 * b || h <= 2 * b {
        return;
    }
    // Kept corners: [b, w - b); scores are needed one pixel further out for
    // the suppression, but never closer than 3 pixels to the edge.
    let (kx0, kx1, ky0, ky1) = (b, w - b, b, h - b);
    let (sx0, sx1) = ((b - 1).max(3), (w - b + 1).min(w - 3));
    let (sy0, sy1) = ((b - 1).max(3), (h - b + 1).min(h - 3));
    for slot in 0..3 {
        s.scores[slot].clear();
        s.scores[slot].resize(w, 0);
        s.candidates[slot].clear();
    }
    // One extra iteration (y == sy1) supplies an all-zero row below the last.
    for y in sy0..=sy1 {
        let slot = y % 3;
        s.scores[slot][sx0..sx1].fill(0);
        s.candidates[slot].clear();
        if y < sy1 {
            score_row(
                img,
                y,
                sx0,
                sx1,
                threshold,
                &mut s.scores[slot],
                &mut s.candidates[slot],
            );
        }
        let Some(r) = y.checked_sub(1) else { continue };
        if r < ky0 || r >= ky1 || r < sy0 {
            continue;
        }
        let (above, here, below) = (&s.scores[(r + 2) % 3], &s.scores[r % 3], &s.scores[slot]);
        for &xc in &s.candidates[r % 3] {
            let x = xc as usize;
            if x < kx0 || x >= kx1 {
                continue;
            }
            let v = here[x];
            let beats = |row: &[u8]| v > row[x - 1] && v > row[x] && v > row[x + 1];
            if v > here[x - 1] && v > here[x + 1] && beats(above) && beats(below) {
                out.push(FastCorner {
                    x: xc,
                    y: r as u32,
                    score: v,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orb::fast_scan::corner_score;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The segment test and score straight from the definition.
    fn reference_score(v: u8, circle: &[u8; 16], t: u8) -> u8 {
        let mut best = 0i32;
        for start in 0..16 {
            let arc = (0..9).map(|j| i32::from(circle[(start + j) % 16]) - i32::from(v));
            let (mn, mx) = arc.fold((i32::MAX, i32::MIN), |(a, b), d| (a.min(d), b.max(d)));
            best = best.max(mn).max(-mx);
        }
        if best > i32::from(t) {
            (best - 1) as u8
        } else {
            0
        }
    }

    fn reference_detect(img: &GrayView<'_>, t: u8) -> Vec<FastCorner> {
        let (w, h) = (img.width(), img.height());
        let px = |x: isize, y: isize| img.get(x as usize, y as usize).unwrap_or(0);
        let mut score = vec![0u8; w * h];
        for y in 3..h.saturating_sub(3) {
            for x in 3..w.saturating_sub(3) {
                let circle = CIRCLE.map(|(dx, dy)| px(x as isize + dx, y as isize + dy));
                score[y * w + x] = reference_score(px(x as isize, y as isize), &circle, t);
            }
        }
        let mut out = Vec::new();
        for y in 3..h.saturating_sub(3) {
            for x in 3..w.saturating_sub(3) {
                let v = score[y * w + x];
                let is_max = v > 0
                    && (y - 1..=y + 1).all(|yy| {
                        (x - 1..=x + 1).all(|xx| (xx == x && yy == y) || v > score[yy * w + xx])
                    });
                if is_max {
                    out.push(FastCorner {
                        x: x as u32,
                        y: y as u32,
                        score: v,
                    });
                }
            }
        }
        out
    }

    #[test]
    fn score_matches_definition() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..20000 {
            let v: u8 = rng.r#gen();
            let spread = rng.gen_range(1..=255u16);
            let circle: [u8; 16] = std::array::from_fn(|_| {
                let d = rng.gen_range(0..=spread) as i32 - (spread / 2) as i32;
                (i32::from(v) + d).clamp(0, 255) as u8
            });
            let t = rng.gen_range(0..60);
            assert_eq!(corner_score(v, &circle, t), reference_score(v, &circle, t));
        }
    }

    #[test]
    fn detector_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (w, h) in [(7, 7), (9, 12), (20, 9), (37, 23), (64, 40), (101, 77)] {
            // Blocky noise makes many corners, plateaus and ties.
            let block = rng.gen_range(1..4);
            let levels: Vec<u8> = (0..w * h).map(|_| rng.r#gen()).collect();
            let data: Vec<u8> = (0..w * h)
                .map(|i| levels[((i / w) / block) * w + (i % w) / block])
                .collect();
            let img = GrayView::from_packed(w, h, &data).unwrap();
            for t in [0, 10, 20, 40] {
                let got = fast_corners(img, t).unwrap();
                assert_eq!(got, reference_detect(&img, t), "{w}x{h} t={t}");
            }
        }
    }

    #[test]
    fn border_keeps_only_inner_corners_but_suppresses_against_outer_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (w, h) = (90, 70);
        let data: Vec<u8> = (0..w * h).map(|_| rng.r#gen()).collect();
        let img = GrayView::from_packed(w, h, &data).unwrap();
        let all = fast_corners(img, 20).unwrap();
        let mut inner = Vec::new();
        detect(&img, 20, 31, &mut inner, &mut FastScratch::default());
        let expect: Vec<_> = all
            .into_iter()
            .filter(|c| (31..w as u32 - 31).contains(&c.x) && (31..h as u32 - 31).contains(&c.y))
            .collect();
        assert!(!expect.is_empty());
        assert_eq!(inner, expect);
    }

    #[test]
    fn tiny_images_have_no_corners() {
        let data = [0u8; 36];
        let img = GrayView::from_packed(6, 6, &data).unwrap();
        assert!(fast_corners(img, 10).unwrap().is_empty());
        let img = GrayView::from_packed(1, 1, &data).unwrap();
        assert!(fast_corners(img, 10).unwrap().is_empty());
    }
}
