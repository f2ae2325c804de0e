//! Figures for the model part, printed (not asserted):
//! - ONNX Runtime latency (p50 / p99 ms) of the full serving graph for one
//!   crop at the default size, Mamba vs transformer encoder, 1 and 2 intra-op threads;
//! - training step time (ms) per stage at the default size;
//! - the training forward + backward through the native candle backend vs
//!   the same graph interpreted by `candle_onnx::simple_eval` (weights as inputs);
//! - with `UAVCAST_BENCH_COPIES=1` only: the candle serving forward at batch 16
//!   (what a training run's stage-2 probes do) on one thread, and the same
//!   batches split over two threads, each with its own
//!   `Trainer::copy_for_inference`.
//!
//! Run: `cargo bench -p uavcast-model` (needs the ONNX Runtime library; see ORT_DYLIB_PATH).
//! The candle figures depend on glibc's allocator: `uavcast train` runs
//! with `RAYON_NUM_THREADS=1 GLIBC_TUNABLES=glibc.malloc.mmap_threshold=
//! 33554432:glibc.malloc.trim_threshold=67108864` (`cli/src/training_env.rs`);
//! set the same to measure what training sees (with glibc's defaults the
//! serving forward at batch 16 took 109–115 against 51–56 ms, session 30).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{Device, Tensor};
use uavcast_model::arch::detector;
use uavcast_model::export::{TrainingDescription, export};
use uavcast_model::graph::{CandleGraph, OnnxGraph, Params, WeightMode};
use uavcast_model::ort_runtime::{OrtModel, OrtOptions};
use uavcast_model::samples::{BoxTarget, DetectionSample, MotionSample, FutureTarget, Stage2Sample, Stage3Sample};
use uavcast_model::serving::ServingInput;
use uavcast_model::train::Trainer;
use uavcast_model::{EncoderKind, ModelConfig, TrainConfig};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn ort_library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../third_party/ort/libonnxruntime.so.1.31.1")
    })
}

fn serving_input(cfg: &ModelConfig) -> ServingInput {
    let n = cfg.crop_px * cfg.crop_px;
    ServingInput {
        rgb: (0..3 * n).map(|i| ((i * 37 % 255) as f32) / 127.5 - 1.0).collect(),
        event: (0..n).map(|i| if i % 97 == 0 { 0.5 } else { 0.0 }).collect(),
        crop_origin_px: vec![[600.0, 300.0]],
        x2_orb: vec![[630.0, 330.0, 4.0, -2.0, 0.0, 0.0]],
        track_time_s: vec![3.0],
        pixel_ray: vec![uavcast_model::serving::NEUTRAL_RAY],
        ..Default::default()
    }
}

/// All sessions are timed round-robin so load from other processes hits them alike.
fn bench_ort(lib: &Path, cfgs: &[(String, ModelConfig)]) {
    let mut sessions = Vec::new();
    for (label, cfg) in cfgs {
        let t = Trainer::new(cfg.clone(), TrainConfig::default()).expect("trainer");
        let e = export(cfg, t.params(), TrainingDescription::default()).expect("export");
        for threads in [1, 2] {
            let opts = OrtOptions { intra_threads: threads, spinning: false };
            match OrtModel::load(lib, &e.onnx, &e.manifest, opts) {
                Ok(m) => sessions.push((label.clone(), threads, m, e.manifest.parameters, e.onnx.len(), serving_input(cfg))),
                Err(err) => {
                    println!("ort: {err}");
                    return;
                }
            }
        }
    }
    let mut ms = vec![Vec::new(); sessions.len()];
    for round in 0..60 {
        for (i, (_, _, m, _, _, input)) in sessions.iter_mut().enumerate() {
            for _ in 0..4 {
                let s = Instant::now();
                m.run(input).expect("run");
                if round >= 5 {
                    ms[i].push(s.elapsed().as_secs_f64() * 1e3);
                }
            }
        }
    }
    for ((label, threads, _, params, bytes, _), mut t) in sessions.into_iter().zip(ms) {
        t.sort_by(f64::total_cmp);
        println!(
            "ort  {label:<44} threads {threads}: p50 {:6.2} ms  p99 {:6.2} ms  ({params} params, {} kB onnx)",
            percentile(&t, 0.5),
            percentile(&t, 0.99),
            bytes / 1024
        );
    }
}

fn bench_training(cfg: &ModelConfig, label: &str) {
    bench_training_batch(cfg, label, 8);
}

