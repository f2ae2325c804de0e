//! The estimator seam: what the service core hands a per-stream estimator
//! and what it expects back, and how models are loaded.
//!
//! * [`EstimatorFactory`] — one loaded model; makes a [`FrameEstimator`] per
//!   stream (each stream has its own tracker state).
//! * [`FrameEstimator`] — turns one decoded frame (plus optional real event
//!   frame) into an [`EstimateOut`]. Called from a blocking thread, never on
//!   the async runtime, one frame at a time per stream, in stamp order.
//! * [`ModelLoader`] — turns a model directory (`model.onnx`,
//!   `manifest.json`) into a factory. The production loader (ort) is plugged
//!   in by the binary; the default [`NoModelLoader`] loads nothing, so a
//!   service without a real loader reports not-ready and answers frames with
//!   `503 model_unavailable` — it never makes estimates up.
//!
//! Promotion swaps the factory atomically; an open stream makes a new
//! estimator from the new factory at its next frame (its tracker state starts
//! afresh with the new model).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::Isometry3;
use uavcast_geometry::MeiCamera;

/// A validated, registered camera: what an estimator needs to know about it.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRecord {
    pub id: String,
    pub name: String,
    /// Unified-model intrinsics (Kalibr `omni` + `radtan`).
    pub intrinsics: MeiCamera,
    /// `T_rig_sensor`: `rig_from_camera * point_in_camera = point_in_rig`.
    pub rig_from_camera: Isometry3<f64>,
    pub created_at_ms: i64,
}

/// One decoded camera frame, at the camera's full resolution.
#[derive(Clone, Debug)]
pub struct DecodedFrame {
    /// The camera's stamp of the frame.
    pub timestamp_ns: i64,
    pub width: u32,
    pub height: u32,
    /// 8-bit luma, `width * height` bytes, row-major (BT.601 weights).
    pub gray: Vec<u8>,
    /// 8-bit RGB, `3 * width * height` bytes, row-major. For `mono8` sources
    /// it repeats the gray value.
    pub rgb: Vec<u8>,
}

/// A real event-camera frame sent beside the image: the net polarity count
/// per pixel (one `i8` per pixel, row-major), at the image's resolution.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EventFrameInput {
    pub width: u32,
    pub height: u32,
    pub counts: Vec<i8>,
}

/// A pixel box: centre and size in pixels, with the detector's score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelBox {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
    pub score: f64,
}

/// The position forecast `horizon_s` seconds after the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionForecast {
    pub horizon_s: f64,
    pub position_in_rig: [f64; 3],
    /// Standard deviation of the forecast position, metres.
    pub sigma_m: f64,
}

/// What an estimator says about one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EstimateOut {
    pub detected: bool,
    /// The detection, when `detected`.
    pub pixel_box: Option<PixelBox>,
    /// Current 3-D position and velocity in the rig frame, when estimated.
    pub position_in_rig: Option<[f64; 3]>,
    pub velocity_in_rig: Option<[f64; 3]>,
    /// Forecasts for 1..5 s ahead (empty when there is no 3-D track).
    pub forecasts: Vec<PositionForecast>,
}

/// Why an estimator could not estimate.
#[derive(Debug, Clone, thiserror::Error)]
pub enum EstimatorError {
    /// The input is unusable for this estimator (reported as a 4xx).
    #[error("{0}")]
    InvalidInput(String),
    /// The estimator itself failed (reported as a 5xx).
    #[error("{0}")]
    Failed(String),
}

/// Per-stream estimator state: one instance per open stream.
pub trait FrameEstimator: Send {
    /// Estimates the drone in `frame`, updating the stream's tracker state.
    /// Frames arrive one at a time, with strictly increasing stamps.
    fn estimate(&mut self, frame: &DecodedFrame, events: Option<&EventFrameInput>)
    -> Result<EstimateOut, EstimatorError>;
}

/// A loaded model that makes per-stream estimators.
pub trait EstimatorFactory: Send + Sync {
    /// The model version every estimate made with it reports.
    fn model_version(&self) -> String;
    /// A fresh estimator for a stream of `camera`.
    fn new_stream(&self, camera: &CameraRecord) -> Result<Box<dyn FrameEstimator>, EstimatorError>;
}

/// Why a model directory did not load.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ModelLoadError {
    /// This server was built without a model loader.
    #[error("no model loader is configured in this build")]
    NoLoader,
    /// The directory or a file the loader needs is missing.
    #[error("{}: not found", path.display())]
    Missing { path: PathBuf },
    /// The files are there but unusable.
    #[error("{}: {problem}", path.display())]
    Invalid { path: PathBuf, problem: String },
}

/// Loads a model directory into an [`EstimatorFactory`]. May block (file
/// reading, session creation): the core calls it on a blocking thread.
pub trait ModelLoader: Send + Sync {
    fn load(&self, model_dir: &Path) -> Result<Arc<dyn EstimatorFactory>, ModelLoadError>;
}

/// The default loader: loads nothing. With it the service runs (cameras,
/// models, keys) but is not ready and answers frames with `model_unavailable`.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoModelLoader;

impl ModelLoader for NoModelLoader {
    fn load(&self, _model_dir: &Path) -> Result<Arc<dyn EstimatorFactory>, ModelLoadError> {
        Err(ModelLoadError::NoLoader)
    }
}
