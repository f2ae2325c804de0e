//! Spatial contrast cue for a small target that does not move: the pixels
//! that stand out of their own neighbourhood in one frame.
//!
//! Why beside [`crate::foreground`]: a running background learns whatever
//! the camera saw from the stream's first frame on, so a drone that hovers
//! there from the start is background until it moves. A drone a few pixels
//! wide against sky or smooth ground is instead a compact patch much darker
//! (or, lit at night, brighter) than the pixels around it. Each pixel's
//! grey level is compared with the mean and σ of a square box around it
//! (side `2·radius_px + 1`, clipped at the image border): a pixel is
//! salient beyond `threshold_sigma` box σ (σ floored at `min_sigma`).
//! The box is large against a drone, so the drone's own pixels move its
//! mean little; along a straight edge half the box is the other side, so
//! its σ is large and an edge pixel seldom passes. Texture raises σ too: on
//! foliage or a façade nothing is salient, as it should be for a cue that
//! only proposes where to look.
//!
//! Box sums (of grey levels and of their squares) slid along columns and
//! rows make the cost a few integer operations per pixel, whatever the box. The result is an [`EventFrame`]
//! grid of signed z-scores (rounded, clamped to ±127; 0 = not salient), as
//! the foreground cue writes it, so [`EventFrame::blobs`] groups it.

use crate::error::VisionError;
use crate::events::EventFrame;
use crate::image::GrayView;

/// Parameters of [`SaliencyMap`].
#[derive(Debug, Clone, PartialEq)]
pub struct SaliencyConfig {
    /// Half side of the box a pixel is compared with, px.
    pub radius_px: usize,
    /// A pixel is salient beyond this many box σ from the box mean.
    pub threshold_sigma: f32,
    /// Floor of the box σ, grey levels (quantisation, compression).
    pub min_sigma: f32,
}

impl Default for SaliencyConfig {
    fn default() -> Self {
        Self { radius_px: 24, threshold_sigma: 4.0, min_sigma: 3.0 }
    }
}

impl SaliencyConfig {
    fn validate(&self) -> Result<(), VisionError> {
        if self.radius_px == 0 || self.radius_px > 512 {
            return Err(VisionError::invalid("radius_px", format!("must lie in 1..=512, got {}", self.radius_px)));
        }
        for (name, v) in [("threshold_sigma", self.threshold_sigma), ("min_sigma", self.min_sigma)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(VisionError::invalid(name, format!("must be positive, got {v}")));
            }
        }
        Ok(())
    }
}

/// The box sums' buffers, kept between frames so a stream reuses them.
pub struct SaliencyMap {
    cfg: SaliencyConfig,
    /// Per column, the sums of grey levels and of their squares over the
    /// box's rows (at most 1025 · 255² < 2³²).
    column_sum: Vec<u32>,
    column_sum_sq: Vec<u32>,
}

impl SaliencyMap {
    /// A map with these parameters.
    pub fn new(cfg: SaliencyConfig) -> Result<Self, VisionError> {
        cfg.validate()?;
        Ok(Self { cfg, column_sum: Vec::new(), column_sum_sq: Vec::new() })
    }

    /// The parameters.
    pub fn config(&self) -> &SaliencyConfig {
        &self.cfg
    }

    /// The salient pixels of `gray`.
    pub fn compute(&mut self, gray: GrayView<'_>) -> Result<EventFrame, VisionError> {
        let mut frame = EventFrame::empty(1, 1)?;
        self.compute_into(gray, &mut frame)?;
        Ok(frame)
    }

