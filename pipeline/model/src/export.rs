//! Export: trained parameters → `model.onnx` bytes (the serving graph of
//! [`crate::arch::serving`] recorded by [`OnnxGraph`], weights baked in as
//! initializers) and a [`Manifest`] describing it.
//!
//! The architecture hash is the SHA-256 of the encoded graph with every
//! initializer's values removed (names, shapes, nodes and attributes kept):
//! it changes with the architecture or configuration, never with training.

use std::collections::BTreeMap;

use prost::Message;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::arch::{self, RAY_DIM, SERVING_INPUTS, SERVING_OUTPUTS, SHAPE_INPUTS, SHAPE_OUTPUT};
use crate::config::{ModelConfig, TrainConfig};
use crate::error::{ModelError, Result};
use crate::graph::{OnnxGraph, Params, WeightMode, onnx::OPSET};
use crate::train::TrainReport;

/// Manifest format version written by this crate.
pub const MANIFEST_VERSION: u32 = 1;

/// Name and shape of a graph input or output (`None` = the symbolic batch).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensorSpec {
    /// Value name in the ONNX graph.
    pub name: String,
    /// Dimensions; `None` for the batch.
    pub shape: Vec<Option<usize>>,
}

/// What the model was trained on — filled by the caller (worker/CLI).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainingDescription {
    /// Free-form provenance: logs, their time ranges, label settings.
    pub data: String,
    /// Samples per stage (`detector`, `stage2`, `stage3`, `motion`).
    pub samples: BTreeMap<String, usize>,
    /// Hyper-parameters used.
    pub train_config: Option<TrainConfig>,
    /// Loss curves and timings.
    pub report: Option<TrainReport>,
}

/// Sidecar of `model.onnx`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_VERSION`].
    pub format_version: u32,
    /// SHA-256 (hex) of the weight-free graph.
    pub architecture_hash: String,
    /// SHA-256 (hex) of the `model.onnx` bytes.
    pub model_sha256: String,
    /// ONNX opset.
    pub opset: i64,
    /// Trainable scalars.
    pub parameters: usize,
    /// Graph inputs in order.
    pub inputs: Vec<TensorSpec>,
    /// Graph outputs in order.
    pub outputs: Vec<TensorSpec>,
    /// The architecture.
    pub config: ModelConfig,
    /// Input conventions, by input name.
    pub input_conventions: BTreeMap<String, String>,
    /// Training provenance.
    pub training: TrainingDescription,
    /// Evaluation metrics, filled by callers (e.g. RMSE/MAE per horizon).
    pub metrics: BTreeMap<String, f64>,
}

impl Manifest {
    /// Pretty JSON.
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| ModelError::Checkpoint(format!("manifest: {e}")))
    }

    /// Parses JSON written by [`Manifest::to_json`] and checks its version and config.
    pub fn from_json(json: &str) -> Result<Self> {
        let m: Manifest =
            serde_json::from_str(json).map_err(|e| ModelError::Checkpoint(format!("manifest: {e}")))?;
        if m.format_version != MANIFEST_VERSION {
            return Err(ModelError::Checkpoint(format!(
                "manifest format {} (this build reads {MANIFEST_VERSION})",
                m.format_version
            )));
        }
        m.config.validate()?;
        Ok(m)
    }
}

