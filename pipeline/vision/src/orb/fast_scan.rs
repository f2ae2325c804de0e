//! The FAST row scan, 16 pixels at a time in `wide::u8x16` lanes (SSE2 on
//! x86-64): the opposite-pair test (for every `k`, circle pixel `k` or
//! `k + 8` must pass, since a 9-arc always holds one of them) rejects flat
//! pixels in three stages, then the exact scores of all 16 lanes are
//! computed together with saturating byte arithmetic. Rows narrower than
//! 16 pixels fall back to the scalar score.

use wide::u8x16;

use crate::image::GrayView;
use crate::orb::fast::CIRCLE;

const LANES: usize = 16;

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
pub(crate) fn score_row(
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
    (
        a.saturating_sub(hi).max(b.saturating_sub(hi)),
        lo.saturating_sub(a).max(lo.saturating_sub(b)),
    )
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
    let (p1, p9, p3, p11, p5, p13, p7, p15) =
        (at(1), at(9), at(3), at(11), at(5), at(13), at(7), at(15));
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
    let p = [
        p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13, p14, p15,
    ];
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
        let m8 = m2[k]
            .min(m2[(k + 2) & 15])
            .min(m2[(k + 4) & 15].min(m2[(k + 6) & 15]));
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
