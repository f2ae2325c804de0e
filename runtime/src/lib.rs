//! # uavcast-runtime
//!
//! The production [`ModelLoader`] of the service: a model directory
//! (`model.onnx` + `manifest.json`, as `uavcast train` writes it) becomes an
//! [`EstimatorFactory`] whose model runs in ONNX Runtime on its own
//! inference thread ([`uavcast_model::ort_runtime::InferenceHandle`]), shared
//! by all streams; each stream gets its own
//! [`uavcast_estimator::StreamState`] (event simulator, ORB, tracks, filter).
//!
//! The crate sits above both `uavcast-server` (the seam's traits) and
//! `uavcast-estimator` (the estimator), so neither depends on the other; the
//! binary plugs [`OrtModelLoader`] into the server. It reads only the two
//! files of the directory it is asked to load.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use uavcast_estimator::{EstimatorConfig, FrameRef, SharedModel, StreamState, load_ort};
use uavcast_geometry::RigCamera;
use uavcast_model::ModelError;
use uavcast_model::export::Manifest;
use uavcast_server::estimator::{
    CameraRecord, DecodedFrame, EstimateOut, EstimatorError, EstimatorFactory, EventFrameInput, FrameEstimator,
    ModelLoadError, ModelLoader, PixelBox, PositionForecast,
};

/// Loads model directories with ONNX Runtime.
#[derive(Clone, Debug)]
pub struct OrtModelLoader {
    /// `libonnxruntime.so` to load (once per process).
    pub library: PathBuf,
    /// Intra-op threads of the inference thread's session.
    pub intra_threads: usize,
    /// Batches that may wait for the inference thread (more fail fast).
    pub queue_capacity: usize,
    /// Estimator settings of every stream.
    pub estimator: EstimatorConfig,
}

impl OrtModelLoader {
    /// A loader with the default estimator, 2 intra-op threads and a queue of 64.
    pub fn new(library: impl Into<PathBuf>) -> Self {
        Self { library: library.into(), intra_threads: 2, queue_capacity: 64, estimator: EstimatorConfig::default() }
    }
}

fn read(path: PathBuf) -> Result<Vec<u8>, ModelLoadError> {
    std::fs::read(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            ModelLoadError::Missing { path }
        } else {
            ModelLoadError::Invalid { problem: e.to_string(), path }
        }
    })
}

impl ModelLoader for OrtModelLoader {
    fn load(&self, model_dir: &Path) -> Result<Arc<dyn EstimatorFactory>, ModelLoadError> {
        let onnx_path = model_dir.join("model.onnx");
        let manifest_path = model_dir.join("manifest.json");
        let onnx = read(onnx_path.clone())?;
        let manifest_bytes = read(manifest_path.clone())?;
        let manifest_json = String::from_utf8(manifest_bytes)
            .map_err(|e| ModelLoadError::Invalid { path: manifest_path.clone(), problem: format!("not UTF-8: {e}") })?;
        let (model, manifest) = load_ort(&self.library, &onnx, &manifest_json, self.intra_threads)
            .map_err(|e| ModelLoadError::Invalid { path: model_dir.to_path_buf(), problem: e.to_string() })?;
        let shared = SharedModel::spawn(model, self.queue_capacity)
            .map_err(|e| ModelLoadError::Invalid { path: onnx_path, problem: e.to_string() })?;
        Ok(Arc::new(OrtEstimatorFactory { model: shared, manifest, estimator: self.estimator.clone() }))
    }
}

/// One loaded model shared by all streams.
pub struct OrtEstimatorFactory {
    model: SharedModel,
    manifest: Manifest,
    estimator: EstimatorConfig,
}

impl OrtEstimatorFactory {
    /// The loaded model's manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }
}

impl EstimatorFactory for OrtEstimatorFactory {
    fn model_version(&self) -> String {
        format!("sha256:{}", &self.manifest.model_sha256)
    }

    fn new_stream(&self, camera: &CameraRecord) -> Result<Box<dyn FrameEstimator>, EstimatorError> {
        let rig_camera = RigCamera { camera: camera.intrinsics.clone(), rig_from_camera: camera.rig_from_camera };
        let state = StreamState::new(self.estimator.clone(), rig_camera).map_err(|e| EstimatorError::Failed(e.to_string()))?;
        let size = (camera.intrinsics.width_px as usize, camera.intrinsics.height_px as usize);
        Ok(Box::new(OrtStream { model: self.model.clone(), state, size }))
    }
}

/// A stream's estimator.
struct OrtStream {
    model: SharedModel,
    state: StreamState,
    size: (usize, usize),
}

fn failed(e: uavcast_estimator::EstimatorError) -> EstimatorError {
    use uavcast_estimator::EstimatorError as E;
    match e {
        E::Frame(m) => EstimatorError::InvalidInput(m),
        E::Model(ModelError::Overloaded { capacity }) => {
            EstimatorError::Failed(format!("model overloaded: {capacity} batches waiting"))
        }
        other @ (E::Log(_)
        | E::Image { .. }
        | E::Vision(_)
        | E::Model(_)
        | E::Label(_)
        | E::Truth(_)
        | E::NotEnoughData(_)
        | E::Config { .. }
        | E::Io { .. }) => EstimatorError::Failed(other.to_string()),
    }
}

/// The service's estimate from the estimator's.
pub fn to_estimate_out(e: &uavcast_estimator::Estimate) -> EstimateOut {
    if !e.detected {
        return EstimateOut::default();
    }
    EstimateOut {
        detected: true,
        pixel_box: e.pixel_box.map(|b| PixelBox { cx: b.cx, cy: b.cy, w: b.w, h: b.h, score: b.score }),
        position_in_rig: e.position_m,
        velocity_in_rig: e.velocity_mps,
        forecasts: e
            .forecasts
            .iter()
            .map(|f| PositionForecast { horizon_s: f.horizon_s, position_in_rig: f.position_m, sigma_m: f.sigma_m })
            .collect(),
    }
}

impl FrameEstimator for OrtStream {
    fn estimate(&mut self, frame: &DecodedFrame, events: Option<&EventFrameInput>) -> Result<EstimateOut, EstimatorError> {
        let (w, h) = (frame.width as usize, frame.height as usize);
        if (w, h) != self.size {
            return Err(EstimatorError::InvalidInput(format!(
                "frame is {w}×{h} but the camera is {}×{}",
                self.size.0, self.size.1
            )));
        }
        if let Some(ev) = events
            && (ev.width as usize, ev.height as usize) != (w, h)
        {
            return Err(EstimatorError::InvalidInput(format!("event frame is {}×{}, image {w}×{h}", ev.width, ev.height)));
        }
        let view = FrameRef::new(frame.timestamp_ns, w, h, &frame.gray, &frame.rgb).map_err(failed)?;
        let e = self.state.step(&mut self.model, view, events.map(|e| e.counts.as_slice())).map_err(failed)?;
        Ok(to_estimate_out(&e))
    }
}
