//! Export and ONNX Runtime: the exported graph run by ORT agrees with the
//! candle forward the trainer uses; manifests round-trip; the inference
//! thread answers; a missing runtime library is an error, not a panic.

mod common;

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_model::export::{Manifest, TrainingDescription, export};
use uavcast_model::ort_runtime::{InferenceHandle, OrtModel, OrtOptions};
use uavcast_model::samples::TrainingSet;
use uavcast_model::serving::{ServingInput, ServingOutput};
use uavcast_model::train::Trainer;
use uavcast_model::config::ShapeHeadConfig;
use uavcast_model::{EncoderKind, ModelConfig, ModelError, TrainConfig};

fn input(cfg: &ModelConfig, batch: usize, seed: u64) -> ServingInput {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut inp = ServingInput::default();
    for _ in 0..batch {
        let s = common::blob_sample(cfg, &mut rng, true);
        inp.rgb.extend(s.rgb);
        inp.event.extend(s.event);
        inp.crop_origin_px.push([rng.gen_range(0.0..1200.0), rng.gen_range(0.0..650.0)]);
        inp.x2_orb.push(std::array::from_fn(|_| rng.gen_range(-30.0..30.0)));
        inp.track_time_s.push(rng.gen_range(0.0..30.0));
        inp.pixel_ray.push(common::pinhole_ray(rng.gen_range(0.0..1280.0), rng.gen_range(0.0..720.0)));
        if let Some(h) = &cfg.shape_head {
            inp.shape_crop.extend((0..h.crop_px * h.crop_px).map(|_| rng.gen_range(-2.0f32..2.0)));
            let p: f32 = rng.gen_range(0.0..1.0);
            inp.size_prior.extend([p, 1.0 - p]);
            inp.size_prior_weight.push(rng.gen_range(0.0..1.0));
        }
    }
    inp
}

/// The tiny configuration with two classes and a shape head.
fn tiny_with_shape() -> ModelConfig {
    ModelConfig {
        num_classes: 2,
        shape_head: Some(ShapeHeadConfig { crop_px: 8, context: 3.0, hidden: vec![8], size_classes: 2, reframe: false }),
        ..ModelConfig::tiny(EncoderKind::Mamba)
    }
}

fn max_rel_err(a: &ServingOutput, b: &ServingOutput) -> (f32, &'static str) {
    let mut worst = (0.0f32, "");
    for ((name, x), (_, y)) in a.fields().into_iter().zip(b.fields()) {
        assert_eq!(x.len(), y.len(), "{name}: lengths differ");
        for (p, q) in x.iter().zip(y) {
            let e = (p - q).abs() / (1.0 + q.abs());
            if e > worst.0 || e.is_nan() {
                worst = (e, name);
            }
        }
    }
    worst
}

/// A briefly trained tiny model (so the buffers are fitted, not defaults).
fn trained(enc: EncoderKind) -> Trainer {
    trained_config(ModelConfig::tiny(enc))
}

fn trained_config(cfg: ModelConfig) -> Trainer {
    let mut tc = TrainConfig::default();
    for s in [&mut tc.detector, &mut tc.stage2, &mut tc.stage3, &mut tc.motion, &mut tc.shape] {
        s.steps = 3;
        s.batch_size = 8;
    }
    let set = TrainingSet {
        detection: common::detection_set(&cfg, 8, 1),
        stage2: common::stage2_set(32, 2),
        stage3: common::stage3_set_for(&cfg, 32, 3),
        motion: common::motion_set(16, 4, 0.5),
        shape: if cfg.shape_head.is_some() { common::shape_set(&cfg, 16, 5) } else { Vec::new() },
    };
    let mut t = Trainer::new(cfg, tc).unwrap();
    t.train_all(&set).unwrap();
    t
}

