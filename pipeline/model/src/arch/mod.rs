//! The architecture, written once against [`crate::graph::Graph`]:
//!
//! ```text
//! rgb [B,3,S,S] ─ patch embed ─┐                       ┌─ class logits [B,M,C+1]
//!                              ├ 2× encoder ─ fuse ─ DETR decoder ─┤
//! evt [B,1,S,S] ─ patch embed ─┘ (Mamba | transformer) └─ boxes [B,M,4]
//!   box centre/size (image px) + X2_ORB ─ f2 ─ X2 ─ f3 ─ X3 ─ motion head ─ positions, σ (K horizons)
//! ```
//!
//! [`detector`] is stage 1 alone (what the detector is trained on);
//! [`serving`] chains every stage for every query, in one graph, which is
//! what [`crate::export`] writes as `model.onnx`.

pub mod detr;
pub mod embed;
pub mod fusion;
pub mod heads;
pub mod layers;
pub mod mamba;
pub mod shape;
pub mod ssd;
pub mod transformer;

use crate::config::{EncoderKind, ModelConfig};
use crate::error::Result;
use crate::graph::Graph;

pub use detr::DetrOut;
pub use heads::{F3Out, MotionOut, RAY_DIM, X2_DIM, X3_DIM};

/// Stage 1: `rgb [B, 3, S, S]`, `event [B, 1, S, S]` → logits, boxes and the proposal logits.
pub fn detector<G: Graph>(g: &mut G, cfg: &ModelConfig, rgb: &G::T, event: &G::T) -> Result<DetrOut<G::T>> {
    let tokens = embed::dual_patch_embed(g, cfg, rgb, event)?;
    let enc = match cfg.encoder {
        EncoderKind::Mamba => mamba::mamba_encoder(g, cfg, &tokens)?,
        EncoderKind::TransformerEncoder => transformer::transformer_encoder(g, cfg, &tokens)?,
    };
    let fused = fusion::fuse(g, cfg, &enc)?;
    detr::detr_decoder(g, cfg, &fused)
}

/// Names of the serving graph's inputs, in order.
pub const SERVING_INPUTS: [&str; 6] = ["rgb", "event", "crop_origin_px", "x2_orb", "track_time_s", "pixel_ray"];
/// The inputs of models exported before stage 3 took the pixel's ray (they
/// still serve: [`crate::ort_runtime`] feeds what a model declares).
pub const LEGACY_SERVING_INPUTS: [&str; 5] = ["rgb", "event", "crop_origin_px", "x2_orb", "track_time_s"];
/// The inputs a model with a shape head takes after [`SERVING_INPUTS`]:
/// the size-normalised crop of the track's last detection, the track's
/// size-class probabilities and how far to use them (see [`shape`]).
pub const SHAPE_INPUTS: [&str; 3] = ["shape_crop", "size_prior", "size_prior_weight"];
/// The output a model with a shape head adds after [`SERVING_OUTPUTS`].
pub const SHAPE_OUTPUT: &str = "shape_logits";
/// Names of the serving graph's outputs, in order.
pub const SERVING_OUTPUTS: [&str; 7] =
    ["class_logits", "boxes", "object_prob", "x2", "x3", "future_position_m", "future_sigma_m"];

/// Every output of the serving graph.
pub struct ServingOut<T> {
    /// `[B, M, C + 1]`.
    pub class_logits: T,
    /// `[B, M, 4]` `(cx, cy, w, h)` in crop units.
    pub boxes: T,
    /// `[B, M]` probability that the query is an object (1 − p(no object)).
    pub object_prob: T,
    /// `[B, M, 6]` X2 per query (pixels, px/s, px/s²).
    pub x2: T,
    /// `[B, M, 9]` X3 per query (m, m/s, m/s², rig frame).
    pub x3: T,
    /// `[B, M, K, 3]` forecast positions at `cfg.horizons_s`, metres.
    pub future_position_m: T,
    /// `[B, M, K]` per-axis σ of those forecasts, metres (times the
    /// per-horizon calibration buffer `motion.sigma_scale`).
    pub future_sigma_m: T,
    /// `[B, S]` the shape head's size-class logits of `shape_crop` (models with one).
    pub shape_logits: Option<T>,
}

