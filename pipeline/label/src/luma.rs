//! Grey levels of a decoded camera frame, the same bytes as
//! `image::DynamicImage::to_luma8` gives, at a fraction of its cost.
//!
//! For 8-bit RGB, `image` 0.25 converts through `f32`: each channel times
//! 1/255, summed with the sRGB luminance weights (the Y row of BT.709's
//! RGB→XYZ matrix for D65, as `moxcms` derives it), times 255, rounded.
//! Its rounding is a library call (x86-64's baseline has no rounding
//! instruction) and the conversion runs through a generic colour-space
//! path; together they were 23 % of a labelling run's samples (`perf`,
//! session 29). Here the same `f32` operations run in the same order, with
//! an exact rounding of our own, so the bytes are equal: a test checks all
//! 2^24 colours against `to_luma8`. Other pixel layouts go through
//! `to_luma8`.

use image::{DynamicImage, GrayImage};

/// The luminance weights `image` uses for sRGB frames.
fn srgb_luma_weights() -> [f32; 3] {
    moxcms::ColorPrimaries::BT_709.transform_to_xyz(moxcms::Chromaticity::D65).v[1]
}

/// `image`'s grey level of an 8-bit RGB pixel, given `srgb_luma_weights`.
#[inline(always)]
fn luma(rgb: [u8; 3], w: [f32; 3]) -> u8 {
    const EXPAND: f32 = 1.0 / 255.0;
    let mut y = 0.0f32;
    for (c, k) in rgb.into_iter().zip(w) {
        // `image` accumulates with `mul_add`, an unfused multiply and add
        // on a target without FMA (this crate is built for the baseline).
        y = (f32::from(c) * EXPAND) * k + y;
    }
    round_to_u8(y * 255.0)
}

/// `v.round() as u8` (half away from zero, saturating; NaN → 0) without
/// the library call: clamp, truncate, then step up on a fraction ≥ ½
/// (both exact for values in [0, 255]).
#[inline(always)]
fn round_to_u8(v: f32) -> u8 {
    let v = v.clamp(0.0, 255.0);
    let t = v as i32;
    (t + i32::from(v - t as f32 >= 0.5)) as u8
}

/// The frame's grey levels, equal to `image.to_luma8()`.
pub fn to_luma8(image: &DynamicImage) -> GrayImage {
    match image {
        DynamicImage::ImageRgb8(rgb) => {
            let w = srgb_luma_weights();
            let grey: Vec<u8> = rgb.as_raw().as_chunks::<3>().0.iter().map(|&p| luma(p, w)).collect();
            // The buffer holds width × height pixels by construction.
            GrayImage::from_raw(rgb.width(), rgb.height(), grey).unwrap_or_else(|| image.to_luma8())
        }
        other => other.to_luma8(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every 8-bit colour: the same grey level as `image`'s conversion.
    #[test]
    fn every_rgb_colour_gives_the_grey_level_of_image() {
        let (w, h) = (4096u32, 4096u32);
        let mut all = Vec::with_capacity(3 * (w * h) as usize);
        for c in 0..(w * h) {
            all.extend_from_slice(&[(c >> 16) as u8, (c >> 8) as u8, c as u8]);
        }
        let image = DynamicImage::ImageRgb8(image::RgbImage::from_raw(w, h, all).expect("4096² RGB"));
        let (ours, theirs) = (to_luma8(&image), image.to_luma8());
        let first = ours.as_raw().iter().zip(theirs.as_raw()).position(|(a, b)| a != b);
        assert_eq!(first, None, "first colour that differs: {:06x}", first.unwrap_or(0));
        assert_eq!(ours.dimensions(), theirs.dimensions());
    }

    #[test]
    fn other_layouts_and_rounding_edges() {
        let grey = DynamicImage::ImageLuma8(GrayImage::from_raw(2, 1, vec![7, 250]).expect("2×1"));
        assert_eq!(to_luma8(&grey).as_raw(), &vec![7, 250]);
        for (v, r) in [(0.49999997f32, 0u8), (0.5, 1), (1.5, 2), (254.5, 255), (254.49998, 254), (255.7, 255), (-3.0, 0), (f32::NAN, 0)] {
            assert_eq!(round_to_u8(v), r, "{v}");
            assert_eq!(round_to_u8(v), v.round() as u8, "{v}");
        }
    }
}
