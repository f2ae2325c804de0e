//! Keypoint orientation by the intensity centroid (Rosin) over the circular
//! patch of radius 15 that the ORB descriptor covers.
//!
//! `m10 = sum u I(u, v)`, `m01 = sum v I(u, v)` over the discrete disc; the
//! angle is `atan2(m01, m10)` in degrees in `[0, 360)`, image axes (x right,
//! y down). The disc's half-widths per row are built the way OpenCV builds
//! them (rounded circle, then mirrored about the diagonal so the disc is
//! symmetric under 90-degree rotations).

use crate::image::GrayView;

/// Radius of the orientation patch (half of ORB's 31-pixel patch).
pub(crate) const HALF_PATCH: usize = 15;

/// Half-width `umax[v]` of the disc at row offset `v`, for `v in 0..=15`.
pub(crate) fn disc_half_widths() -> [usize; HALF_PATCH + 1] {
    let half = HALF_PATCH;
    let mut umax = [0usize; HALF_PATCH + 2];
    let diag = half as f32 * 2.0f32.sqrt() / 2.0;
    let vmax = (diag + 1.0).floor() as usize;
    let vmin = diag.ceil() as usize;
    for (v, u) in umax.iter_mut().enumerate().take(vmax + 1) {
        *u = ((half * half - v * v) as f64).sqrt().round_ties_even() as usize;
    }
    // Mirror: rows near the top take the columns where the circle's width
    // changes, so that the disc equals its own transpose.
    let mut v0 = 0;
    for v in (vmin..=half).rev() {
        while umax[v0] == umax[v0 + 1] {
            v0 += 1;
        }
        umax[v] = v0;
        v0 += 1;
    }
    let mut out = [0usize; HALF_PATCH + 1];
    out.copy_from_slice(&umax[..=HALF_PATCH]);
    out
}

/// Orientation in degrees of the patch centred at `(x, y)`; the caller keeps
/// the centre at least 15 pixels from every edge.
pub(crate) fn intensity_centroid_angle(
    img: &GrayView<'_>,
    x: usize,
    y: usize,
    umax: &[usize; HALF_PATCH + 1],
) -> f32 {
    let half = HALF_PATCH as i32;
    let centre = img.row_unchecked(y);
    let (mut m01, mut m10) = (0i32, 0i32);
    for u in -half..=half {
        m10 += u * i32::from(centre[(x as i32 + u) as usize]);
    }
    for (v, &d) in umax.iter().enumerate().skip(1) {
        let below = img.row_unchecked(y + v);
        let above = img.row_unchecked(y - v);
        let mut v_sum = 0i32;
        for (i, (&p, &m)) in below[x - d..=x + d]
            .iter()
            .zip(&above[x - d..=x + d])
            .enumerate()
        {
            let u = i as i32 - d as i32;
            let (p, m) = (i32::from(p), i32::from(m));
            v_sum += p - m;
            m10 += u * (p + m);
        }
        m01 += v as i32 * v_sum;
    }
    let deg = f64::from(m01).atan2(f64::from(m10)).to_degrees() as f32;
    if deg < 0.0 {
        (deg + 360.0) % 360.0
    } else {
        deg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_is_symmetric_and_round() {
        let umax = disc_half_widths();
        assert_eq!(umax[0], 15);
        assert_eq!(umax[15], 3);
        // Symmetric under transposition: the number of rows reaching column u
        // equals the half-width of row u.
        for u in 0..=HALF_PATCH {
            let rows = (0..=HALF_PATCH).filter(|&v| umax[v] >= u).count() - 1;
            assert_eq!(rows, umax[u], "u={u}");
        }
    }

    #[test]
    fn gradient_direction_gives_the_angle() {
        let (w, h) = (41, 41);
        let umax = disc_half_widths();
        for (dx, dy, expect) in [
            (1.0, 0.0, 0.0),
            (0.0, 1.0, 90.0),
            (-1.0, 0.0, 180.0),
            (1.0, -1.0, 315.0),
        ] {
            let data: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32 - 20.0, (i / w) as f32 - 20.0);
                    (128.0 + 3.0 * (dx * x + dy * y)) as u8
                })
                .collect();
            let img = GrayView::from_packed(w, h, &data).unwrap();
            let a = intensity_centroid_angle(&img, 20, 20, &umax);
            let diff = (a - expect + 540.0) % 360.0 - 180.0;
            assert!(diff.abs() < 1.0, "expected {expect}, got {a}");
            assert!((0.0..360.0).contains(&a));
        }
    }
}
