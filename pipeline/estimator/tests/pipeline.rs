//! End to end on one short simulated log (shared by the tests): the data-set
//! builder's boxes hold the true drone pixel; a tiny model trains (losses
//! fall), exports, and ONNX Runtime reproduces the candle forward; the
//! online estimator emits well-formed estimates; evaluate writes the rows.
//! Ground truth from the simulator is used only to check results.

use std::io::Cursor;
use std::path::PathBuf;
use std::sync::OnceLock;

use uavcast_estimator::dataset::{DatasetConfig, build_log_dataset};
use uavcast_estimator::evaluate::{EvalLog, EvalOptions, Variant, evaluate};
use uavcast_estimator::frame::CameraStream;
use uavcast_estimator::{
    CropModel, ESTIMATES_HEADER, EstimatorConfig, OnlineEstimator, PrecomputedLabels, TrainLog, TrainOptions, TrainedModel, load_ort, train,
    write_estimates_csv,
};
use uavcast_geometry::{MeiCamera, Rig};
use uavcast_label::{LabelConfig, LabelOutput, label_log_bytes};
use uavcast_model::config::StageConfig;
use uavcast_model::ort_runtime::OrtModel;
use uavcast_model::serving::ServingInput;
use uavcast_model::train::Trainer;
use uavcast_model::{EncoderKind, ModelConfig, TrainConfig};
use uavcast_sim::{SimConfig, SimTruth};

struct Sim {
    log: Vec<u8>,
    rig: Rig,
    camera: MeiCamera,
    truth: SimTruth,
    labels: LabelOutput,
}

/// 20 s: the labeller needs a few seconds of track before it labels.
impl Sim {
    fn rig_camera(&self) -> uavcast_geometry::RigCamera {
        uavcast_geometry::RigCamera::on_rig(self.camera, &self.rig)
    }
}

fn sim() -> &'static Sim {
    static SIM: OnceLock<Sim> = OnceLock::new();
    SIM.get_or_init(|| {
        let mut log = Cursor::new(Vec::new());
        let out = uavcast_sim::simulate(&SimConfig { seed: 3, duration_s: 20.0, ..SimConfig::default() }, &mut log).unwrap();
        let rig = Rig::from_yaml(&out.rig_yaml).unwrap();
        let camera = uavcast_geometry::camchain::parse(&out.camchain_yaml).unwrap().camera;
        let log = log.into_inner();
        let labels = label_log_bytes(&log, &rig, &camera, &LabelConfig::default(), &mut |_| {}).unwrap();
        Sim { log, rig, camera, truth: out.truth, labels }
    })
}

fn stage(steps: usize, batch_size: usize, lr: f64) -> StageConfig {
    StageConfig { steps, batch_size, learning_rate: lr, weight_decay: 1e-4, grad_clip_norm: 1.0, warmup_steps: 2 }
}

fn tiny_options() -> TrainOptions {
    let mut model = ModelConfig::tiny(EncoderKind::Mamba);
    model.crop_px = 32;
    // A shape head, so training, export, ort and the online estimator's
    // shape evidence all run here (one log: one size class).
    model.num_classes = 2;
    model.shape_head = Some(uavcast_model::config::ShapeHeadConfig { crop_px: 8, context: 3.0, hidden: vec![8], size_classes: 2, reframe: true });
    TrainOptions {
        model,
        train: TrainConfig {
            seed: 7,
            detector: stage(60, 8, 3e-3),
            stage2: stage(80, 32, 3e-3),
            stage3: stage(80, 32, 3e-3),
            motion: stage(80, 32, 3e-3),
            shape: stage(40, 32, 3e-3),
            ..TrainConfig::default()
        },
        description: "test".into(),
        ..TrainOptions::default()
    }
}

fn trained() -> &'static TrainedModel {
    static MODEL: OnceLock<TrainedModel> = OnceLock::new();
    MODEL.get_or_init(|| {
        let s = sim();
        let mut logs = [TrainLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera }];
        train(&mut logs, &tiny_options(), &mut |_| {}).unwrap()
    })
}

fn ort_library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../third_party/ort/libonnxruntime.so.1.31.1"))
}

fn ort_model() -> OrtModel {
    let m = trained();
    load_ort(&ort_library(), &m.onnx, &m.manifest.to_json().unwrap(), 1).unwrap().0
}

