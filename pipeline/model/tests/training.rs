//! Stage-wise training on synthetic samples: losses fall, runs are
//! reproducible, checkpoints round-trip, σ is calibrated.

mod common;

use uavcast_model::config::StageConfig;
use uavcast_model::samples::{BoxTarget, TrainingSet};
use uavcast_model::serving::ServingInput;
use uavcast_model::train::Trainer;
use uavcast_model::{EncoderKind, ModelConfig, ModelError, TrainConfig};

fn stage(steps: usize, batch_size: usize, lr: f64) -> StageConfig {
    StageConfig { steps, batch_size, learning_rate: lr, weight_decay: 1e-4, grad_clip_norm: 1.0, warmup_steps: 2 }
}

fn quick_train() -> TrainConfig {
    TrainConfig {
        seed: 42,
        detector: stage(40, 8, 2e-3),
        stage2: stage(150, 32, 3e-3),
        stage3: stage(150, 32, 3e-3),
        motion: stage(200, 64, 3e-3),
        ..TrainConfig::default()
    }
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len() as f32
}

/// Mean of the first and of the last `k` entries of a curve.
fn ends(v: &[f32], k: usize) -> (f32, f32) {
    (mean(&v[..k]), mean(&v[v.len() - k..]))
}

#[test]
fn detector_loss_falls_for_both_encoders() {
    for enc in [EncoderKind::Mamba, EncoderKind::TransformerEncoder] {
        let cfg = ModelConfig::tiny(enc);
        let samples = common::detection_set(&cfg, 64, 1);
        let mut t = Trainer::new(cfg, quick_train()).unwrap();
        let r = t.train_detector(&samples).unwrap();
        assert_eq!(r.loss.len(), 40);
        let (first, last) = ends(&r.loss, 8);
        assert!(last < 0.8 * first, "{enc:?}: DETR loss {first} → {last}");
        let (l1_first, l1_last) = ends(&r.components.iter().find(|(n, _)| n == "l1").unwrap().1, 8);
        assert!(l1_last < l1_first, "{enc:?}: L1 {l1_first} → {l1_last}");
    }
}

#[test]
fn training_is_reproducible_and_checkpoints_round_trip() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let set = TrainingSet {
        detection: common::detection_set(&cfg, 16, 2),
        stage2: common::stage2_set(64, 3),
        ..TrainingSet::default()
    };
    let mut tc = quick_train();
    tc.detector.steps = 5;
    tc.stage2.steps = 5;
    let mut a = Trainer::new(cfg.clone(), tc.clone()).unwrap();
    let mut b = Trainer::new(cfg.clone(), tc.clone()).unwrap();
    let ra = a.train_all(&set).unwrap();
    let rb = b.train_all(&set).unwrap();
    for (x, y) in ra.stages.iter().zip(&rb.stages) {
        assert_eq!(x.loss, y.loss, "{:?} loss curves differ between identical runs", x.stage);
    }
    let mut c = Trainer::new(cfg.clone(), TrainConfig { seed: 43, ..tc.clone() }).unwrap();
    let rc = c.train_all(&set).unwrap();
    assert_ne!(ra.stages[0].loss, rc.stages[0].loss, "the seed has no effect");

    let mut rng = rand::SeedableRng::seed_from_u64(5);
    let s = common::blob_sample(&cfg, &mut rng, true);
    let input = ServingInput {
        rgb: s.rgb,
        event: s.event,
        crop_origin_px: vec![[300.0, 200.0]],
        x2_orb: vec![[310.0, 210.0, 5.0, -3.0, 0.1, 0.2]],
        track_time_s: vec![2.5],
        pixel_ray: vec![common::pinhole_ray(310.0, 210.0)],
        ..Default::default()
    };
    let bytes = a.checkpoint().unwrap();
    let mut restored = Trainer::from_checkpoint(&bytes, tc).unwrap();
    assert_eq!(restored.config(), &cfg);
    assert_eq!(a.forward(&input).unwrap(), restored.forward(&input).unwrap());
}

