//! The ORT loader on a model directory: loads, serves a stream frame by
//! frame, rejects frames of the wrong size, and reports missing files.

use std::path::PathBuf;

use nalgebra::Isometry3;
use uavcast_geometry::MeiCamera;
use uavcast_model::export::{TrainingDescription, export};
use uavcast_model::train::Trainer;
use uavcast_model::{EncoderKind, ModelConfig, TrainConfig};
use uavcast_runtime::OrtModelLoader;
use uavcast_server::estimator::{CameraRecord, DecodedFrame, EstimatorError, ModelLoadError, ModelLoader};

fn library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../third_party/ort/libonnxruntime.so.1.31.1"))
}

fn frame(t: i64, w: u32, h: u32, shift: usize) -> DecodedFrame {
    let n = (w * h) as usize;
    let gray: Vec<u8> = (0..n).map(|i| if (i + shift) % 97 < 3 { 200 } else { 40 }).collect();
    let rgb = gray.iter().flat_map(|&g| [g, g, g]).collect();
    DecodedFrame { timestamp_ns: t, width: w, height: h, gray, rgb }
}

#[test]
fn a_model_directory_serves_streams() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = ModelConfig { crop_px: 32, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let t = Trainer::new(cfg.clone(), TrainConfig::default()).unwrap();
    let e = export(&cfg, t.params(), TrainingDescription::default()).unwrap();
    let loader = OrtModelLoader::new(library());
    assert!(matches!(loader.load(dir.path()), Err(ModelLoadError::Missing { .. })));
    std::fs::write(dir.path().join("model.onnx"), &e.onnx).unwrap();
    std::fs::write(dir.path().join("manifest.json"), "{}").unwrap();
    assert!(matches!(loader.load(dir.path()), Err(ModelLoadError::Invalid { .. })));
    std::fs::write(dir.path().join("manifest.json"), e.manifest.to_json().unwrap()).unwrap();
    let factory = loader.load(dir.path()).unwrap();
    assert_eq!(factory.model_version(), format!("sha256:{}", e.manifest.model_sha256));
    let (w, h) = (160, 96);
    let camera = CameraRecord {
        id: "c".into(),
        name: "cam".into(),
        intrinsics: MeiCamera::new(1.0, [100.0, 100.0, 80.0, 48.0], [0.0; 4], [w, h]).unwrap(),
        rig_from_camera: Isometry3::identity(),
        created_at_ms: 0,
    };
    let mut stream = factory.new_stream(&camera).unwrap();
    for k in 0..4 {
        let out = stream.estimate(&frame(k * 33_000_000, w, h, k as usize * 2), None).unwrap();
        assert_eq!(out.detected, out.position_in_rig.is_some());
        assert!(out.detected || out.forecasts.is_empty());
    }
    let wrong = stream.estimate(&frame(200_000_000, w / 2, h, 0), None);
    assert!(matches!(wrong, Err(EstimatorError::InvalidInput(_))));
    let stale = stream.estimate(&frame(0, w, h, 0), None);
    assert!(matches!(stale, Err(EstimatorError::InvalidInput(_))));
}