/// Box extent comes from the labelling's evidence (projected LiDAR extent,
/// widened to hold the label's own pixel σ); ground truth only checks it.
#[test]
fn dataset_boxes_contain_the_true_drone_pixel() {
    let s = sim();
    assert!(s.labels.rows.len() >= 20, "labeller gave {} rows", s.labels.rows.len());
    let cfg = ModelConfig { crop_px: 32, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let dc = DatasetConfig::default();
    let set = build_log_dataset(s.log.as_slice(), &s.rig.camera.topic, &s.labels.rows, &cfg, &dc, uavcast_estimator::optics::Optics::native(cfg.crop_px), None, &mut |_| {}).unwrap();
    let st = &set.stats;
    assert_eq!(st.frames_read, s.truth.frames.len());
    assert_eq!(st.frames_labelled, s.labels.rows.len());
    assert_eq!(set.detection.len(), st.positives + st.event_negatives + st.foreground_negatives + st.random_negatives);
    assert!(st.positives >= s.labels.rows.len(), "{st:?}");
    assert!(set.detection.iter().all(|d| d.validate(&cfg).is_ok()));
    let mut inside = 0;
    for f in &set.frames {
        let truth = s.truth.frames.iter().find(|t| t.timestamp_ns == f.label.timestamp_ns).unwrap();
        let p = truth.pixel.unwrap();
        let [cx, cy, w, h] = f.probe.boxes[0].cxcywh.map(|v| f64::from(v) * 32.0);
        let (ox, oy) = (f64::from(f.probe_origin_px[0]), f64::from(f.probe_origin_px[1]));
        inside += usize::from((p[0] - ox - cx).abs() <= w / 2.0 && (p[1] - oy - cy).abs() <= h / 2.0);
        // The target is not always centred.
        assert!(f.probe.boxes[0].cxcywh[0] > 0.0 && f.probe.boxes[0].cxcywh[0] < 1.0);
    }
    let centred = set.frames.iter().filter(|f| (f.probe.boxes[0].cxcywh[0] - 0.5).abs() < 0.02).count();
    assert!(centred * 4 < set.frames.len(), "{centred} of {} probes centred", set.frames.len());
    eprintln!("true pixel inside {inside} of {} data-set boxes", set.frames.len());
    assert!(inside * 10 >= set.frames.len() * 8, "true pixel inside {inside} of {} boxes", set.frames.len());
}

#[test]
fn a_tiny_model_trains_exports_and_ort_reproduces_it() {
    let s = sim();
    let m = trained();
    let report = m.manifest.training.report.as_ref().unwrap();
    let names: Vec<_> = report.stages.iter().map(|s| format!("{:?}", s.stage)).collect();
    assert_eq!(names, ["Detector", "Shape", "Stage2", "Stage3", "Motion"]);
    for s in &report.stages {
        let k = (s.loss.len() / 5).max(1);
        let first: f32 = s.loss[..k].iter().sum::<f32>() / k as f32;
        let last: f32 = s.loss[s.loss.len() - k..].iter().sum::<f32>() / k as f32;
        assert!(last < first, "{:?}: loss {first} → {last}", s.stage);
    }
    assert!(m.motion_samples > 0 && m.stage2_from_detector + m.stage2_from_labels > 0);
    let mut candle = Trainer::from_checkpoint(&m.checkpoint, TrainConfig::default()).unwrap();
    let cfg = candle.config().clone();
    let n = cfg.crop_px * cfg.crop_px;
    let input = ServingInput {
        rgb: (0..2 * 3 * n).map(|i| ((i * 31 % 255) as f32) / 127.5 - 1.0).collect(),
        event: (0..2 * n).map(|i| if i % 41 == 0 { 0.75 } else { 0.0 }).collect(),
        crop_origin_px: vec![[400.0, 200.0], [10.0, 600.0]],
        x2_orb: vec![[416.0, 216.0, 5.0, -3.0, 0.0, 0.0], [26.0, 616.0, 0.0, 0.0, 0.0, 0.0]],
        track_time_s: vec![1.5, 0.0],
        pixel_ray: [[420.0, 220.0], [30.0, 620.0]]
            .map(|p| s.rig_camera().pixel_ray(nalgebra::Vector2::from(p)).unwrap().to_row())
            .to_vec(),
        ..Default::default()
    };
    let a = candle.forward(&input).unwrap();
    let b = ort_model().run(&input).unwrap();
    for ((name, x), (_, y)) in a.fields().iter().zip(b.fields().iter()) {
        assert_eq!(x.len(), y.len(), "{name}");
        for (u, v) in x.iter().zip(y.iter()) {
            assert!((u - v).abs() <= 1e-3 * (1.0 + u.abs()), "{name}: candle {u} vs ort {v}");
        }
    }
}

#[test]
fn the_online_estimator_emits_well_formed_estimates() {
    let s = sim();
    // Thresholds 0 accept any query: every frame with a window must come out detected.
    for (cfg, all) in [(EstimatorConfig { object_threshold: 0.0, acquisition_threshold: 0.0, ..Default::default() }, true), (EstimatorConfig::default(), false)] {
        let mut est = OnlineEstimator::new(ort_model(), cfg, s.rig_camera()).unwrap();
        let horizons = est.model_config().horizons_s.len();
        let mut n = 0;
        let mut previous_detected = false;
        for frame in CameraStream::new(s.log.as_slice(), &s.rig.camera.topic, None, None).take(90) {
            let frame = frame.unwrap();
            let e = est.step(frame.as_ref().unwrap(), None).unwrap();
            n += 1;
            // While the track was detected on the previous frame: its window and
            // at most `cue_windows_while_tracking` cue windows.
            let locked_limit = 1 + est.config().cue_windows_while_tracking;
            if previous_detected {
                assert!(e.windows >= 1 && e.windows <= locked_limit, "locked track ran {} windows", e.windows);
            }
            previous_detected = e.detected;
            assert_eq!(e.timestamp_ns, frame.timestamp_ns);
            if e.detected {
                let b = e.pixel_box.unwrap();
                assert!(b.cx >= 0.0 && b.cx < 1280.0 && b.cy >= 0.0 && b.cy < 720.0 && (0.0..=1.0).contains(&b.score));
                assert!(e.position_m.unwrap().iter().chain(&e.velocity_mps.unwrap()).all(|v| v.is_finite()));
                assert_eq!(e.forecasts.len(), horizons);
                assert!(e.forecasts.iter().all(|f| f.sigma_m > 0.0 && f.position_m.iter().all(|v| v.is_finite())));
            } else {
                assert!(e.pixel_box.is_none() && e.position_m.is_none() && e.forecasts.is_empty());
                assert!(!all || e.windows == 0, "threshold 0 with {} windows gave no detection", e.windows);
            }
        }
        assert_eq!(n, 90);
    }
}

#[test]
fn evaluate_writes_metrics_rows_and_estimates() {
    let s = sim();
    let mut primary = ort_model();
    let mut other = ort_model();
    let mut variants = [
        Variant { method: "uavcast-sweep-acquisition".into(), model: None, config: EstimatorConfig { acquisition_cue: None, sweep_windows: 2, ..Default::default() } },
        Variant { method: "ablation-model".into(), model: Some(&mut other as &mut dyn CropModel), config: EstimatorConfig::default() },
    ];
    let from_ns = s.truth.frames[450].timestamp_ns;
    let mut logs = [EvalLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera, tags: vec!["day".into()] }];
    let opts = EvalOptions { from_ns: Some(from_ns), ..EvalOptions::default() };
    let out = evaluate(&mut primary, &mut variants, &mut logs, &opts, &mut |_| {}).unwrap();
    let methods: Vec<&str> = out.metrics.rows.iter().map(|r| r.method.as_str()).collect();
    assert_eq!(methods, ["uavcast", "cv-extrapolation", "ca-extrapolation", "kalman-cv", "uavcast-sweep-acquisition", "ablation-model"]);
    assert_eq!(out.estimates[0].len(), s.truth.frames.len() - 450);
    let eligible = s.truth.frames[450..].iter().filter(|f| f.visible && f.range_m <= 50.0).count();
    let json = serde_json::to_value(&out.metrics).unwrap();
    for row in json["rows"].as_array().unwrap() {
        for table in ["rmse", "mae"] {
            for key in ["Dx", "Dy", "Dz", "E0s", "E1s", "E2s", "E3s", "E4s", "E5s"] {
                assert!(row[table].get(key).is_some(), "{table}.{key} missing");
            }
        }
        if eligible > 0 {
            assert!(row["detection_rate"].is_number());
        }
    }
    let mut csv = Vec::new();
    write_estimates_csv(&out.estimates[0], &mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    assert_eq!(text.lines().next().unwrap(), ESTIMATES_HEADER);
    assert_eq!(text.lines().count(), out.estimates[0].len() + 1);
}

#[test]
fn a_frame_of_another_size_than_the_calibration_is_refused() {
    let s = sim();
    let mut camera = s.rig_camera();
    camera.camera.width_px = 640;
    let mut est = OnlineEstimator::new(ort_model(), EstimatorConfig::default(), camera).unwrap();
    let frame = CameraStream::new(s.log.as_slice(), &s.rig.camera.topic, None, None).next().unwrap().unwrap();
    let e = est.step(frame.as_ref().unwrap(), None).unwrap_err();
    assert!(e.to_string().contains("calibrated at 640×720"), "{e}");
}

/// `calibration_holdout_every = 2` keeps the second labelled log out of
/// training: only the first log's frames make samples, and σ is fitted on
/// the held-out log (the manifest says which); 1 would hold every log out.
#[test]
fn a_held_out_log_calibrates_sigma_and_does_not_train() {
    let s = sim();
    let log = |name: &str| TrainLog { name: name.into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera };
    let mut options = tiny_options();
    options.train.detector = stage(4, 8, 3e-3);
    options.train.stage2 = stage(4, 32, 3e-3);
    options.train.stage3 = stage(4, 32, 3e-3);
    options.train.motion = stage(4, 32, 3e-3);
    options.calibration_holdout_every = 2;
    // The shared labels, not two more labelling runs.
    let labels = PrecomputedLabels { rows: s.labels.rows.clone(), summary: s.labels.summary.clone() };
    options.precomputed_labels = vec![Some(labels.clone()), Some(labels)];
    let mut logs = [log("first"), log("second")];
    let m = train(&mut logs, &options, &mut |_| {}).unwrap();
    assert_eq!(m.dataset.frames_labelled, s.labels.rows.len(), "only the first log trains");
    assert_eq!(m.label_summaries.len(), 2);
    let data = &m.manifest.training.data;
    assert!(data.contains("σ calibration on held-out logs [1]"), "{data}");
    let c = m.sigma_calibration.as_ref().unwrap();
    // The served config carries the head weight the calibration fitted.
    let served = uavcast_model::export::Manifest::from_json(&m.manifest.to_json().unwrap()).unwrap().config;
    assert_eq!(served.forecast_head_weight.as_deref(), Some(c.head_weight.as_slice()));
    assert_eq!(c.head_weight.len(), served.horizons_s.len());

    options.calibration_holdout_every = 1;
    let err = train(&mut [log("only")], &options, &mut |_| {}).unwrap_err().to_string();
    assert!(err.contains("calibration_holdout_every"), "{err}");
}

/// Logs prepared on two threads give the same samples and the same model
/// bytes as one thread.
#[test]
fn logs_prepared_side_by_side_train_the_same_model() {
    let s = sim();
    let log = |name: &str| TrainLog { name: name.into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera };
    let mut options = tiny_options();
    for st in [&mut options.train.detector, &mut options.train.stage2, &mut options.train.stage3, &mut options.train.motion] {
        *st = stage(3, 8, 3e-3);
    }
    options.calibrate_sigma = false;
    options.calibration_holdout_every = 0;
    let labels = PrecomputedLabels { rows: s.labels.rows.clone(), summary: s.labels.summary.clone() };
    options.precomputed_labels = vec![Some(labels.clone()), Some(labels)];
    let run = |threads: usize| {
        let options = TrainOptions { prepare_threads: threads, ..options.clone() };
        train(&mut [log("a"), log("b")], &options, &mut |_| {}).unwrap()
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.dataset, two.dataset);
    assert_eq!(one.motion_samples, two.motion_samples);
    assert!(one.onnx == two.onnx, "the model bytes differ");
}

/// A model whose camera has twice this log's pixels per radian (scale 2):
/// the data set is cut in its canonical camera — 16-px native windows
/// resampled to its 32-px crops — and every pixel quantity the later stages
/// read is in canonical pixels, twice the native one.
#[test]
fn the_data_set_of_a_coarser_camera_is_cut_in_the_models_canonical_pixels() {
    use uavcast_estimator::optics::{Optics, centre_rad_per_px};
    let s = sim();
    let native_cfg = ModelConfig { crop_px: 32, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let served = centre_rad_per_px(&s.rig_camera()).unwrap();
    let cfg = ModelConfig { training_rad_per_px: Some(served / 2.0), ..native_cfg.clone() };
    let optics = Optics::new(&cfg, Some(served));
    assert_eq!((optics.scale, optics.window_px), (2.0, 16));
    let dc = DatasetConfig::default();
    let build = |cfg: &ModelConfig, optics| build_log_dataset(s.log.as_slice(), &s.rig.camera.topic, &s.labels.rows, cfg, &dc, optics, None, &mut |_| {}).unwrap();
    let (native, canonical) = (build(&native_cfg, Optics::native(32)), build(&cfg, optics));
    assert_eq!(canonical.optics, optics);
    assert_eq!(canonical.stats.frames_labelled, native.stats.frames_labelled);
    assert!(canonical.detection.iter().all(|d| d.validate(&cfg).is_ok()), "every crop is the model's 32 × 32");
    let mut compared = (0, 0);
    for f in &canonical.frames {
        // The box's centre is the label pixel in canonical pixels (unless clipped at the crop's edge).
        let [cx, cy, w, h] = f.probe.boxes[0].cxcywh.map(|v| f64::from(v) * 32.0);
        let [ox, oy] = f.probe_origin_px.map(f64::from);
        assert!(ox >= 0.0 && oy >= 0.0 && (ox / 2.0).fract() == 0.0, "the origin of a whole native pixel, canonical: {ox}");
        let (lx, ly) = (2.0 * f.label.pixel[0] - ox, 2.0 * f.label.pixel[1] - oy);
        assert!((0.0..32.0).contains(&lx) && (0.0..32.0).contains(&ly), "label at ({lx}, {ly}) in its probe");
        assert!((w < 31.9 || (cx - lx).abs() < 1e-3) && (lx - cx).abs() <= w / 2.0 + 1e-3 && (ly - cy).abs() <= h / 2.0 + 1e-3);
        let Some(n) = native.frames.iter().find(|n| n.label.timestamp_ns == f.label.timestamp_ns) else { continue };
        assert!((f.box_size_px - 2.0 * n.box_size_px).abs() < 1e-4, "{} {}", f.box_size_px, n.box_size_px);
        compared.0 += 1;
        if let (Some(c), Some(n)) = (f.x2_orb, n.x2_orb) {
            assert!(c.iter().zip(n).all(|(c, n)| (c - 2.0 * n).abs() <= 1e-4 * c.abs().max(1.0)), "{c:?} {n:?}");
            compared.1 += 1;
        }
    }
    assert!(compared.0 * 10 >= canonical.frames.len() * 9 && compared.1 > 0, "{compared:?} of {}", canonical.frames.len());
}

/// Fine-tuning a model keeps the pixels it learnt in: started from a model
/// of a finer camera, training on this log records that camera's resolution
/// (the log's crops are cut to it); with `canonical_camera` off, this log's.
#[test]
fn fine_tuning_keeps_the_init_models_canonical_camera() {
    let s = sim();
    let served = uavcast_estimator::optics::centre_rad_per_px(&s.rig_camera()).unwrap();
    let (mut init_cfg, params) = uavcast_model::checkpoint::load(&trained().checkpoint).unwrap();
    init_cfg.training_rad_per_px = Some(served / 1.5);
    let mut options = tiny_options();
    options.init_checkpoint = Some(uavcast_model::checkpoint::save(&init_cfg, &params).unwrap());
    for st in [&mut options.train.detector, &mut options.train.stage2, &mut options.train.stage3, &mut options.train.motion, &mut options.train.shape] {
        *st = stage(2, 8, 3e-3);
    }
    options.calibrate_sigma = false;
    options.precomputed_labels = vec![Some(PrecomputedLabels { rows: s.labels.rows.clone(), summary: s.labels.summary.clone() })];
    let run = |canonical_camera: bool| {
        let options = TrainOptions { canonical_camera, ..options.clone() };
        let log = TrainLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera };
        train(&mut [log], &options, &mut |_| {}).unwrap()
    };
    let (canonical, native) = (run(true), run(false));
    assert_eq!(canonical.manifest.config.training_rad_per_px, Some(served / 1.5));
    assert_eq!(native.manifest.config.training_rad_per_px, Some(served));
    assert_eq!(canonical.dataset.frames_labelled, native.dataset.frames_labelled);
    assert!(canonical.onnx != native.onnx, "the crops differ, so the models do");
}

/// `tiny_options` with two steps per stage and no σ calibration: for
/// tests of what the data set holds, not of what the model learns.
fn two_step_options() -> TrainOptions {
    let mut options = tiny_options();
    for st in [&mut options.train.detector, &mut options.train.stage2, &mut options.train.stage3, &mut options.train.motion, &mut options.train.shape] {
        *st = stage(2, 8, 3e-3);
    }
    options.calibrate_sigma = false;
    options.calibration_holdout_every = 0;
    options
}

/// Samples beyond the memory budget: the data set takes every k-th
/// labelled frame, the least k that fits, and the manifest says so.
#[test]
fn a_data_set_beyond_the_memory_budget_takes_every_kth_labelled_frame() {
    let s = sim();
    let mut options = two_step_options();
    options.precomputed_labels = vec![Some(PrecomputedLabels { rows: s.labels.rows.clone(), summary: s.labels.summary.clone() })];
    let n = s.labels.rows.len() as u64;
    let per_frame = options.dataset.max_bytes_per_frame(&options.model);
    let run = |budget: u64| {
        let o = TrainOptions { max_sample_bytes: budget, ..options.clone() };
        let mut logs = [TrainLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera }];
        train(&mut logs, &o, &mut |_| {}).unwrap()
    };
    let full = run(TrainOptions::default().max_sample_bytes);
    assert_eq!(full.dataset.frames_labelled as u64, n);
    assert!(!full.manifest.training.data.contains("thinned"), "{}", full.manifest.training.data);

    let budget = (n * per_frame).div_ceil(3);
    let thin = run(budget);
    assert_eq!(thin.dataset.frames_labelled as u64, n.div_ceil(3));
    assert!(thin.manifest.training.data.contains("data set thinned to one labelled frame in 3"), "{}", thin.manifest.training.data);
    let crop = options.model.crop_px as u64;
    let crops = thin.manifest.training.samples["detector"] as u64 + thin.dataset.frames_labelled as u64;
    assert!(crops * 16 * crop * crop <= budget, "{crops} crops of {crop} px over {budget} B");
}

