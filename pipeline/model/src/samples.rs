//! Training samples — what a data builder must provide — and the input
//! conventions shared by training and serving.
//!
//! Units and frames: image coordinates are full-image pixels (x right, y
//! down) and their time derivatives (px/s, px/s²); 3-D quantities are in the
//! rig frame (m, m/s, m/s²); times are seconds. Crops are full-resolution
//! `crop_px × crop_px` windows; boxes are `(cx, cy, w, h)` normalised to the
//! crop (0..1 from its top-left corner).

use serde::{Deserialize, Serialize};

use crate::config::{ModelConfig, ShapeHeadConfig};
use crate::error::{ModelError, Result};

/// One annotated object in a detector crop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxTarget {
    /// `(cx, cy, w, h)` normalised to the crop.
    pub cxcywh: [f32; 4],
    /// Class index, `0..num_classes`.
    pub class: usize,
}

/// Stage 1: a crop pair and its (pseudo-)boxes (empty: no drone in the crop).
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionSample {
    /// `3 × crop_px × crop_px` channel-first values from [`rgb_to_input`].
    pub rgb: Vec<f32>,
    /// `crop_px × crop_px` values from [`events_to_input`].
    pub event: Vec<f32>,
    /// Objects in the crop (at most `num_queries`).
    pub boxes: Vec<BoxTarget>,
}

/// Stage 2: inputs and targets of f2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stage2Sample {
    /// Detected box centre, full-image pixels (from the stage-1 model on this frame).
    pub centre_px: [f32; 2],
    /// X2_ORB: ORB-measured (u, v, u̇, v̇, ü, v̈) of the target.
    pub x2_orb: [f32; 6],
    /// X2 pseudo-label: the projected LiDAR trajectory state (u, v, u̇, v̇, ü, v̈).
    pub x2_target: [f32; 6],
}

/// Stage 3: inputs and targets of f3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage3Sample {
    /// X2 as predicted by the trained f2 on this frame.
    pub x2: [f32; 6],
    /// Detected box (w, h), pixels.
    pub box_size_px: [f32; 2],
    /// Softmax of the matched query's class logits (`num_classes + 1`).
    pub class_prob: Vec<f32>,
    /// The viewing ray at a reference pixel near X2's (see
    /// [`crate::arch::heads::f3`]).
    pub pixel_ray: [f32; crate::arch::RAY_DIM],
    /// X3 pseudo-label: 3-D position, velocity, acceleration (rig frame).
    pub x3_target: [f32; 9],
}

/// A future position the motion head must forecast.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FutureTarget {
    /// Horizon, seconds after the sample's frame (positive).
    pub horizon_s: f32,
    /// Pseudo-label position at that time, rig frame, metres.
    pub position_m: [f32; 3],
}

/// Motion head: the current estimates and the positions that followed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionSample {
    /// X3 as estimated on this frame (first three entries: current position).
    pub x3: [f32; 9],
    /// X2 as estimated on this frame.
    pub x2: [f32; 6],
    /// X2_ORB on this frame.
    pub x2_orb: [f32; 6],
    /// Seconds since the track started.
    pub track_time_s: f32,
    /// Future positions (any horizons; typically 1..5 s).
    pub futures: Vec<FutureTarget>,
}

/// The shape head: a size-normalised crop ([`shape_crop`]) and its log's
/// label-free size class.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeSample {
    /// `crop_px²` values from [`shape_crop`].
    pub crop: Vec<f32>,
    /// Airframe size class, `0..size_classes`.
    pub size_class: usize,
    /// The box side the crop was cut for, px (its apparent size).
    pub box_side_px: f32,
    /// Loss weight (the trainer balances the classes within apparent-size bins).
    pub weight: f32,
}

/// All samples of one training run; stages with no samples are skipped.
#[derive(Debug, Clone, Default)]
pub struct TrainingSet {
    /// Stage 1.
    pub detection: Vec<DetectionSample>,
    /// Stage 2.
    pub stage2: Vec<Stage2Sample>,
    /// Stage 3.
    pub stage3: Vec<Stage3Sample>,
    /// Motion head.
    pub motion: Vec<MotionSample>,
    /// The shape head.
    pub shape: Vec<ShapeSample>,
}