    /// As [`SaliencyMap::compute`], writing into `frame` (resized as needed).
    pub fn compute_into(&mut self, gray: GrayView<'_>, frame: &mut EventFrame) -> Result<(), VisionError> {
        gray.validate()?;
        let (w, h) = (gray.width(), gray.height());
        let scores = frame.resize_for_overwrite(w, h)?;
        let r = self.cfg.radius_px;
        let k2 = f64::from(self.cfg.threshold_sigma).powi(2);
        let min_var = f64::from(self.cfg.min_sigma).powi(2);
        // Column sums over the box's rows, slid down the image.
        let (cols, cols_sq) = (&mut self.column_sum, &mut self.column_sum_sq);
        cols.clear();
        cols.resize(w, 0);
        cols_sq.clear();
        cols_sq.resize(w, 0);
        let add_row = |cols: &mut [u32], cols_sq: &mut [u32], y: usize, sign_add: bool| {
            for ((c, c2), &v) in cols.iter_mut().zip(cols_sq.iter_mut()).zip(gray.row_unchecked(y)) {
                let v = u32::from(v);
                if sign_add {
                    *c += v;
                    *c2 += v * v;
                } else {
                    *c -= v;
                    *c2 -= v * v;
                }
            }
        };
        for y in 0..r.min(h) {
            add_row(cols, cols_sq, y, true);
        }
        for y in 0..h {
            // The box's rows are y0..y1: row y + r enters, row y − r − 1 leaves.
            if y + r < h {
                add_row(cols, cols_sq, y + r, true);
            }
            if y > r {
                add_row(cols, cols_sq, y - r - 1, false);
            }
            let rows = (y + r + 1).min(h) - y.saturating_sub(r);
            let row = gray.row_unchecked(y);
            let out = &mut scores[y * w..(y + 1) * w];
            // Sums over the box's columns x0..x1, slid along the row (u64:
            // a box of 1025² pixels at 255² overflows u32).
            let (mut s, mut s2) = (0u64, 0u64);
            for x in 0..r.min(w) {
                s += u64::from(cols[x]);
                s2 += u64::from(cols_sq[x]);
            }
            for x in 0..w {
                if x + r < w {
                    s += u64::from(cols[x + r]);
                    s2 += u64::from(cols_sq[x + r]);
                }
                if x > r {
                    s -= u64::from(cols[x - r - 1]);
                    s2 -= u64::from(cols_sq[x - r - 1]);
                }
                let n = ((x + r + 1).min(w) - x.saturating_sub(r)) * rows;
                // Exact in integers: n·d = n·I − S and n²·var = n·S2 − S².
                let (n, s, s2) = (n as i64, s as i64, s2 as i64);
                let nd = n * i64::from(row[x]) - s;
                let n2_var = (n * s2 - s * s) as f64;
                let n2_floor = min_var * (n * n) as f64;
                let n2_var = n2_var.max(n2_floor);
                let nd2 = (nd * nd) as f64;
                // Written for every pixel (the frame is not cleared first).
                out[x] = if nd2 > k2 * n2_var { z_score(nd as f64 / n2_var.sqrt()) } else { 0 };
            }
        }
        Ok(())
    }
}