#[test]
fn ort_matches_the_training_forward() {
    let lib = common::ort_library();
    for (enc, cfg) in [
        (EncoderKind::Mamba, ModelConfig::tiny(EncoderKind::Mamba)),
        (EncoderKind::TransformerEncoder, ModelConfig::tiny(EncoderKind::TransformerEncoder)),
        (EncoderKind::Mamba, tiny_with_shape()),
    ] {
        let shape = cfg.shape_head.is_some();
        let mut t = trained_config(cfg);
        let exported = export(t.config(), t.params(), TrainingDescription::default()).unwrap();
        let mut model = OrtModel::load(&lib, &exported.onnx, &exported.manifest, OrtOptions::default()).unwrap();
        // Batch 1 and 3: the exported batch dimension is symbolic.
        for batch in [1, 3] {
            let inp = input(t.config(), batch, 10 + batch as u64);
            let want = t.forward(&inp).unwrap();
            let got = model.run(&inp).unwrap();
            let (err, field) = max_rel_err(&got, &want);
            eprintln!("{enc:?} batch {batch}: max relative difference {err:.2e} ({field})");
            assert!(err < 1e-4, "{enc:?} batch {batch}: `{field}` differs by {err} (relative)");
            assert!(got.best_query(batch - 1).is_some());
            assert_eq!(got.shape_logits_of(batch - 1).map(<[f32]>::len), shape.then_some(2), "{enc:?} shape head {shape}");
        }
    }
}

#[test]
fn with_a_shape_head_f3_reads_the_size_the_prior_gives_as_far_as_its_weight_says() {
    let lib = common::ort_library();
    let t = trained_config(tiny_with_shape());
    let exported = export(t.config(), t.params(), TrainingDescription::default()).unwrap();
    assert_eq!(exported.manifest.inputs.len(), 9);
    assert_eq!(exported.manifest.outputs.last().map(|o| o.name.as_str()), Some("shape_logits"));
    let mut model = OrtModel::load(&lib, &exported.onnx, &exported.manifest, OrtOptions::default()).unwrap();
    let range = |model: &mut OrtModel, prior: [f32; 2], weight: f32| {
        let mut inp = input(t.config(), 1, 77);
        inp.size_prior = prior.to_vec();
        inp.size_prior_weight = vec![weight];
        let out = model.run(&inp).unwrap();
        out.x3[..3].iter().map(|v| v * v).sum::<f32>().sqrt()
    };
    // Weight 0: the prior does not matter; weight 1: it does.
    let (a, b) = (range(&mut model, [1.0, 0.0], 0.0), range(&mut model, [0.0, 1.0], 0.0));
    assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    let (a, b) = (range(&mut model, [1.0, 0.0], 1.0), range(&mut model, [0.0, 1.0], 1.0));
    assert!((a - b).abs() > 1e-4, "{a} vs {b}");
}

#[test]
fn default_size_model_exports_and_matches() {
    // The serving default (48 × 48 crop, 6-px patches, 2 Mamba blocks), untrained.
    let lib = common::ort_library();
    let cfg = ModelConfig::default();
    let mut t = Trainer::new(cfg.clone(), TrainConfig::default()).unwrap();
    let exported = export(&cfg, t.params(), TrainingDescription::default()).unwrap();
    let opts = OrtOptions { intra_threads: 2, spinning: false };
    let mut model = OrtModel::load(&lib, &exported.onnx, &exported.manifest, opts).unwrap();
    let inp = input(&cfg, 1, 3);
    let (err, field) = max_rel_err(&model.run(&inp).unwrap(), &t.forward(&inp).unwrap());
    assert!(err < 1e-4, "`{field}` differs by {err}");
}