/// Interleaved 8-bit RGB (`crop_px² × 3`, row-major) → channel-first model
/// input, each value `u8 / 127.5 − 1`.
pub fn rgb_to_input(cfg: &ModelConfig, rgb_hwc: &[u8]) -> Result<Vec<f32>> {
    let n = cfg.crop_px * cfg.crop_px;
    if rgb_hwc.len() != 3 * n {
        return Err(ModelError::InputSize { what: "RGB crop (HWC u8)".into(), expected: 3 * n, actual: rgb_hwc.len() });
    }
    let mut out = vec![0.0; 3 * n];
    for (i, px) in rgb_hwc.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * n + i] = f32::from(px[c]) / 127.5 - 1.0;
        }
    }
    Ok(out)
}

/// Signed per-pixel event counts (`crop_px²`, row-major, as in the vision
/// crate's event frame) → model input `clamp(count / event_count_scale, −1, 1)`
/// (all zeros for a model without event cues, `cfg.use_events == false`).
pub fn events_to_input(cfg: &ModelConfig, counts: &[i8]) -> Result<Vec<f32>> {
    let n = cfg.crop_px * cfg.crop_px;
    if counts.len() != n {
        return Err(ModelError::InputSize { what: "event crop".into(), expected: n, actual: counts.len() });
    }
    if !cfg.use_events {
        return Ok(vec![0.0; n]);
    }
    Ok(counts.iter().map(|&c| (f32::from(c) / cfg.event_count_scale).clamp(-1.0, 1.0)).collect())
}

/// The shape head's input ([`crate::arch::shape`]): the grey window of side
/// `context · box_side_px` centred on `centre_px` of an interleaved 8-bit RGB
/// image, area-resampled (4 × 4 bilinear sub-samples per cell) to
/// `crop_px × crop_px` (pixels outside the image repeat its edge), minus the
/// median of the crop's border cells, divided by (its standard deviation +
/// 2 grey levels). With `head.reframe` that window only finds the target:
/// the crop is cut again about the centroid of its contrast (|grey − border
/// median| above three border deviations), `REFRAME_SIDE_PER_RMS` times its
/// RMS radius across (within ½–2× the first window), so the framing comes
/// from the pixels, not from the box and centre a detector gave. `None` for
/// an image of the wrong length, an empty image or a non-finite or
/// non-positive box.
pub fn shape_crop(head: &ShapeHeadConfig, rgb_hwc: &[u8], width: usize, height: usize, centre_px: [f64; 2], box_side_px: f64) -> Option<Vec<f32>> {
    if width == 0 || height == 0 || rgb_hwc.len() != 3 * width * height {
        return None;
    }
    if !(box_side_px.is_finite() && box_side_px > 0.0 && centre_px.iter().all(|v| v.is_finite())) {
        return None;
    }
    let side = f64::from(head.context) * box_side_px.max(1.0);
    let first = resample_grey(rgb_hwc, width, height, centre_px, side, head.crop_px);
    if !head.reframe {
        return Some(normalise(&first, head.crop_px));
    }
    let p = head.crop_px;
    let (median, deviation) = border_median_and_deviation(&first, p);
    let threshold = 3.0 * deviation + 1.0;
    let cell = side / p as f64;
    let (x0, y0) = (centre_px[0] - side / 2.0, centre_px[1] - side / 2.0);
    let (mut w_sum, mut x_sum, mut y_sum) = (0.0, 0.0, 0.0);
    let mut points = Vec::new();
    for (i, v) in first.iter().enumerate() {
        let w = ((v - median).abs() - threshold).max(0.0);
        if w > 0.0 {
            let (x, y) = (x0 + ((i % p) as f64 + 0.5) * cell, y0 + ((i / p) as f64 + 0.5) * cell);
            w_sum += w;
            x_sum += w * x;
            y_sum += w * y;
            points.push((w, x, y));
        }
    }
    if w_sum <= 0.0 {
        return Some(normalise(&first, p));
    }
    let (cx, cy) = (x_sum / w_sum, y_sum / w_sum);
    let rms = (points.iter().map(|(w, x, y)| w * ((x - cx).powi(2) + (y - cy).powi(2))).sum::<f64>() / w_sum).sqrt();
    let side2 = (REFRAME_SIDE_PER_RMS * rms).clamp(0.5 * side, 2.0 * side);
    Some(normalise(&resample_grey(rgb_hwc, width, height, [cx, cy], side2, p), p))
}