/// `z` rounded half away from zero and clamped to ±127.
fn z_score(z: f64) -> i8 {
    z.clamp(-127.0, 127.0).round() as i8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::BlobConfig;

    /// A sky gradient with deterministic ±4-level noise.
    fn sky(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let r = (i as u64).wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (150 + (i / w) / 4 + ((r >> 33) % 9) as usize - 4) as u8
            })
            .collect()
    }

    fn blobs(f: &EventFrame) -> Vec<crate::events::EventBlob> {
        f.blobs(&BlobConfig { link_radius: 2, min_pixels: 3 }).unwrap()
    }

    #[test]
    fn a_still_dark_target_on_sky_is_salient_and_the_sky_is_not() {
        let (w, h) = (160, 120);
        let mut img = sky(w, h);
        let mut m = SaliencyMap::new(SaliencyConfig::default()).unwrap();
        assert!(blobs(&m.compute(GrayView::from_packed(w, h, &img).unwrap()).unwrap()).is_empty());
        for y in 60..66 {
            for x in 100..107 {
                img[y * w + x] = 60;
            }
        }
        let b = blobs(&m.compute(GrayView::from_packed(w, h, &img).unwrap()).unwrap());
        assert_eq!(b.len(), 1, "{b:?}");
        assert!((b[0].centroid[0] - 103.0).abs() < 1.0 && (b[0].centroid[1] - 62.5).abs() < 1.0, "{:?}", b[0]);
        assert!(b[0].negative_events > 0 && b[0].positive_events == 0);
    }

    #[test]
    fn a_straight_edge_is_not_salient() {
        // A dark roof line across the lower third of a sky.
        let (w, h) = (160, 120);
        let mut img = sky(w, h);
        for y in 80..h {
            for x in 0..w {
                img[y * w + x] = 50;
            }
        }
        let f = SaliencyMap::new(SaliencyConfig::default()).unwrap().compute(GrayView::from_packed(w, h, &img).unwrap()).unwrap();
        assert!(blobs(&f).is_empty(), "{:?}", blobs(&f));
    }

    #[test]
    fn a_lit_point_at_night_is_positive_and_the_border_is_handled() {
        let (w, h) = (40, 30);
        let mut img = vec![12u8; w * h];
        // A 2 × 2 light in the corner: its box is clipped by the border.
        for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            img[y * w + x] = 220;
        }
        let f = SaliencyMap::new(SaliencyConfig { radius_px: 8, ..Default::default() })
            .unwrap()
            .compute(GrayView::from_packed(w, h, &img).unwrap())
            .unwrap();
        let b = f.blobs(&BlobConfig { link_radius: 1, min_pixels: 1 }).unwrap();
        assert_eq!(b.len(), 1, "{b:?}");
        assert!(b[0].positive_events > 0 && b[0].negative_events == 0 && b[0].pixels == 4);
    }

    /// The slid box sums give what summing each pixel's box afresh gives,
    /// borders included, on noise with bright and dark specks.
    #[test]
    fn the_slid_sums_match_boxes_summed_afresh() {
        let (w, h, r) = (37, 23, 5);
        let cfg = SaliencyConfig { radius_px: r, threshold_sigma: 2.5, min_sigma: 1.0 };
        let mut img = sky(w, h);
        for (i, v) in img.iter_mut().enumerate() {
            if i % 53 == 7 {
                *v = 250;
            } else if i % 71 == 3 {
                *v = 5;
            }
        }
        let got = SaliencyMap::new(cfg.clone()).unwrap().compute(GrayView::from_packed(w, h, &img).unwrap()).unwrap();
        let (k2, floor) = (f64::from(cfg.threshold_sigma).powi(2), f64::from(cfg.min_sigma).powi(2));
        let mut salient = 0;
        for y in 0..h {
            for x in 0..w {
                let (mut n, mut s, mut s2) = (0i64, 0i64, 0i64);
                for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                    for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                        let v = i64::from(img[yy * w + xx]);
                        (n, s, s2) = (n + 1, s + v, s2 + v * v);
                    }
                }
                let nd = n * i64::from(img[y * w + x]) - s;
                let n2_var = ((n * s2 - s * s) as f64).max(floor * (n * n) as f64);
                let want = if ((nd * nd) as f64) > k2 * n2_var { (nd as f64 / n2_var.sqrt()).clamp(-127.0, 127.0).round() as i8 } else { 0 };
                assert_eq!(got.get(x, y), Some(want), "pixel ({x}, {y})");
                salient += usize::from(want != 0);
            }
        }
        assert!(salient > 10, "{salient} salient pixels: the comparison saw too few");
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(SaliencyMap::new(SaliencyConfig { radius_px: 0, ..Default::default() }).is_err());
        assert!(SaliencyMap::new(SaliencyConfig { threshold_sigma: f32::NAN, ..Default::default() }).is_err());
        assert!(SaliencyMap::new(SaliencyConfig { min_sigma: -1.0, ..Default::default() }).is_err());
    }
}