fn bench_training_batch(cfg: &ModelConfig, label: &str, batch: usize) {
    let n = cfg.crop_px * cfg.crop_px;
    let det: Vec<DetectionSample> = (0..2 * batch)
        .map(|i| DetectionSample {
            rgb: (0..3 * n).map(|j| (((i + j) * 31 % 255) as f32) / 127.5 - 1.0).collect(),
            event: vec![0.0; n],
            boxes: vec![BoxTarget { cxcywh: [0.3 + 0.02 * (i % 16) as f32, 0.5, 0.05, 0.05], class: 0 }],
        })
        .collect();
    let mut tc = TrainConfig::default();
    tc.detector.steps = 4;
    tc.detector.batch_size = batch;
    for s in [&mut tc.stage2, &mut tc.stage3, &mut tc.motion] {
        s.steps = 20;
    }
    let mut t = Trainer::new(cfg.clone(), tc).expect("trainer");
    let r = t.train_detector(&det).expect("train");
    println!("train {label:<43} detector batch {batch}: {:7.1} ms/step", r.step_ms);
    if batch != 8 {
        return;
    }
    let s2: Vec<Stage2Sample> = (0..256)
        .map(|i| Stage2Sample { centre_px: [i as f32, 2.0 * i as f32], x2_orb: [i as f32; 6], x2_target: [i as f32 + 1.0; 6] })
        .collect();
    let s3: Vec<Stage3Sample> = (0..256)
        .map(|i| Stage3Sample { x2: [i as f32; 6], box_size_px: [3.0, 3.0], class_prob: vec![0.9, 0.1], pixel_ray: uavcast_model::serving::NEUTRAL_RAY, x3_target: [5.0 + i as f32; 9] })
        .collect();
    let mo: Vec<MotionSample> = (0..256)
        .map(|i| MotionSample {
            x3: [i as f32; 9],
            x2: [i as f32; 6],
            x2_orb: [i as f32; 6],
            track_time_s: 1.0,
            futures: vec![FutureTarget { horizon_s: 1.0, position_m: [i as f32 + 1.0; 3] }],
        })
        .collect();
    let r2 = t.train_stage2(&s2).expect("stage 2");
    let r3 = t.train_stage3(&s3).expect("stage 3");
    let r4 = t.train_motion(&mo).expect("motion");
    println!(
        "train {label:<43} batch 64: f2 {:.2} ms/step, f3 {:.2} ms/step, motion {:.2} ms/step",
        r2.step_ms, r3.step_ms, r4.step_ms
    );
}

fn bench_simple_eval(cfg: &ModelConfig, label: &str) {
    let (b, s) = (8, cfg.crop_px);
    let rgb = Tensor::randn(0f32, 1.0, (b, 3, s, s), &Device::Cpu).expect("rgb");
    let evt = Tensor::randn(0f32, 1.0, (b, 1, s, s), &Device::Cpu).expect("evt");
    let mut params = Params::new(0);
    let time = |f: &mut dyn FnMut() -> Tensor| {
        let _ = f().backward().expect("warm-up");
        let start = Instant::now();
        for _ in 0..3 {
            let _ = f().backward().expect("backward");
        }
        start.elapsed().as_secs_f64() * 1e3 / 3.0
    };
    let native = time(&mut || {
        let mut g = CandleGraph::new(&mut params);
        let o = detector(&mut g, cfg, &rgb, &evt).expect("forward");
        (o.boxes.sum_all().expect("sum") + o.logits.sqr().expect("sqr").sum_all().expect("sum")).expect("loss")
    });
    let mut g = OnnxGraph::new(&params, WeightMode::Inputs);
    let (ri, ei) = (g.input("rgb", &[b, 3, s, s]), g.input("event", &[b, 1, s, s]));
    let o = detector(&mut g, cfg, &ri, &ei).expect("trace");
    g.output("boxes", &o.boxes);
    g.output("logits", &o.logits);
    let names = g.weight_inputs().to_vec();
    let model = g.finish("detector", "");
    let vars: HashMap<String, candle_core::Var> = params.vars_with_prefix("").into_iter().collect();
    let interpreted = time(&mut || {
        let mut inputs: HashMap<String, Tensor> = names.iter().map(|n| (n.clone(), vars[n].as_tensor().clone())).collect();
        inputs.insert("rgb".into(), rgb.clone());
        inputs.insert("event".into(), evt.clone());
        let out = candle_onnx::simple_eval(&model, inputs).expect("simple_eval");
        (out["boxes"].sum_all().expect("sum") + out["logits"].sqr().expect("sqr").sum_all().expect("sum")).expect("loss")
    });
    println!("fwd+bwd {label:<41} batch 8: native candle {native:7.1} ms, candle-onnx simple_eval {interpreted:7.1} ms");
}

