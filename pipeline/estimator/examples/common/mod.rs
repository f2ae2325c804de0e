//! What the measurement examples share: one `uavcast sim --out` directory
//! (log.mcap, rig.yaml and its camchain, truth.json) loaded whole. Ground
//! truth is read here only to *measure*.

// Each example includes this module and uses only part of it.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use uavcast_estimator::cues::CueTracker;
use uavcast_estimator::frame::{FrameRef, event_crop, window};
use uavcast_geometry::{MeiCamera, Rig, RigCamera};
use uavcast_model::ModelConfig;
use uavcast_model::samples::{events_to_input, rgb_to_input};
use uavcast_model::serving::ServingInput;
use uavcast_vision::Rect;
use uavcast_model::ort_runtime::OrtModel;
use uavcast_sim::{FrameTruth, SimTruth};

/// A simulated log with its rig and per-frame truth.
pub struct SimDir {
    pub log: Vec<u8>,
    pub rig: Rig,
    pub camera: MeiCamera,
    /// Truth per camera stamp, ns.
    pub frames: HashMap<i64, FrameTruth>,
}

impl SimDir {
    /// Reads `dir` (panics with the file that is missing or bad: these are
    /// measurement tools).
    pub fn load(dir: &Path) -> Self {
        let read = |name: &Path| std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()));
        let rig = Rig::from_yaml(&String::from_utf8_lossy(&read(Path::new("rig.yaml")))).expect("rig.yaml");
        let camera = uavcast_geometry::camchain::parse(&String::from_utf8_lossy(&read(&rig.camera.camchain))).expect("camchain").camera;
        let truth: SimTruth = serde_json::from_slice(&read(Path::new("truth.json"))).expect("truth.json");
        let frames = truth.frames.into_iter().map(|f| (f.timestamp_ns, f)).collect();
        Self { log: read(Path::new("log.mcap")), rig, camera, frames }
    }

    /// The truth at `stamp_ns` when the drone is visible within 50 m (the
    /// frames `uavcast eval` scores), with its true pixel.
    pub fn eligible(&self, stamp_ns: i64) -> Option<(&FrameTruth, [f64; 2])> {
        let t = self.frames.get(&stamp_ns)?;
        (t.visible && t.range_m <= 50.0).then_some(())?;
        t.pixel.map(|p| (t, p))
    }

    /// Whether the drone at `stamp_ns` is in the image within 50 m but
    /// hidden (wholly occluded): `uavcast eval` scores such frames (it sees
    /// only the ground-truth position), and the honest answer there is
    /// "not detected".
    pub fn hidden(&self, stamp_ns: i64) -> bool {
        self.frames.get(&stamp_ns).is_some_and(|t| t.in_image && !t.visible && t.range_m <= 50.0)
    }
}

/// "p10 … p50 … p90 …" of the finite values of `v` with `decimals` digits
/// ("—" without any).
pub fn quantiles(mut v: Vec<f64>, decimals: usize) -> String {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return "—".into();
    }
    let at = |p: f64| v[((v.len() - 1) as f64 * p) as usize];
    format!("p10 {:.*} p50 {:.*} p90 {:.*}", decimals, at(0.1), decimals, at(0.5), decimals, at(0.9))
}

/// A trained model directory (model.onnx, manifest.json) and the ONNX
/// Runtime library (`ORT_DYLIB_PATH`, else the repository's copy).
pub struct ModelFiles {
    library: PathBuf,
    onnx: Vec<u8>,
    manifest: String,
}

impl ModelFiles {
    /// Reads `dir` (panics with the file that is missing).
    pub fn load(dir: &Path) -> Self {
        let library = std::env::var_os("ORT_DYLIB_PATH")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../third_party/ort/libonnxruntime.so.1.31.1"));
        let onnx = std::fs::read(dir.join("model.onnx")).unwrap_or_else(|e| panic!("{}: {e}", dir.join("model.onnx").display()));
        let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap_or_else(|e| panic!("{}: {e}", dir.join("manifest.json").display()));
        Self { library, onnx, manifest }
    }

    /// A fresh ONNX Runtime session on one thread.
    pub fn session(&self) -> OrtModel {
        uavcast_estimator::load_ort(&self.library, &self.onnx, &self.manifest, 1).expect("ort").0
    }

    /// A simulated log opened for measuring with this model: the log, a
    /// fresh session, the model's configuration and the log's rig camera.
    pub fn open(&self, dir: &Path) -> (SimDir, OrtModel, ModelConfig, RigCamera) {
        let sim = SimDir::load(dir);
        let model = self.session();
        let cfg = model.config().clone();
        let camera = RigCamera::on_rig(sim.camera, &sim.rig);
        (sim, model, cfg, camera)
    }
}

/// One model window centred on pixel `p` of `view` (its events from
/// `cues`, its viewing ray from `camera`), as the online estimator builds
/// them; `None` where the window leaves the image or has no ray.
pub fn window_at(cfg: &ModelConfig, view: &FrameRef<'_>, cues: &CueTracker, camera: &RigCamera, p: [f64; 2]) -> Option<(Rect, ServingInput)> {
    let rect = window(p[0], p[1], cfg.crop_px, view.width, view.height)?;
    let half = cfg.crop_px as f64 / 2.0;
    let ray = camera.pixel_ray(nalgebra::Vector2::new(rect.x as f64 + half, rect.y as f64 + half))?;
    let input = ServingInput {
        rgb: rgb_to_input(cfg, &view.rgb_crop(rect)).expect("rgb"),
        event: events_to_input(cfg, &event_crop(cues.event_frame().counts(), view.width, rect)).expect("events"),
        crop_origin_px: vec![[rect.x as f32, rect.y as f32]],
        x2_orb: vec![[p[0] as f32, p[1] as f32, 0.0, 0.0, 0.0, 0.0]],
        track_time_s: vec![0.0],
        pixel_ray: vec![ray.to_row()],
        ..Default::default()
    };
    Some((rect, input))
}