/// A reframed shape crop is this many RMS radii of the target's contrast
/// across: about three sides of a compact blob (RMS radius ≈ 0.35 of its side).
pub const REFRAME_SIDE_PER_RMS: f64 = 8.5;

/// Grey levels of the `side`-px window about `centre_px`, area-resampled to `p × p`.
fn resample_grey(rgb_hwc: &[u8], width: usize, height: usize, centre_px: [f64; 2], side: f64, p: usize) -> Vec<f64> {
    const SUB: usize = 4;
    let (x0, y0) = (centre_px[0] - side / 2.0, centre_px[1] - side / 2.0);
    let grey_at = |x: usize, y: usize| {
        let i = (y * width + x) * 3;
        0.299 * f64::from(rgb_hwc[i]) + 0.587 * f64::from(rgb_hwc[i + 1]) + 0.114 * f64::from(rgb_hwc[i + 2])
    };
    let grey = |x: f64, y: f64| {
        let x = x.clamp(0.0, (width - 1) as f64);
        let y = y.clamp(0.0, (height - 1) as f64);
        let (xi, yi) = (x.floor() as usize, y.floor() as usize);
        let (xj, yj) = ((xi + 1).min(width - 1), (yi + 1).min(height - 1));
        let (fx, fy) = (x - xi as f64, y - yi as f64);
        grey_at(xi, yi) * (1.0 - fx) * (1.0 - fy) + grey_at(xj, yi) * fx * (1.0 - fy) + grey_at(xi, yj) * (1.0 - fx) * fy + grey_at(xj, yj) * fx * fy
    };
    let cell = side / p as f64;
    let mut out = vec![0.0f64; p * p];
    for oy in 0..p {
        for ox in 0..p {
            let mut acc = 0.0;
            for sy in 0..SUB {
                for sx in 0..SUB {
                    let x = x0 + (ox as f64 + (sx as f64 + 0.5) / SUB as f64) * cell;
                    let y = y0 + (oy as f64 + (sy as f64 + 0.5) / SUB as f64) * cell;
                    acc += grey(x, y);
                }
            }
            out[oy * p + ox] = acc / (SUB * SUB) as f64;
        }
    }
    out
}