#[test]
fn lifting_stages_learn_their_mappings() {
    // The paper's f2 / f3 widths (the defaults), on the tiny detector.
    let cfg = ModelConfig { f2_hidden: vec![6, 128], f3_hidden: vec![128, 64], ..ModelConfig::tiny(EncoderKind::Mamba) };
    let mut tc = quick_train();
    tc.stage3 = stage(300, 64, 3e-3);
    let mut t = Trainer::new(cfg, tc).unwrap();
    let r2 = t.train_stage2(&common::stage2_set(512, 4)).unwrap();
    let (a, b) = ends(&r2.components[0].1, 10);
    assert!(b < 0.3 * a, "stage 2 X2 MSE {a} → {b}");
    let r3 = t.train_stage3(&common::stage3_set(512, 5)).unwrap();
    let (a, b) = ends(&r3.loss, 10);
    assert!(b < 0.7 * a, "stage 3 MSE {a} → {b}");

    // Held out: f3 recovers 3-D position (depth from the box size) far
    // better than the mean position does.
    let test = common::stage3_set(128, 8);
    let mean_p: Vec<f32> = (0..3).map(|i| test.iter().map(|s| s.x3_target[i]).sum::<f32>() / 128.0).collect();
    let (mut err, mut spread) = (0.0f32, 0.0f32);
    for s in &test {
        let x3 = t.predict_x3(s.x2, s.box_size_px, &s.class_prob, &s.pixel_ray).unwrap();
        for i in 0..3 {
            err += (x3[i] - s.x3_target[i]).powi(2);
            spread += (mean_p[i] - s.x3_target[i]).powi(2);
        }
    }
    assert!(err < 0.1 * spread, "position MSE {} vs spread {}", err / 384.0, spread / 384.0);

    // Held out: f2 removes most of the position-dependent centre offset.
    let (mut before, mut after) = (0.0f32, 0.0f32);
    for s in common::stage2_set(64, 9) {
        let x2 = t.predict_x2(s.centre_px, s.x2_orb).unwrap();
        before += ((s.centre_px[0] - s.x2_target[0]).powi(2) + (s.centre_px[1] - s.x2_target[1]).powi(2)).sqrt();
        after += ((x2[0] - s.x2_target[0]).powi(2) + (x2[1] - s.x2_target[1]).powi(2)).sqrt();
    }
    assert!(after < 0.4 * before, "mean projection error {} px → {} px", before / 64.0, after / 64.0);
}

/// Box sides measured with noise bend a size law that may vary with α
/// (errors in the input: a box seen too large is, on average, of a drone
/// farther than its size says, so near boxes are put too far and far ones
/// too near); held at one α (`size_law_quantiles` [0.5, 0.5]) the law is
/// `r = K / α`, and the noise averages out of K.
#[test]
fn a_size_law_held_at_one_angle_is_not_bent_by_noisy_boxes() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut train = common::stage3_set(1024, 5);
    for s in &mut train {
        // ln-normal noise, σ 0.35 (a pixel or two on these 4–12-px boxes).
        let n: f32 = (0..12).map(|_| rng.gen_range(-0.5f32..0.5)).sum::<f32>() * 0.35;
        s.box_size_px = s.box_size_px.map(|w| w * n.exp());
    }
    // The nearest held-out drones (depth below 19 m), boxes measured exactly.
    let near: Vec<_> = common::stage3_set(512, 8).into_iter().filter(|s| s.x3_target[2] < 19.0).collect();
    assert!(near.len() > 20);
    let range_ratio = |quantiles: [f32; 2]| {
        let mut tc = quick_train();
        tc.stage3 = stage(300, 64, 3e-3);
        tc.size_law_quantiles = quantiles;
        let mut t = Trainer::new(ModelConfig::tiny(EncoderKind::Mamba), tc).unwrap();
        t.train_stage3(&train).unwrap();
        let norm = |p: &[f32]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let mut r: Vec<f32> = near
            .iter()
            .map(|s| norm(&t.predict_x3(s.x2, s.box_size_px, &s.class_prob, &s.pixel_ray).unwrap()) / norm(&s.x3_target))
            .collect();
        r.sort_by(f32::total_cmp);
        r[r.len() / 2]
    };
    let (free, held) = (range_ratio([0.01, 0.99]), range_ratio([0.5, 0.5]));
    eprintln!("near drones, median est. / true range: law free in α {free}, held at one α {held}");
    assert!(free > 1.1, "a law free in α puts near drones too far: median est / true range {free}");
    assert!((held - 1.0).abs() < 0.05, "held at one α: median est / true range {held}");
}