/// `batches` serving forwards of 16 crops through candle: on this thread,
/// then half on each of two threads with their own model copies.
fn bench_copies(cfg: &ModelConfig, batches: usize) {
    let one = serving_input(cfg);
    let batch = ServingInput {
        rgb: one.rgb.repeat(16),
        event: one.event.repeat(16),
        crop_origin_px: one.crop_origin_px.repeat(16),
        x2_orb: one.x2_orb.repeat(16),
        track_time_s: one.track_time_s.repeat(16),
        pixel_ray: one.pixel_ray.repeat(16),
        ..Default::default()
    };
    let mut t = Trainer::new(cfg.clone(), TrainConfig::default()).expect("trainer");
    t.forward(&batch).expect("forward");
    let start = Instant::now();
    for _ in 0..batches {
        t.forward(&batch).expect("forward");
    }
    let serial = start.elapsed().as_secs_f64();
    let mut copies = [t.copy_for_inference().expect("copy"), t.copy_for_inference().expect("copy")];
    let start = Instant::now();
    std::thread::scope(|scope| {
        for c in &mut copies {
            let batch = &batch;
            scope.spawn(move || {
                for _ in 0..batches / 2 {
                    c.forward(batch).expect("forward");
                }
            });
        }
    });
    let split = start.elapsed().as_secs_f64();
    println!(
        "candle serving forward, batch 16, {batches} batches: one thread {:.1} ms/batch, two copies on two threads {:.1} ms/batch ({:.2}× faster)",
        1e3 * serial / batches as f64,
        1e3 * split / batches as f64,
        serial / split
    );
}

fn main() {
    let lib = ort_library();
    let describe = |c: &ModelConfig| {
        format!("{:?} {}px/p{} D{} depth{} chunk{}", c.encoder, c.crop_px, c.patch_px, c.dim, c.depth, c.ssd_chunk)
    };
    if std::env::var_os("UAVCAST_BENCH_COPIES").is_some() {
        bench_copies(&ModelConfig::default(), 64);
        return;
    }
    if std::env::var_os("UAVCAST_BENCH_BATCHES").is_some() {
        // Detector step time against batch size at the default architecture.
        let cfg = ModelConfig::default();
        for batch in [4, 8, 16, 32] {
            bench_training_batch(&cfg, &describe(&cfg), batch);
        }
        return;
    }
    if std::env::var_os("UAVCAST_BENCH_SIZING").is_some() {
        // The sizing table behind `ModelConfig::default()`: candidate
        // encoders timed the same way (ORT per crop; a training step).
        let base = ModelConfig::default();
        let cands = [
            ModelConfig { crop_px: 64, patch_px: 4, depth: 4, ssd_chunk: 32, ..base.clone() },
            ModelConfig { crop_px: 48, patch_px: 4, depth: 2, ssd_chunk: 32, ..base.clone() },
            ModelConfig { crop_px: 48, patch_px: 6, depth: 4, ssd_chunk: 32, ..base.clone() },
            ModelConfig { crop_px: 48, patch_px: 6, depth: 2, ssd_chunk: 32, ..base.clone() },
            ModelConfig { crop_px: 48, patch_px: 6, depth: 2, ssd_chunk: 16, ..base.clone() },
            ModelConfig { crop_px: 32, patch_px: 4, depth: 2, ssd_chunk: 16, ..base.clone() },
        ];
        bench_ort(&lib, &cands.clone().map(|c| (describe(&c), c)));
        for c in &cands {
            bench_training(c, &describe(c));
        }
        return;
    }
    let mamba = ModelConfig::default();
    let tf = ModelConfig { encoder: EncoderKind::TransformerEncoder, ..ModelConfig::default() };
    let big = ModelConfig { crop_px: 96, patch_px: 6, ..ModelConfig::default() };
    bench_ort(&lib, &[mamba.clone(), tf.clone(), big].map(|c| (describe(&c), c)));
    for cfg in [&mamba, &tf] {
        bench_training(cfg, &describe(cfg));
    }
    for cfg in [&mamba, &tf] {
        bench_simple_eval(cfg, &describe(cfg));
    }
}