/// The median of the crop's border cells and their median absolute deviation.
fn border_median_and_deviation(crop: &[f64], p: usize) -> (f64, f64) {
    let mut border: Vec<f64> = (0..p * p).filter(|i| i / p == 0 || i / p == p - 1 || i % p == 0 || i % p == p - 1).map(|i| crop[i]).collect();
    border.sort_by(f64::total_cmp);
    let median = border[border.len() / 2];
    let mut dev: Vec<f64> = border.iter().map(|v| (v - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    (median, dev[dev.len() / 2])
}

/// Minus the border median, over (the standard deviation + 2 grey levels).
fn normalise(crop: &[f64], p: usize) -> Vec<f32> {
    let (median, _) = border_median_and_deviation(crop, p);
    let mean = crop.iter().sum::<f64>() / crop.len() as f64;
    let std = (crop.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / crop.len() as f64).sqrt();
    crop.iter().map(|v| ((v - median) / (std + 2.0)) as f32).collect()
}

impl DetectionSample {
    /// Checks sizes and box ranges against `cfg`.
    pub fn validate(&self, cfg: &ModelConfig) -> Result<()> {
        let n = cfg.crop_px * cfg.crop_px;
        if self.rgb.len() != 3 * n {
            return Err(ModelError::InputSize { what: "DetectionSample.rgb".into(), expected: 3 * n, actual: self.rgb.len() });
        }
        if self.event.len() != n {
            return Err(ModelError::InputSize { what: "DetectionSample.event".into(), expected: n, actual: self.event.len() });
        }
        if self.boxes.len() > cfg.num_queries {
            return Err(ModelError::InvalidConfig(format!(
                "a crop has {} boxes but the decoder has only {} queries",
                self.boxes.len(),
                cfg.num_queries
            )));
        }
        for b in &self.boxes {
            if b.class >= cfg.num_classes || b.cxcywh.iter().any(|v| !(0.0..=1.0).contains(v)) {
                return Err(ModelError::InvalidConfig(format!(
                    "box {:?} class {} outside [0, 1] / 0..{}",
                    b.cxcywh, b.class, cfg.num_classes
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head() -> ShapeHeadConfig {
        ShapeHeadConfig { crop_px: 8, context: 3.0, hidden: vec![4], size_classes: 2, reframe: false }
    }

    /// A grey image with a dark square of side `side` px centred at `c`.
    fn image(w: usize, h: usize, c: [f64; 2], side: f64) -> Vec<u8> {
        let mut rgb = vec![200u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                if (x as f64 + 0.5 - c[0]).abs() < side / 2.0 && (y as f64 + 0.5 - c[1]).abs() < side / 2.0 {
                    rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].fill(20);
                }
            }
        }
        rgb
    }

    #[test]
    fn the_shape_crop_scales_with_the_box_so_apparent_size_drops_out() {
        let (w, h) = (120, 80);
        // The same square at two apparent sizes, each cropped for its own box.
        let small = shape_crop(&head(), &image(w, h, [40.0, 40.0], 6.0), w, h, [40.0, 40.0], 6.0).unwrap();
        let large = shape_crop(&head(), &image(w, h, [60.0, 40.0], 18.0), w, h, [60.0, 40.0], 18.0).unwrap();
        assert_eq!(small.len(), 64);
        let cos = |a: &[f32], b: &[f32]| {
            let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            dot / (a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt())
        };
        // Dark centre, background at 0 after the border median.
        assert!(small[3 * 8 + 3] < -1.0 && small[0].abs() < 1e-6, "{small:?}");
        // Cropped for a box three times too large, the square shrinks in the crop.
        let wrong = shape_crop(&head(), &image(w, h, [40.0, 40.0], 6.0), w, h, [40.0, 40.0], 18.0).unwrap();
        let (same, other) = (cos(&small, &large), cos(&small, &wrong));
        assert!(same > 0.95 && other < 0.9, "cosine similarity: same shape {same}, wrong box {other}");
    }

    #[test]
    fn a_reframed_crop_takes_its_framing_from_the_pixels_not_the_box() {
        let (w, h) = (160, 100);
        let head = ShapeHeadConfig { crop_px: 16, reframe: true, ..head() };
        let img = image(w, h, [70.0, 50.0], 8.0);
        let cos = |a: &[f32], b: &[f32]| {
            let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            dot / (a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt())
        };
        let exact = shape_crop(&head, &img, w, h, [70.0, 50.0], 8.0).unwrap();
        // A detector's box 2 px off and 25 % too large: reframed, the crop
        // hardly changes; without reframing it does.
        let off = shape_crop(&head, &img, w, h, [72.0, 49.0], 10.0).unwrap();
        let plain = ShapeHeadConfig { reframe: false, ..head.clone() };
        let (a, b) = (shape_crop(&plain, &img, w, h, [70.0, 50.0], 8.0).unwrap(), shape_crop(&plain, &img, w, h, [72.0, 49.0], 10.0).unwrap());
        let (reframed, not) = (cos(&exact, &off), cos(&a, &b));
        assert!(reframed > 0.97 && reframed > not + 0.05, "reframed {reframed}, plain {not}");
        // A blank image has no contrast to frame: the first window stands.
        let blank = vec![90u8; 3 * w * h];
        assert!(shape_crop(&head, &blank, w, h, [70.0, 50.0], 8.0).unwrap().iter().all(|v| *v == 0.0));
    }

    #[test]
    fn the_shape_crop_refuses_bad_input_and_repeats_the_edge_outside_the_image() {
        let (w, h) = (32, 24);
        let img = image(w, h, [2.0, 2.0], 4.0);
        assert!(shape_crop(&head(), &img[1..], w, h, [2.0, 2.0], 4.0).is_none());
        assert!(shape_crop(&head(), &img, w, h, [2.0, 2.0], f64::NAN).is_none());
        assert!(shape_crop(&head(), &img, w, h, [2.0, 2.0], 0.0).is_none());
        let c = shape_crop(&head(), &img, w, h, [2.0, 2.0], 4.0).unwrap();
        assert!(c.iter().all(|v| v.is_finite()));
    }
}
