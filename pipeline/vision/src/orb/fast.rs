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
//! The scan runs 16 pixels at a time on fixed-size arrays that the compiler
//! vectorises: the opposite-pair test (for every `k`, circle pixel `k` or
//! `k + 8` must pass, since a 9-arc always holds one of them) rejects flat
//! pixels in three stages before the exact scalar score is computed.

use wide::u8x16;

use crate::error::VisionError;
use crate::image::GrayView;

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
const CIRCLE: [(isize, isize); 16] = [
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

const LANES: usize = 16;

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
            score_row(img, y, sx0, sx1, threshold, &mut s.scores[slot], &mut s.candidates[slot]);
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
                out.push(FastCorner { x: xc, y: r as u32, score: v });
            }
        }
    }
}

#[inline(always)]
fn load16(data: &[u8], i: usize) -> u8x16 {
    let mut a = [0u8; LANES];
    a.copy_from_slice(&data[i..i + LANES]);
    u8x16::from(a)
}

/// Lanes that are non-zero, as a bit mask (adding 127 with saturation sets
/// the sign bit exactly for non-zero bytes).
#[inline(always)]
fn nonzero_mask(v: u8x16) -> u32 {
    v.saturating_add(u8x16::splat(127)).to_bitmask()
}

/// Scores of row `y` over columns `[x0, x1)` (which keep the circle inside
/// the image) into `scores`, corner columns appended to `candidates`.
fn score_row(
    img: &GrayView<'_>,
    y: usize,
    x0: usize,
    x1: usize,
    t: u8,
    scores: &mut [u8],
    candidates: &mut Vec<u32>,
) {
    let data = img.data();
    let stride = img.stride();
    // Index of circle pixel k for column 0 of this row, shifted by 3 columns
    // so that it is never negative (x >= 3 is guaranteed).
    let base: [usize; 16] = CIRCLE.map(|(dx, dy)| {
        let row = (y as isize + dy) as usize;
        row * stride + (3 + dx) as usize
    });
    let centre = y * stride;
    let mut x = x0;
    if x1 - x0 >= LANES {
        let mut done = x0;
        while done < x1 {
            x = done.min(x1 - LANES);
            let skip = done - x;
            chunk(data, centre, &base, x, skip, t, scores, candidates);
            done = x + LANES;
        }
        return;
    }
    while x < x1 {
        let v = data[centre + x];
        let circle: [u8; 16] = std::array::from_fn(|k| data[base[k] + x - 3]);
        let score = corner_score(v, &circle, t);
        if score > 0 {
            scores[x] = score;
            candidates.push(x as u32);
        }
        x += 1;
    }
}

/// The opposite-pair test for circle pixels `a` and `b`: per lane, non-zero
/// when one of them is brighter than `hi` (first) / darker than `lo`
/// (second). With saturating differences, "non-zero" is "passes", `max` is
/// "or" and `min` is "and".
#[inline(always)]
fn pair_test(a: u8x16, b: u8x16, hi: u8x16, lo: u8x16) -> (u8x16, u8x16) {
    (a.saturating_sub(hi).max(b.saturating_sub(hi)), lo.saturating_sub(a).max(lo.saturating_sub(b)))
}

