//! Typed inputs and outputs of the serving graph ([`crate::arch::serving`]),
//! shared by ONNX Runtime inference and the candle reference forward.

use serde::{Deserialize, Serialize};

use crate::arch::{RAY_DIM, X2_DIM, X3_DIM};
use crate::config::ModelConfig;
use crate::error::{ModelError, Result};

/// A placeholder `pixel_ray` row for calls that read only the detector's
/// outputs (no camera at hand): finite, so every output stays finite, but
/// its X3 and forecasts mean nothing.
pub const NEUTRAL_RAY: [f32; RAY_DIM] = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 1e-3];

/// One batch of crops to run the whole model on. Every field holds `batch` entries.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServingInput {
    /// `batch × 3 × crop_px × crop_px`, from [`crate::samples::rgb_to_input`].
    pub rgb: Vec<f32>,
    /// `batch × crop_px × crop_px`, from [`crate::samples::events_to_input`].
    pub event: Vec<f32>,
    /// Full-image pixel of each crop's top-left corner.
    pub crop_origin_px: Vec<[f32; 2]>,
    /// ORB-measured (u, v, u̇, v̇, ü, v̈) per crop (zeros when unknown).
    pub x2_orb: Vec<[f32; 6]>,
    /// Seconds since each track started.
    pub track_time_s: Vec<f32>,
    /// The viewing ray at each crop's centre (see [`crate::arch::heads::f3`]
    /// and `uavcast_geometry::PixelRay::to_row`).
    pub pixel_ray: Vec<[f32; RAY_DIM]>,
    /// Models with a shape head ([`crate::arch::shape`]): `batch ×
    /// crop_px²` size-normalised crops from [`crate::samples::shape_crop`]
    /// (empty: none for any crop, all zeros).
    pub shape_crop: Vec<f32>,
    /// `batch × size_classes` size-class probabilities of each crop's track
    /// (empty: uniform).
    pub size_prior: Vec<f32>,
    /// Per crop, how far f3 takes its size class from `size_prior` rather
    /// than the detector, 0..1 (empty: 0, the detector's).
    pub size_prior_weight: Vec<f32>,
}

impl ServingInput {
    /// Number of crops.
    pub fn batch(&self) -> usize {
        self.crop_origin_px.len()
    }

    /// Checks every length against `cfg`.
    pub fn validate(&self, cfg: &ModelConfig) -> Result<()> {
        let (b, n) = (self.batch(), cfg.crop_px * cfg.crop_px);
        let checks = [
            ("rgb", 3 * n * b, self.rgb.len()),
            ("event", n * b, self.event.len()),
            ("x2_orb", b, self.x2_orb.len()),
            ("track_time_s", b, self.track_time_s.len()),
            ("pixel_ray", b, self.pixel_ray.len()),
        ];
        if b == 0 {
            return Err(ModelError::InputSize { what: "crop_origin_px".into(), expected: 1, actual: 0 });
        }
        for (what, expected, actual) in checks {
            if expected != actual {
                return Err(ModelError::InputSize { what: what.into(), expected, actual });
            }
        }
        if let Some(h) = &cfg.shape_head {
            let shape_checks = [
                ("shape_crop", h.crop_px * h.crop_px * b, self.shape_crop.len()),
                ("size_prior", h.size_classes * b, self.size_prior.len()),
                ("size_prior_weight", b, self.size_prior_weight.len()),
            ];
            for (what, expected, actual) in shape_checks {
                if actual != 0 && expected != actual {
                    return Err(ModelError::InputSize { what: what.into(), expected, actual });
                }
            }
            if self.size_prior_weight.iter().any(|w| !(0.0..=1.0).contains(w)) || self.size_prior.iter().any(|p| !p.is_finite()) {
                return Err(ModelError::InvalidConfig("size_prior_weight must lie in [0, 1] and size_prior be finite".into()));
            }
        }
        Ok(())
    }

    /// The shape head's three inputs, flattened, with the defaults for
    /// empty fields (zero crops, uniform prior, weight 0); `None` for a
    /// model without a shape head.
    pub fn shape_inputs(&self, cfg: &ModelConfig) -> Option<(Vec<f32>, Vec<f32>, Vec<f32>)> {
        let h = cfg.shape_head.as_ref()?;
        let b = self.batch();
        let or = |v: &Vec<f32>, n: usize, fill: f32| if v.is_empty() { vec![fill; n] } else { v.clone() };
        Some((
            or(&self.shape_crop, b * h.crop_px * h.crop_px, 0.0),
            or(&self.size_prior, b * h.size_classes, 1.0 / h.size_classes as f32),
            or(&self.size_prior_weight, b, 0.0),
        ))
    }

    /// `x2_orb` flattened row-major.
    pub fn x2_orb_flat(&self) -> Vec<f32> {
        self.x2_orb.iter().flatten().copied().collect()
    }

    /// `pixel_ray` flattened row-major.
    pub fn pixel_ray_flat(&self) -> Vec<f32> {
        self.pixel_ray.iter().flatten().copied().collect()
    }