/// The shape head's inputs: `crop [B, P²]`, `size_prior [B, S]`, `weight [B, 1]`.
pub struct ShapeInputs<'a, T> {
    pub crop: &'a T,
    pub size_prior: &'a T,
    pub weight: &'a T,
}

/// Every stage for every query. Inputs: the two crops, `crop_origin_px [B, 2]`
/// (full-image pixel of the crop's top-left corner), `x2_orb [B, 6]`,
/// `track_time_s [B, 1]`, `pixel_ray [B, RAY_DIM]` (the viewing ray at the
/// crop's centre, see [`heads::f3`]); with a shape head, its inputs (f3
/// then reads the detector's class with the size the track's evidence
/// gives, [`shape::size_blend`]).
#[allow(clippy::too_many_arguments)]
pub fn serving<G: Graph>(
    g: &mut G,
    cfg: &ModelConfig,
    rgb: &G::T,
    event: &G::T,
    crop_origin_px: &G::T,
    x2_orb: &G::T,
    track_time_s: &G::T,
    pixel_ray: &G::T,
    shape_in: Option<ShapeInputs<'_, G::T>>,
) -> Result<ServingOut<G::T>> {
    let det = detector(g, cfg, rgb, event)?;
    let b = g.shape(rgb)[0];
    let (m, k, c1) = (cfg.num_queries, cfg.horizons_s.len(), cfg.num_classes + 1);
    let probs = g.softmax(&det.logits, 2)?;
    let no_obj = g.slice(&probs, 2, c1 - 1, c1)?;
    let object_prob = g.affine(&no_obj, -1.0, 1.0)?;
    let object_prob = g.reshape(&object_prob, &[b, m])?;

    let crop = cfg.crop_px as f32;
    let origin = g.reshape(crop_origin_px, &[b, 1, 2])?;
    let centre = g.slice(&det.boxes, 2, 0, 2)?;
    let centre = g.affine(&centre, crop, 0.0)?;
    let centre_px = g.add(&centre, &origin)?;
    let size = g.slice(&det.boxes, 2, 2, 4)?;
    let size_px = g.affine(&size, crop, 0.0)?;
    let orb = g.reshape(x2_orb, &[b, 1, X2_DIM])?;

    let x2 = heads::f2(g, cfg, &centre_px, &orb)?;
    let ray = g.reshape(pixel_ray, &[b, 1, RAY_DIM])?;
    let (f3_probs, shape_logits) = match (&cfg.shape_head, shape_in) {
        (None, _) => (probs.clone(), None),
        (Some(head), Some(si)) => {
            let logits = shape::shape_logits(g, head, si.crop)?;
            (shape::size_blend(g, cfg, &probs, si.size_prior, si.weight)?, Some(logits))
        }
        (Some(_), None) => {
            return Err(crate::error::ModelError::InvalidConfig("a model with a shape head needs its shape inputs".into()));
        }
    };
    let x3 = heads::f3(g, cfg, &x2, &size_px, &f3_probs, &ray)?.x3;

    let x3k = g.reshape(&x3, &[b, m, 1, X3_DIM])?;
    let x2k = g.reshape(&x2, &[b, m, 1, X2_DIM])?;
    let orbk = g.reshape(x2_orb, &[b, 1, 1, X2_DIM])?;
    let tk = g.reshape(track_time_s, &[b, 1, 1, 1])?;
    let horizons = g.constant("horizons_s", &cfg.horizons_s, &[k, 1])?;
    let mo = heads::motion_head(g, cfg, &x3k, &x2k, &orbk, &tk, &horizons)?;
    let sigma = g.reshape(&mo.sigma_m, &[b, m, k])?;
    // Per-horizon calibration of σ, fitted after training on how the
    // online estimator's forecasts actually erred (1 until then).
    let sigma_scale = g.buffer("motion.sigma_scale", &[k], 1.0)?;
    let sigma = g.mul(&sigma, &sigma_scale)?;
    Ok(ServingOut {
        class_logits: det.logits,
        boxes: det.boxes,
        object_prob,
        x2,
        x3,
        future_position_m: mo.position_m,
        future_sigma_m: sigma,
        shape_logits,
    })
}