/// Sixteen columns `x..x + 16` of one row; lanes below `skip` were already
/// done by the previous (overlapping) chunk.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chunk(
    data: &[u8],
    centre: usize,
    base: &[usize; 16],
    x: usize,
    skip: usize,
    t: u8,
    scores: &mut [u8],
    candidates: &mut Vec<u32>,
) {
    let c = load16(data, centre + x);
    let tv = u8x16::splat(t);
    let (hi, lo) = (c.saturating_add(tv), c.saturating_sub(tv));
    // (`base` holds every circle index shifted by 3 columns.)
    let at = |k: usize| load16(data, base[k] + x - 3);
    // Stage 1: compass points, where flat pixels stop.
    let (p0, p8, p4, p12) = (at(0), at(8), at(4), at(12));
    let (b, d) = pair_test(p0, p8, hi, lo);
    let (b2, d2) = pair_test(p4, p12, hi, lo);
    let (mut mb, mut md) = (b.min(b2), d.min(d2));
    if nonzero_mask(mb.max(md)) == 0 {
        return;
    }
    // Stages 2 and 3: the remaining opposite pairs.
    let (p2, p10, p6, p14) = (at(2), at(10), at(6), at(14));
    for (a, z) in [(p2, p10), (p6, p14)] {
        let (b, d) = pair_test(a, z, hi, lo);
        mb = mb.min(b);
        md = md.min(d);
    }
    if nonzero_mask(mb.max(md)) == 0 {
        return;
    }
    let (p1, p9, p3, p11, p5, p13, p7, p15) = (at(1), at(9), at(3), at(11), at(5), at(13), at(7), at(15));
    for (a, z) in [(p1, p9), (p3, p11), (p5, p13), (p7, p15)] {
        let (b, d) = pair_test(a, z, hi, lo);
        mb = mb.min(b);
        md = md.min(d);
    }
    if nonzero_mask(mb.max(md)) == 0 {
        return;
    }
    // Exact scores of all 16 lanes at once: with saturating differences a
    // darker pixel counts 0 towards a bright arc (and vice versa), which
    // never changes the result since only arcs above `t` matter.
    let p = [p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13, p14, p15];
    let bright = arc_minimum(&p.map(|pk| pk.saturating_sub(c)));
    let dark = arc_minimum(&p.map(|pk| c.saturating_sub(pk)));
    // best > t  <=>  best - t > 0; the score is best - 1.
    let best = bright.max(dark);
    let corners = nonzero_mask(best.saturating_sub(tv)) >> skip << skip;
    if corners == 0 {
        return;
    }
    let best = best.to_array();
    let mut bits = corners;
    while bits != 0 {
        let i = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        scores[x + i] = best[i] - 1;
        candidates.push((x + i) as u32);
    }
}

/// Per lane, the largest minimum of `d` over the 16 arcs of 9 contiguous
/// circle positions: pairwise minima `m2[k] = min(d[k], d[k+1])`, four of
/// them cover 8 positions, one more position makes 9 (indices cyclic).
#[inline(always)]
fn arc_minimum(d: &[u8x16; 16]) -> u8x16 {
    let mut m2 = [u8x16::ZERO; 16];
    for k in 0..16 {
        m2[k] = d[k].min(d[(k + 1) & 15]);
    }
    let mut best = u8x16::ZERO;
    for k in 0..16 {
        let m8 = m2[k].min(m2[(k + 2) & 15]).min(m2[(k + 4) & 15].min(m2[(k + 6) & 15]));
        best = best.max(m8.min(d[(k + 8) & 15]));
    }
    best
}

/// OpenCV's FAST score of a pixel, 0 when it is not a corner at threshold `t`.
#[inline]
pub(crate) fn corner_score(v: u8, circle: &[u8; 16], t: u8) -> u8 {
    let mut d = [0i16; 25];
    for k in 0..25 {
        d[k] = i16::from(circle[k % 16]) - i16::from(v);
    }
    // Sliding minimum and maximum over every arc of 9 (by doubling windows).
    let (mut lo2, mut hi2) = ([0i16; 24], [0i16; 24]);
    for i in 0..24 {
        lo2[i] = d[i].min(d[i + 1]);
        hi2[i] = d[i].max(d[i + 1]);
    }
    let (mut lo4, mut hi4) = ([0i16; 22], [0i16; 22]);
    for i in 0..22 {
        lo4[i] = lo2[i].min(lo2[i + 2]);
        hi4[i] = hi2[i].max(hi2[i + 2]);
    }
    let (mut bright, mut dark) = (i16::MIN, i16::MIN);
    for i in 0..16 {
        let lo9 = lo4[i].min(lo4[i + 4]).min(d[i + 8]);
        let hi9 = hi4[i].max(hi4[i + 4]).max(d[i + 8]);
        bright = bright.max(lo9);
        dark = dark.max(-hi9);
    }
    let best = bright.max(dark);
    if best > i16::from(t) {
        (best - 1) as u8
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
        if best > i32::from(t) { (best - 1) as u8 } else { 0 }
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
                    out.push(FastCorner { x: x as u32, y: y as u32, score: v });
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