    /// `crop_origin_px` flattened row-major.
    pub fn crop_origin_flat(&self) -> Vec<f32> {
        self.crop_origin_px.iter().flatten().copied().collect()
    }
}

/// One horizon of a forecast.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Forecast {
    /// Seconds ahead.
    pub horizon_s: f32,
    /// Position, rig frame, metres.
    pub position_m: [f32; 3],
    /// Per-axis standard deviation, metres.
    pub sigma_m: f32,
}

/// Everything the model says about one query of one crop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueryOutput {
    /// Query index.
    pub query: usize,
    /// Probability that this query is an object.
    pub object_prob: f32,
    /// Class logits (`num_classes + 1`; the last is "no object").
    pub class_logits: Vec<f32>,
    /// Box `(cx, cy, w, h)` in crop units.
    pub box_cxcywh: [f32; 4],
    /// X2 (pixels, px/s, px/s²).
    pub x2: [f32; 6],
    /// X3 (m, m/s, m/s², rig frame).
    pub x3: [f32; 9],
    /// Forecasts at the configured horizons.
    pub forecasts: Vec<Forecast>,
}

/// Raw outputs of one serving call, row-major, with their sizes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServingOutput {
    /// Crops.
    pub batch: usize,
    /// Queries per crop M.
    pub queries: usize,
    /// Horizons (seconds) of the forecasts.
    pub horizons_s: Vec<f32>,
    /// `[B, M, C + 1]`.
    pub class_logits: Vec<f32>,
    /// `[B, M, 4]`.
    pub boxes: Vec<f32>,
    /// `[B, M]`.
    pub object_prob: Vec<f32>,
    /// `[B, M, 6]`.
    pub x2: Vec<f32>,
    /// `[B, M, 9]`.
    pub x3: Vec<f32>,
    /// `[B, M, K, 3]`.
    pub future_position_m: Vec<f32>,
    /// `[B, M, K]`.
    pub future_sigma_m: Vec<f32>,
    /// `[B, S]` the shape head's logits of each crop's `shape_crop` (empty
    /// for models without one).
    pub shape_logits: Vec<f32>,
}

fn arr<const N: usize>(s: &[f32]) -> [f32; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&s[..N]);
    a
}

impl ServingOutput {
    /// Every output as `(name, values)`, in [`crate::arch::SERVING_OUTPUTS`]
    /// order, then `shape_logits` (empty without a shape head).
    pub fn fields(&self) -> Vec<(&'static str, &[f32])> {
        vec![
            ("class_logits", &self.class_logits),
            ("boxes", &self.boxes),
            ("object_prob", &self.object_prob),
            ("x2", &self.x2),
            ("x3", &self.x3),
            ("future_position_m", &self.future_position_m),
            ("future_sigma_m", &self.future_sigma_m),
            ("shape_logits", &self.shape_logits),
        ]
    }

    /// Mutable access by output name.
    pub(crate) fn field_mut(&mut self, name: &str) -> Option<&mut Vec<f32>> {
        Some(match name {
            "class_logits" => &mut self.class_logits,
            "boxes" => &mut self.boxes,
            "object_prob" => &mut self.object_prob,
            "x2" => &mut self.x2,
            "x3" => &mut self.x3,
            "future_position_m" => &mut self.future_position_m,
            "future_sigma_m" => &mut self.future_sigma_m,
            "shape_logits" => &mut self.shape_logits,
            _ => return None,
        })
    }

    /// Query `m` of crop `b`.
    pub fn query(&self, b: usize, m: usize) -> Option<QueryOutput> {
        if b >= self.batch || m >= self.queries {
            return None;
        }
        let i = b * self.queries + m;
        let k = self.horizons_s.len();
        let c1 = self.class_logits.len() / (self.batch * self.queries).max(1);
        let forecasts = (0..k)
            .map(|h| Forecast {
                horizon_s: self.horizons_s[h],
                position_m: arr(&self.future_position_m[(i * k + h) * 3..]),
                sigma_m: self.future_sigma_m[i * k + h],
            })
            .collect();
        Some(QueryOutput {
            query: m,
            object_prob: self.object_prob[i],
            class_logits: self.class_logits[i * c1..(i + 1) * c1].to_vec(),
            box_cxcywh: arr(&self.boxes[i * 4..]),
            x2: arr(&self.x2[i * X2_DIM..]),
            x3: arr(&self.x3[i * X3_DIM..]),
            forecasts,
        })
    }

    /// The shape head's size-class logits of crop `b` (`None` without a shape head).
    pub fn shape_logits_of(&self, b: usize) -> Option<&[f32]> {
        let s = self.shape_logits.len() / self.batch.max(1);
        (s > 0 && b < self.batch).then(|| &self.shape_logits[b * s..(b + 1) * s])
    }

    /// The most confident query of crop `b`.
    pub fn best_query(&self, b: usize) -> Option<QueryOutput> {
        let row = self.object_prob.get(b * self.queries..(b + 1) * self.queries)?;
        let (m, _) = row.iter().enumerate().max_by(|x, y| x.1.total_cmp(y.1))?;
        self.query(b, m)
    }
}
