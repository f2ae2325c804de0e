//! # uavcast-estimator
//!
//! Everything around the model (issue 4): the training-data builder, the
//! online per-stream estimator, and the `train` / `evaluate` entry points
//! the CLI and the worker call. Pure: readers and bytes in, typed values out;
//! no files, no network, no clock in decisions.
//!
//! * [`frame`] — decoded frames, the camera stream of a log, crops;
//! * [`cues`] — events (simulated from the previous frame), event blobs, X2_ORB;
//! * [`track`] — the α-β pixel track and the 3-D constant-velocity filter
//!   (measurement noise long along the viewing ray, thin across it);
//! * [`backend`] — [`CropModel`] over ONNX Runtime, the inference thread, or candle;
//! * [`online`] — [`OnlineEstimator`] — windows, one batched model call, best query, forecasts;
//! * [`dataset`] — detector crops and per-frame records from pseudo-labels,
//!   with the label-free airframe size class (the log's LiDAR extent) and,
//!   where the model has classes for it, its light (the frames' grey level);
//! * [`logcut`] — `--until-ns`;
//! * [`train`] — [`train()`] — label, build, four stages, export;
//! * [`evaluate`] — [`evaluate()`] — the only reader of ground truth;
//! * [`calibrate`] — σ calibration of the motion head (on held-out training
//!   logs with `calibration_holdout_every`, else in-sample);
//! * [`csv`] — `estimates.csv`.
//!
//! ```text
//! train(logs, options)   → TrainedModel { onnx, manifest, checkpoint, … }
//! evaluate(model, variants, logs, options) → EvalOutput { metrics, estimates, … }
//! OnlineEstimator::new(model, config, rig_camera)?.step(frame, events) → Estimate
//! ```

pub mod backend;
pub mod calibrate;
pub mod csv;
pub mod cues;
pub mod dataset;
mod error;
pub mod evaluate;
pub mod frame;
pub mod logcut;
pub mod online;
pub mod optics;
mod shape_evidence;
pub mod track;
pub mod train;

pub use backend::{CropModel, SharedModel, load_ort};
pub use uavcast_model::ort_runtime::OrtModel;
pub use uavcast_model::config::ShapeHeadConfig;
pub use uavcast_model::{EncoderKind, ModelConfig, RangeLoss, TrainConfig};
pub use csv::{ESTIMATES_HEADER, write_estimates_csv};
pub use error::{EstimatorError, Result};
pub use evaluate::{EvalLog, EvalOptions, EvalOutput, Variant, evaluate};
pub use frame::{Frame, FrameRef};
pub use online::{AcquisitionCue, Estimate, EstimatorConfig, OnlineEstimator, StreamState};
pub use train::{PrecomputedLabels, TrainLog, TrainOptions, TrainProgress, TrainedModel, train};

/// A label row for unit tests: the drone at `position_in_rig_m`, still,
/// 20 m away, with a LiDAR extent of `extent_m`.
#[cfg(test)]
pub(crate) fn test_label(timestamp_ns: i64, position_in_rig_m: [f64; 3], extent_m: f64) -> uavcast_label::LabelRow {
    uavcast_label::LabelRow {
        timestamp_ns,
        pixel: [0.0; 2],
        position_in_rig_m,
        velocity_in_rig_mps: [0.0; 3],
        acceleration_in_rig_mps2: [0.0; 3],
        score: 1.0,
        pixel_velocity_px_per_s: [0.0; 2],
        pixel_sigma_px: 1.0,
        position_sigma_m: 0.1,
        range_m: 20.0,
        extent_m,
        projected_size_px: 4.0,
        evidence: None,
    }
}
