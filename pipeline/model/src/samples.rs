//! Training samples — what a data builder must provide — and the input
//! conventions shared by training and serving.
//!
//! Units and frames: image coordinates are full-image pixels (x right, y
//! down) and their time derivatives (px/s, px/s²); 3-D quantities are in the
//! rig frame (m, m/s, m/s²); times are seconds. Crops are full-resolution
//! `crop_px × crop_px` windows; boxes are `(cx, cy, w, h)` normalised to the
//! crop (0..1 from its top-left corner).

use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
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
