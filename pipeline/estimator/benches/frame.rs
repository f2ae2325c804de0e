//! Per-frame cost of the online estimator on 1280 × 720 simulated frames,
//! decode excluded (events, blobs, ORB, crops, the batched model call,
//! selection, filter), printed as p50 / p99 ms with the mean windows per
//! frame, for 1 and 2 ONNX Runtime threads; also split into frames with one
//! model window (track locked) and frames with more (acquisition), and the
//! frames of the stream's first `still_acquisition_s` (saliency and still
//! windows while no track is held).
//!
//! The model is `UAVCAST_BENCH_MODEL` (a model directory) when set, else the
//! default architecture with fresh weights (same cost; detections are then
//! forced by zero thresholds so the track window is exercised too).
//!
//! Run: `cargo bench -p uavcast-estimator --bench frame`.

use std::io::Cursor;
use std::path::PathBuf;
use std::time::Instant;

use uavcast_estimator::frame::CameraStream;
use uavcast_estimator::{EstimatorConfig, Frame, OnlineEstimator, load_ort};
use uavcast_model::export::{TrainingDescription, export};
use uavcast_model::train::Trainer;
use uavcast_model::{ModelConfig, TrainConfig};

fn library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../third_party/ort/libonnxruntime.so.1.31.1"))
}

fn main() {
    // `UAVCAST_BENCH_LOG`: a `uavcast sim` output directory (log.mcap,
    // rig.yaml, camchain.yaml); else 10 s of simulator seed 3 (the drone in
    // view and moving).
    let (log, rig, camchain) = match std::env::var_os("UAVCAST_BENCH_LOG") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            let log = std::fs::read(dir.join("log.mcap")).expect("log.mcap");
            let rig = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string(dir.join("rig.yaml")).expect("rig.yaml")).expect("rig");
            (log, rig, std::fs::read_to_string(dir.join("camchain.yaml")).expect("camchain.yaml"))
        }
        None => {
            let mut log = Cursor::new(Vec::new());
            let sim = uavcast_sim::SimConfig { seed: 3, duration_s: 10.0, ..Default::default() };
            let out = uavcast_sim::simulate(&sim, &mut log).expect("simulate");
            (log.into_inner(), uavcast_geometry::Rig::from_yaml(&out.rig_yaml).expect("rig"), out.camchain_yaml)
        }
    };
    let camera = uavcast_geometry::RigCamera::on_rig(uavcast_geometry::camchain::parse(&camchain).expect("camchain").camera, &rig);
    let frames: Vec<Frame> =
        CameraStream::new(log.as_slice(), &rig.camera.topic, None, None).map(|f| f.expect("frame")).collect();
    let (onnx, manifest, trained) = match std::env::var_os("UAVCAST_BENCH_MODEL") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            let onnx = std::fs::read(dir.join("model.onnx")).expect("model.onnx");
            let manifest = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest.json");
            (onnx, manifest, true)
        }
        None => {
            let t = Trainer::new(ModelConfig::default(), TrainConfig::default()).expect("trainer");
            let e = export(t.config(), t.params(), TrainingDescription::default()).expect("export");
            (e.onnx, e.manifest.to_json().expect("json"), false)
        }
    };
    println!("{} frames {}x{}, model: {}", frames.len(), frames[0].width, frames[0].height, if trained { "trained" } else { "default architecture, fresh weights" });
    let modes: [(&str, EstimatorConfig); 2] = [
        (
            if trained { "trained thresholds" } else { "every query accepted (track always locked)" },
            if trained {
                EstimatorConfig::default()
            } else {
                EstimatorConfig { object_threshold: 0.0, acquisition_threshold: 0.0, ..Default::default() }
            },
        ),
        // Thresholds of 1 accept nothing: every frame is an acquisition frame.
        ("nothing accepted (always acquiring)", EstimatorConfig { object_threshold: 1.0, acquisition_threshold: 1.0, ..Default::default() }),
    ];
    for threads in [1, 2] {
      for (mode, cfg) in modes.clone() {
        let (model, manifest) = load_ort(&library(), &onnx, &manifest, threads).expect("ort");
        println!("mode: {mode}");
        let still_s = cfg.still_acquisition_s;
        let mut est = OnlineEstimator::new(model, cfg, camera.clone()).expect("estimator");
        let mut early = Vec::new();
        let mut ms = Vec::new();
        let (mut one, mut more) = (Vec::new(), Vec::new());
        let mut windows = 0;
        let mut detected = 0;
        for f in &frames {
            let view = f.as_ref().expect("view");
            let t = Instant::now();
            let e = est.step(view, None).expect("step");
            let dt = t.elapsed().as_secs_f64() * 1e3;
            ms.push(dt);
            if e.windows <= 1 { one.push(dt) } else { more.push(dt) }
            if ((f.timestamp_ns - frames[0].timestamp_ns) as f64) * 1e-9 < still_s {
                early.push(dt);
            }
            windows += e.windows;
            detected += usize::from(e.detected);
        }
        let p = |v: &mut Vec<f64>, q: f64| {
            v.sort_by(f64::total_cmp);
            if v.is_empty() { f64::NAN } else { v[((v.len() - 1) as f64 * q).round() as usize] }
        };
        println!(
            "crop {} px, {threads} thread(s): per frame p50 {:.2} ms, p99 {:.2} ms, {:.2} windows/frame, {detected}/{} detected; \
             ≤1 window: {} frames p50 {:.2} ms; >1 windows: {} frames p50 {:.2} ms; \
             the first {still_s} s (still windows while no track): {} frames p50 {:.2} ms, p99 {:.2} ms",
            manifest.config.crop_px,
            p(&mut ms, 0.5),
            p(&mut ms, 0.99),
            windows as f64 / frames.len() as f64,
            frames.len(),
            one.len(),
            p(&mut one, 0.5),
            more.len(),
            p(&mut more, 0.5),
            early.len(),
            p(&mut early, 0.5),
            p(&mut early, 0.99),
        );
      }
    }
}