/// `until_ns` before the first camera frame: the error names the cut, not
/// the log, as the place without camera messages.
#[test]
fn training_until_a_time_before_any_frame_says_so() {
    let s = sim();
    let mut options = two_step_options();
    let first = s.truth.frames.iter().map(|f| f.timestamp_ns).min().unwrap();
    options.until_ns = Some(first);
    let mut logs = [TrainLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera }];
    let e = train(&mut logs, &options, &mut |_| {}).err().expect("nothing to train on before the first frame").to_string();
    assert!(e.contains(&s.rig.camera.topic) && e.contains(&format!("before until_ns {first}")), "{e}");
}

/// `until_ns`: the log is labelled and its data set built from messages
/// stamped before T only — the labeller sees the frames before T, and no
/// training sample comes from a later frame.
#[test]
fn training_until_t_learns_only_from_messages_stamped_before_t() {
    let s = sim();
    let mut options = two_step_options();
    let stamps: Vec<i64> = s.truth.frames.iter().map(|f| f.timestamp_ns).collect();
    // Halfway through the whole log's labels: half of them come later.
    let mut labelled: Vec<i64> = s.labels.rows.iter().map(|r| r.timestamp_ns).collect();
    labelled.sort_unstable();
    let t = labelled[labelled.len() / 2];
    options.until_ns = Some(t);
    let mut logs = [TrainLog { name: "sim-3".into(), reader: Cursor::new(&s.log), rig: s.rig.clone(), camera: s.camera }];
    let m = train(&mut logs, &options, &mut |_| {}).unwrap();
    let before = stamps.iter().filter(|&&x| x < t).count();
    assert_eq!(m.label_summaries[0].frames, before, "the labeller saw frames stamped from T");
    assert_eq!(m.dataset.frames_read, before);
    assert!(m.dataset.frames_labelled > 0 && m.dataset.frames_labelled <= m.label_summaries[0].labelled, "{:?}", m.dataset);
    let whole_before = labelled.iter().filter(|&&x| x < t).count();
    // Labelled alone, the cut may align a little differently, but it has
    // none of the later half.
    eprintln!("cut log: {} labels; whole log: {whole_before} before T of {}", m.label_summaries[0].labelled, labelled.len());
    assert!(m.label_summaries[0].labelled <= whole_before + 3, "cut log: {} labels; whole log: {whole_before} before T", m.label_summaries[0].labelled);
    assert!(m.manifest.training.data.contains(&format!("until_ns: Some({t})")), "{}", m.manifest.training.data);
}
