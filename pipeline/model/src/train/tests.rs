//! Unit tests of the training loop: gradients reach every parameter of each
//! stage from that stage's own loss; weight-decay groups; the LR schedule.

use super::*;
use crate::config::EncoderKind;
use crate::samples::{BoxTarget, FutureTarget};

fn assert_all_grads(params: &Params, loss: &Tensor, prefix: &str) {
    let grads = loss.backward().unwrap();
    let vars = params.vars_with_prefix(prefix);
    assert!(!vars.is_empty());
    for (name, v) in vars {
        let g = grads.get(v.as_tensor()).unwrap_or_else(|| panic!("`{name}`: no gradient from the {prefix} loss"));
        let n = g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(n > 0.0 && n.is_finite(), "`{name}`: gradient norm² {n}");
    }
}

/// A pixel ray whose direction turns with `v` (see `serving::NEUTRAL_RAY`).
fn ray(v: f32) -> [f32; crate::arch::RAY_DIM] {
    let mut r = crate::serving::NEUTRAL_RAY;
    r[0] = v;
    r[1] = 2.0 * v;
    r[6] = 0.1 * v;
    r
}

/// Every trainable parameter of each stage gets a gradient from that stage's own loss.
#[test]
fn each_stage_loss_reaches_all_its_parameters() {
    for enc in [EncoderKind::Mamba, EncoderKind::TransformerEncoder] {
        let cfg = ModelConfig::tiny(enc);
        let tc = TrainConfig::default();
        let mut t = Trainer::new(cfg.clone(), tc.clone()).unwrap();
        let n = cfg.crop_px * cfg.crop_px;
        let det: Vec<DetectionSample> = (0..4)
            .map(|i| DetectionSample {
                rgb: (0..3 * n).map(|j| ((i * 7 + j * 13) % 17) as f32 / 8.0 - 1.0).collect(),
                event: (0..n).map(|j| ((j * 5 + i) % 3) as f32 - 1.0).collect(),
                boxes: vec![BoxTarget { cxcywh: [0.2 + 0.15 * i as f32, 0.5, 0.1, 0.2], class: 0 }],
            })
            .collect();
        let mut jitter = ChaCha8Rng::seed_from_u64(0);
        let l = stages::detector_loss(&mut t.params, &cfg, &tc, &det, &[0, 1, 2, 3], &mut jitter).unwrap();
        assert_all_grads(&t.params, &l.total, "det.");

        let s2: Vec<Stage2Sample> = (0..8)
            .map(|i| {
                let v = i as f32;
                Stage2Sample { centre_px: [v, 2.0 * v], x2_orb: [v, v, 1.0, -v, 0.5, v], x2_target: [v + 1.0, 2.0, v, 0.0, 1.0, -v] }
            })
            .collect();
        stages::fit_stage2(&mut t.params, &s2).unwrap();
        let l = stages::stage2_loss(&mut t.params, &cfg, &tc, &s2, &[0, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        assert_all_grads(&t.params, &l.total, "f2.");

        let s3: Vec<Stage3Sample> = (0..8)
            .map(|i| {
                let v = i as f32;
                Stage3Sample { x2: [v, 1.0, -v, 2.0, v, 0.0], box_size_px: [v + 1.0, 2.0], class_prob: vec![0.7, 0.3], pixel_ray: ray(v), x3_target: [1.0 + v, 2.0, 10.0 + v, 0.5, v, 0.0, 0.1, 0.0, -v] }
            })
            .collect();
        stages::fit_stage3(&mut t.params, &cfg, &TrainConfig::default(), &s3).unwrap();
        let l = stages::stage3_loss(&mut t.params, &cfg, &tc, &s3, &[0, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        assert_all_grads(&t.params, &l.total, "f3.");

        let mo: Vec<MotionSample> = (0..8)
            .map(|i| {
                let v = i as f32;
                MotionSample {
                    x3: [v, 1.0, 20.0, 1.0, 0.0, v, 0.0, 0.1, 0.0],
                    x2: [v; 6],
                    x2_orb: [v; 6],
                    track_time_s: v,
                    futures: vec![FutureTarget { horizon_s: 1.0 + v, position_m: [2.0 * v, 1.0, 19.0] }],
                }
            })
            .collect();
        let rows = stages::motion_rows(&mo).unwrap();
        stages::fit_motion(&mut t.params, &rows).unwrap();
        let l = stages::motion_loss(&mut t.params, &cfg, &rows, &[0, 1, 2, 3, 4, 5, 6, 7]).unwrap();
        assert_all_grads(&t.params, &l.total, "motion.");
    }
}

#[test]
fn only_weight_matrices_are_decayed() {
    assert!(decays("det.mamba0.in_proj.w") && decays("det.mamba0.conv.w") && decays("f2.mlp.l0.w_centre"));
    for n in ["det.mamba0.a_log", "det.mamba0.dt_bias", "det.mamba0.d", "det.mamba0.norm.g", "det.embed_img.pos", "det.dec.queries", "f3.mlp.out.b"] {
        assert!(!decays(n), "{n}");
    }
}

#[test]
fn schedule_warms_up_then_decays() {
    let sc = StageConfig { steps: 100, batch_size: 1, learning_rate: 1.0, weight_decay: 0.0, grad_clip_norm: 0.0, warmup_steps: 10 };
    assert!((schedule(&sc, 0) - 0.1).abs() < 1e-12);
    assert!((schedule(&sc, 10) - 1.0).abs() < 1e-12);
    assert!(schedule(&sc, 55) < 1.0 && schedule(&sc, 55) > schedule(&sc, 99));
    assert!(schedule(&sc, 99) >= 0.1);
}

#[test]
fn dense_targets_pick_the_class_token_or_the_centre_patch() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba); // 4 × 4 patches
    let a = BoxTarget { cxcywh: [0.1, 0.1, 0.05, 0.05], class: 0 }; // patch (0, 0)
    let b = BoxTarget { cxcywh: [0.6, 0.9, 0.05, 0.05], class: 0 }; // row 3, col 2
    let edge = BoxTarget { cxcywh: [1.0, 1.0, 0.05, 0.05], class: 0 }; // clamped to (3, 3)
    let t = stages::dense_targets(&cfg, [Some(&a), None, Some(&b), Some(&edge)].into_iter());
    let j1 = cfg.tokens();
    assert_eq!(t.len(), 4 * j1);
    let hot: Vec<usize> = t.chunks(j1).map(|r| r.iter().position(|&v| v == 1.0).unwrap()).collect();
    assert_eq!(hot, [1, 0, 1 + 3 * 4 + 2, 1 + 15]);
    assert!(t.chunks(j1).all(|r| r.iter().sum::<f32>() == 1.0));
}

/// The detector's proposal follows the dense target after a few steps on
/// crops whose only bright pixel block marks the drone.
#[test]
fn the_proposal_learns_where_the_drone_is() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let tc = TrainConfig {
        detector: StageConfig { steps: 60, batch_size: 8, learning_rate: 3e-3, weight_decay: 0.0, grad_clip_norm: 1.0, warmup_steps: 3 },
        ..TrainConfig::default()
    };
    let s = cfg.crop_px;
    let sample = |i: usize| {
        let (px, py) = (2 + (i * 5) % 12, 2 + (i * 3) % 12);
        let mut rgb = vec![-1.0f32; 3 * s * s];
        let mut event = vec![0.0f32; s * s];
        for c in 0..3 {
            for y in py..py + 2 {
                for x in px..px + 2 {
                    rgb[c * s * s + y * s + x] = 1.0;
                    event[y * s + x] = 1.0;
                }
            }
        }
        let centre = [(px as f32 + 1.0) / s as f32, (py as f32 + 1.0) / s as f32];
        DetectionSample { rgb, event, boxes: vec![BoxTarget { cxcywh: [centre[0], centre[1], 0.125, 0.125], class: 0 }] }
    };
    let samples: Vec<DetectionSample> = (0..32).map(sample).collect();
    let mut t = Trainer::new(cfg.clone(), tc).unwrap();
    let report = t.train_detector(&samples).unwrap();
    let dense = &report.components.iter().find(|(n, _)| n == "dense").unwrap().1;
    let (first, last) = (dense[..5].iter().sum::<f32>() / 5.0, dense[dense.len() - 5..].iter().sum::<f32>() / 5.0);
    assert!(last < 0.5 * first, "dense loss {first} → {last}");
}

/// Stage 1 trains on jittered crops when `photometric_jitter` is on (the
/// loss curve differs from training without it), reproducibly (the same
/// seed gives the same curve).
#[test]
fn the_detector_trains_on_jittered_crops_reproducibly() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let s = cfg.crop_px;
    let samples: Vec<DetectionSample> = (0..8)
        .map(|i| DetectionSample {
            rgb: (0..3 * s * s).map(|j| ((i * 7 + j * 13) % 17) as f32 / 8.0 - 1.0).collect(),
            event: vec![0.0; s * s],
            boxes: vec![BoxTarget { cxcywh: [0.5, 0.5, 0.2, 0.2], class: 0 }],
        })
        .collect();
    let curve = |jitter: crate::augment::PhotometricJitter| {
        let tc = TrainConfig {
            detector: StageConfig { steps: 3, batch_size: 4, ..TrainConfig::default().detector },
            photometric_jitter: jitter,
            ..TrainConfig::default()
        };
        Trainer::new(cfg.clone(), tc).unwrap().train_detector(&samples).unwrap().loss
    };
    let on = crate::augment::PhotometricJitter { probability: 1.0, ..crate::augment::PhotometricJitter::standard() };
    let (a, b, off) = (curve(on), curve(on), curve(crate::augment::PhotometricJitter::off()));
    assert_eq!(a, b);
    assert_ne!(a, off);
}