#[test]
fn a_model_exported_before_the_pixel_ray_input_still_serves() {
    // The shipped model of 2026-12-13 06:06 (5 inputs, f3 without rays),
    // kept as a fixture: data directories hold such models.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/legacy-5-input");
    let onnx = std::fs::read(dir.join("model.onnx")).unwrap();
    let manifest = Manifest::from_json(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest.inputs.len(), 5);
    let mut model = OrtModel::load(&common::ort_library(), &onnx, &manifest, OrtOptions::default()).unwrap();
    let inp = input(&manifest.config, 2, 21);
    let out = model.run(&inp).unwrap();
    for (name, values) in out.fields() {
        assert!((!values.is_empty() || name == "shape_logits") && values.iter().all(|v| v.is_finite()), "{name}");
    }
    assert!(out.best_query(1).is_some());
}

#[test]
fn manifest_round_trips_and_hash_tracks_architecture_only() {
    let t = trained(EncoderKind::Mamba);
    let desc = TrainingDescription { data: "synthetic blobs".into(), ..Default::default() };
    let a = export(t.config(), t.params(), desc.clone()).unwrap();
    let json = a.manifest.to_json().unwrap();
    assert_eq!(Manifest::from_json(&json).unwrap(), a.manifest);
    assert_eq!(a.manifest.inputs.len(), 6);
    assert_eq!(a.manifest.outputs[5].shape, vec![None, Some(3), Some(5), Some(3)]);

    // Same architecture, other weights: same architecture hash, other model hash.
    let fresh = Trainer::new(t.config().clone(), TrainConfig { seed: 99, ..TrainConfig::default() }).unwrap();
    let b = export(fresh.config(), fresh.params(), desc.clone()).unwrap();
    assert_eq!(a.manifest.architecture_hash, b.manifest.architecture_hash);
    assert_ne!(a.manifest.model_sha256, b.manifest.model_sha256);
    // Another architecture: another hash.
    let other = Trainer::new(ModelConfig::tiny(EncoderKind::TransformerEncoder), TrainConfig::default()).unwrap();
    let c = export(other.config(), other.params(), desc).unwrap();
    assert_ne!(a.manifest.architecture_hash, c.manifest.architecture_hash);
}

#[test]
fn inference_thread_answers_every_request() {
    let lib = common::ort_library();
    let mut t = trained(EncoderKind::Mamba);
    let e = export(t.config(), t.params(), TrainingDescription::default()).unwrap();
    let model = OrtModel::load(&lib, &e.onnx, &e.manifest, OrtOptions::default()).unwrap();
    let handle = InferenceHandle::spawn(model, 8).unwrap();
    let inputs: Vec<ServingInput> = (0..4).map(|i| input(t.config(), 1, 100 + i)).collect();
    let pending: Vec<_> = inputs.iter().map(|i| handle.submit(i.clone()).unwrap()).collect();
    for (p, inp) in pending.into_iter().zip(&inputs) {
        let got = p.wait().unwrap();
        let (err, field) = max_rel_err(&got, &t.forward(inp).unwrap());
        assert!(err < 1e-4, "`{field}` differs by {err}");
    }
    // Callback form, as an async server would use it; a wrong-sized input is an error reply.
    let (tx, rx) = std::sync::mpsc::channel();
    let mut bad = inputs[0].clone();
    bad.rgb.pop();
    handle.submit_with(bad, move |r| tx.send(r.is_err()).unwrap()).unwrap();
    assert!(rx.recv().unwrap());
}

#[test]
fn missing_runtime_library_is_an_error() {
    let t = Trainer::new(ModelConfig::tiny(EncoderKind::Mamba), TrainConfig::default()).unwrap();
    let e = export(t.config(), t.params(), TrainingDescription::default()).unwrap();
    let r = OrtModel::load(Path::new("/nonexistent/libonnxruntime.so"), &e.onnx, &e.manifest, OrtOptions::default());
    match r {
        Err(ModelError::OrtLibrary { path, .. }) => assert_eq!(path, Path::new("/nonexistent/libonnxruntime.so")),
        Err(other) => panic!("expected OrtLibrary, got {other}"),
        Ok(_) => panic!("loaded a model without a runtime library"),
    }
}