#[test]
fn motion_head_is_calibrated() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let noise_m = 0.8;
    let samples = common::motion_set(512, 6, noise_m);
    let mut tc = quick_train();
    tc.motion = stage(400, 128, 3e-3);
    let mut t = Trainer::new(cfg.clone(), tc).unwrap();
    let r = t.train_motion(&samples).unwrap();
    let (a, b) = ends(&r.loss, 10);
    assert!(b < a - 0.5, "motion NLL {a} → {b}");

    // Held-out samples through the serving graph's head: σ tracks the
    // per-axis RMS error (noise plus model error) within a factor 1.6.
    let test = common::motion_set(128, 7, noise_m);
    let mut sq = 0.0f64;
    let mut var = 0.0f64;
    let mut count = 0usize;
    for s in &test {
        let f = t.forecast(&s.x3, &s.x2, &s.x2_orb, s.track_time_s).unwrap();
        for (fc, target) in f.iter().zip(&s.futures) {
            assert_eq!(fc.horizon_s, target.horizon_s);
            for a in 0..3 {
                sq += f64::from((fc.position_m[a] - target.position_m[a]).powi(2));
            }
            var += 3.0 * f64::from(fc.sigma_m.powi(2));
            count += 3;
        }
    }
    let (rms, sigma) = ((sq / count as f64).sqrt(), (var / count as f64).sqrt());
    assert!(rms < 3.0 * f64::from(noise_m), "forecast RMS error {rms} m");
    assert!(sigma / rms > 1.0 / 1.6 && sigma / rms < 1.6, "σ {sigma} m vs RMS error {rms} m");
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let mut t = Trainer::new(cfg.clone(), quick_train()).unwrap();
    let mut s = common::detection_set(&cfg, 1, 1).remove(0);
    s.rgb.pop();
    assert!(matches!(t.train_detector(&[s.clone()]), Err(ModelError::InputSize { .. })));
    s.rgb.push(0.0);
    s.boxes = vec![BoxTarget { cxcywh: [0.5, 0.5, 1.5, 0.1], class: 0 }];
    assert!(matches!(t.train_detector(&[s]), Err(ModelError::InvalidConfig(_))));
    assert!(matches!(t.train_detector(&[]), Err(ModelError::NoSamples(_))));
    let bad = ModelConfig { crop_px: 18, ..cfg };
    assert!(matches!(Trainer::new(bad, quick_train()), Err(ModelError::InvalidConfig(_))));
}

#[test]
fn the_shape_head_learns_a_cross_from_a_blob_and_every_weight_of_it_moves() {
    let cfg = ModelConfig {
        num_classes: 2,
        shape_head: Some(uavcast_model::config::ShapeHeadConfig { crop_px: 8, context: 3.0, hidden: vec![16], size_classes: 2, reframe: false }),
        ..ModelConfig::tiny(EncoderKind::Mamba)
    };
    let mut tc = TrainConfig::default();
    tc.shape.steps = 80;
    tc.shape.batch_size = 16;
    let mut t = Trainer::new(cfg.clone(), tc).unwrap();
    let before: Vec<(String, Vec<f32>)> = t
        .params()
        .vars_with_prefix("shape.")
        .into_iter()
        .map(|(n, v)| (n, v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()))
        .collect();
    assert!(!before.is_empty());
    let report = t.train_shape(&common::shape_set(&cfg, 64, 9)).unwrap();
    let (first, last) = (report.loss[..5].iter().sum::<f32>() / 5.0, report.loss[report.loss.len() - 5..].iter().sum::<f32>() / 5.0);
    assert!(last < 0.5 * first, "shape CE {first} → {last}");
    for (name, old) in before {
        let v = t.params().vars_with_prefix(&name).into_iter().next().unwrap().1;
        let new = v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!(old.iter().zip(&new).any(|(a, b)| a != b), "`{name}` did not move");
    }
    let held_out = common::shape_set(&cfg, 40, 10);
    let correct = held_out
        .iter()
        .filter(|s| {
            let l = t.predict_shape(&s.crop).unwrap();
            usize::from(l[1] > l[0]) == s.size_class
        })
        .count();
    assert!(correct >= 36, "{correct} / 40 held-out crops classified");
}