#[test]
fn a_set_stop_flag_ends_the_stage_before_its_next_step() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let mut t = Trainer::new(cfg.clone(), TrainConfig::default()).unwrap();
    let flag = Arc::new(AtomicBool::new(true));
    t.set_stop_flag(flag);
    let n = cfg.crop_px * cfg.crop_px;
    let s = DetectionSample { rgb: vec![0.0; 3 * n], event: vec![0.0; n], boxes: vec![] };
    match t.train_detector(&[s]) {
        Err(ModelError::Stopped { stage: "detector", step: 0 }) => {}
        other => panic!("expected a stop at step 0, got {:?}", other.map(|r| r.loss.len())),
    }
}

/// A copy for inference gives the trained model's serving outputs to the
/// bit, also when it runs on another thread (the σ calibration and the
/// stage-2 probes split their logs over such copies).
#[test]
fn a_copy_for_inference_forwards_the_same_outputs_on_another_thread() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let s = cfg.crop_px;
    let tc = TrainConfig { detector: StageConfig { steps: 2, batch_size: 2, ..TrainConfig::default().detector }, ..TrainConfig::default() };
    let mut t = Trainer::new(cfg.clone(), tc).unwrap();
    let samples: Vec<DetectionSample> = (0..2)
        .map(|i| DetectionSample {
            rgb: (0..3 * s * s).map(|j| ((i * 5 + j * 11) % 13) as f32 / 6.0 - 1.0).collect(),
            event: (0..s * s).map(|j| ((j + i) % 3) as f32 - 1.0).collect(),
            boxes: vec![BoxTarget { cxcywh: [0.4, 0.6, 0.2, 0.2], class: 0 }],
        })
        .collect();
    t.train_detector(&samples).unwrap();
    // What σ calibration sets is copied too.
    t.set_sigma_scale(&[1.5, 2.0, 2.5, 3.0, 3.5]).unwrap();
    t.set_forecast_head_weight(Some(vec![0.2, 0.4, 0.5, 0.6, 0.8])).unwrap();
    let input = ServingInput {
        rgb: samples.iter().flat_map(|x| x.rgb.iter().copied()).collect(),
        event: samples.iter().flat_map(|x| x.event.iter().copied()).collect(),
        crop_origin_px: vec![[10.0, 20.0], [300.0, 200.0]],
        x2_orb: vec![[1.0, 2.0, 3.0, 4.0, 0.5, 0.25]; 2],
        track_time_s: vec![0.0, 1.5],
        pixel_ray: vec![ray(0.1), ray(-0.2)],
        ..Default::default()
    };
    let mut copy = t.copy_for_inference().unwrap();
    let theirs = std::thread::spawn(move || {
        let out = copy.forward(&input).unwrap();
        (out, input)
    });
    let (theirs, input) = theirs.join().unwrap();
    let ours = t.forward(&input).unwrap();
    assert_eq!(ours.object_prob, theirs.object_prob);
    assert_eq!(ours.boxes, theirs.boxes);
    assert_eq!(ours.class_logits, theirs.class_logits);
    assert_eq!(ours.future_position_m, theirs.future_position_m);
    assert_eq!(ours.future_sigma_m, theirs.future_sigma_m);
}