/// `model.onnx` bytes and their manifest.
#[derive(Debug, Clone)]
pub struct ExportedModel {
    /// Serialised ONNX `ModelProto`.
    pub onnx: Vec<u8>,
    /// Its description.
    pub manifest: Manifest,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Tensor names with their shapes (batch 1).
type NamedShapes = Vec<(&'static str, Vec<usize>)>;

/// The serving graph's inputs and outputs.
fn io_shapes(cfg: &ModelConfig) -> (NamedShapes, NamedShapes) {
    let (s, m, k, c1) = (cfg.crop_px, cfg.num_queries, cfg.horizons_s.len(), cfg.num_classes + 1);
    let mut inputs: Vec<_> = SERVING_INPUTS
        .into_iter()
        .zip([vec![1, 3, s, s], vec![1, 1, s, s], vec![1, 2], vec![1, 6], vec![1, 1], vec![1, RAY_DIM]])
        .collect();
    let mut outputs: Vec<_> = SERVING_OUTPUTS
        .into_iter()
        .zip([vec![1, m, c1], vec![1, m, 4], vec![1, m], vec![1, m, 6], vec![1, m, 9], vec![1, m, k, 3], vec![1, m, k]])
        .collect();
    if let Some(h) = &cfg.shape_head {
        inputs.extend(SHAPE_INPUTS.into_iter().zip([vec![1, h.crop_px * h.crop_px], vec![1, h.size_classes], vec![1, 1]]));
        outputs.push((SHAPE_OUTPUT, vec![1, h.size_classes]));
    }
    (inputs, outputs)
}

fn spec(name: &str, shape: &[usize]) -> TensorSpec {
    TensorSpec {
        name: name.into(),
        shape: shape.iter().enumerate().map(|(i, &d)| if i == 0 { None } else { Some(d) }).collect(),
    }
}

/// Records the serving graph with `params` baked in.
pub fn serving_model_proto(cfg: &ModelConfig, params: &Params) -> Result<candle_onnx::onnx::ModelProto> {
    cfg.validate()?;
    let (in_shapes, _) = io_shapes(cfg);
    let mut g = OnnxGraph::new(params, WeightMode::Initializers);
    let v: Vec<_> = in_shapes.iter().map(|(n, s)| g.input(n, s)).collect();
    let shape_in = (v.len() == 9).then(|| arch::ShapeInputs { crop: &v[6], size_prior: &v[7], weight: &v[8] });
    let o = arch::serving(&mut g, cfg, &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], shape_in)?;
    let mut outs = vec![
        &o.class_logits,
        &o.boxes,
        &o.object_prob,
        &o.x2,
        &o.x3,
        &o.future_position_m,
        &o.future_sigma_m,
    ];
    outs.extend(o.shape_logits.as_ref());
    for (name, val) in SERVING_OUTPUTS.into_iter().chain(cfg.shape_head.as_ref().map(|_| SHAPE_OUTPUT)).zip(outs) {
        g.output(name, val);
    }
    let doc = "uavcast dual-branch Vision-Mamba detector + f2/f3 + motion head";
    Ok(g.finish("uavcast_model", doc))
}

/// Exports trained parameters.
pub fn export(cfg: &ModelConfig, params: &Params, training: TrainingDescription) -> Result<ExportedModel> {
    let model = serving_model_proto(cfg, params)?;
    let onnx = model.encode_to_vec();
    let mut stripped = model;
    if let Some(graph) = stripped.graph.as_mut() {
        for t in &mut graph.initializer {
            if !t.name.starts_with("const:") && !t.name.starts_with("i64[") && !t.name.starts_with("idx:") {
                t.float_data.clear();
            }
        }
    }
    let architecture_hash = hex(&Sha256::digest(stripped.encode_to_vec()));
    let (ins, outs) = io_shapes(cfg);
    let conventions = [
        ("rgb", "[B,3,S,S] channel-first RGB crop at full resolution, u8/127.5 − 1"),
        ("event", "[B,1,S,S] signed event counts of the same window, clamp(count/event_count_scale, −1, 1)"),
        ("crop_origin_px", "[B,2] full-image pixel (x, y) of the crop's top-left corner"),
        ("x2_orb", "[B,6] ORB-measured (u, v, du/dt, dv/dt, d2u/dt2, d2v/dt2), px, px/s, px/s²"),
        ("track_time_s", "[B,1] seconds since the track started"),
        (
            "pixel_ray",
            "[B,14] viewing ray at the crop centre, rig frame: pixel (u, v), camera centre (m), unit ray, d(ray)/du, d(ray)/dv (per px)",
        ),
        ("boxes", "(cx, cy, w, h) normalised to the crop"),
    ];
    let shape_conventions = [
        ("shape_crop", "[B,P²] grey window of context × box side about the track's last detection, area-resampled to P × P, minus its border median, over (its std + 2)"),
        ("size_prior", "[B,S] the track's airframe size-class probabilities (softmax of its summed shape_logits evidence)"),
        ("size_prior_weight", "[B,1] 0..1: how far f3 takes the size class from size_prior instead of the detector"),
        ("shape_logits", "[B,S] the shape head's size-class logits of shape_crop"),
    ];
    let conventions: Vec<_> = conventions.into_iter().chain(shape_conventions.into_iter().filter(|_| cfg.shape_head.is_some())).collect();
    let manifest = Manifest {
        format_version: MANIFEST_VERSION,
        architecture_hash,
        model_sha256: hex(&Sha256::digest(&onnx)),
        opset: OPSET,
        parameters: params.num_parameters(""),
        inputs: ins.iter().map(|(n, s)| spec(n, s)).collect(),
        outputs: outs.iter().map(|(n, s)| spec(n, s)).collect(),
        config: cfg.clone(),
        input_conventions: conventions.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        training,
        metrics: BTreeMap::new(),
    };
    Ok(ExportedModel { onnx, manifest })
}
