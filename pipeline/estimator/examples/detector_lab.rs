//! Stage-1 detector experiments: label training logs, build the detector
//! data set, train the detector alone, then score it on other simulated logs
//! against the simulator's `truth.json` (ground truth measures only):
//!
//! * **hit rate**: on every frame where the drone is visible within 50 m,
//!   a `crop_px` window placed with a seeded offset of up to 35 % of the crop
//!   around the true pixel; a hit is a best query with `object_prob ≥ 0.5`
//!   whose centre lies within 8 px of the true pixel;
//! * **false-positive rates**: windows on foreground blobs (what the
//!   estimator's acquisition presents) and at random, ≥ 64 px from the drone, whose best query has `object_prob ≥ 0.6`
//!   (the estimator's acquisition threshold).
//!
//! Run: `cargo run --release -p uavcast-estimator --example detector_lab --
//! [--steps N] [--batch N] [--dense W] [--lr X] [--queries M] [--no-object-weight W] [--save CKPT] --train SIM_DIR… --test SIM_DIR…`

mod common;

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::dataset::{DatasetConfig, build_log_dataset};
use uavcast_estimator::frame::{CameraStream, event_crop, window};
use uavcast_label::{LabelConfig, label_log};
use uavcast_model::samples::{events_to_input, rgb_to_input};
use uavcast_model::serving::ServingInput;
use uavcast_model::train::Trainer;
use uavcast_model::{ModelConfig, TrainConfig};

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut train, mut test, mut list) = (Vec::new(), Vec::new(), 0);
    let mut tc = TrainConfig::default();
    let mut save = None;
    let mut cfg = ModelConfig::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => tc.detector.steps = args.next().and_then(|v| v.parse().ok()).expect("--steps N"),
            "--batch" => tc.detector.batch_size = args.next().and_then(|v| v.parse().ok()).expect("--batch N"),
            "--dense" => tc.dense_objectness_weight = args.next().and_then(|v| v.parse().ok()).expect("--dense W"),
            "--lr" => tc.detector.learning_rate = args.next().and_then(|v| v.parse().ok()).expect("--lr X"),
            "--save" => save = args.next(),
            "--queries" => cfg.num_queries = args.next().and_then(|v| v.parse().ok()).expect("--queries N"),
            "--no-object-weight" => tc.no_object_weight = args.next().and_then(|v| v.parse().ok()).expect("--no-object-weight W"),
            "--train" => list = 1,
            "--test" => list = 2,
            d if list == 1 => train.push(PathBuf::from(d)),
            d if list == 2 => test.push(PathBuf::from(d)),
            other => panic!("unexpected argument {other}"),
        }
    }
    tc.detector.warmup_steps = tc.detector.steps / 20;
    let start = Instant::now();
    let mut samples = Vec::new();
    for (i, dir) in train.iter().enumerate() {
        let common::SimDir { log, rig, camera, .. } = common::SimDir::load(dir);
        let out = label_log(Cursor::new(&log), &rig, &camera, &LabelConfig::default(), &mut |_| {}).expect("label");
        let dcfg = DatasetConfig { seed: i as u64, ..Default::default() };
        let set = build_log_dataset(log.as_slice(), &rig.camera.topic, &out.rows, &cfg, &dcfg, uavcast_estimator::optics::Optics::native(cfg.crop_px), None, &mut |_| {}).expect("dataset");
        println!("{}: {} labels, {} detection samples", dir.display(), out.rows.len(), set.detection.len());
        samples.extend(set.detection);
    }
    println!("data: {} samples in {:.0} s", samples.len(), start.elapsed().as_secs_f64());
    let mut trainer = Trainer::new(cfg.clone(), tc.clone()).expect("trainer");
    let rep = trainer.train_detector(&samples).expect("train");
    let tenth = |v: &[f32], last: bool| {
        let n = (v.len() / 10).max(1);
        let s = if last { &v[v.len() - n..] } else { &v[..n] };
        s.iter().sum::<f32>() / s.len() as f32
    };
    println!(
        "detector: {} steps × {} in {:.0} s ({:.0} ms/step); loss {:.3} → {:.3}; {}",
        tc.detector.steps,
        tc.detector.batch_size,
        rep.seconds,
        rep.step_ms,
        tenth(&rep.loss, false),
        tenth(&rep.loss, true),
        rep.components.iter().map(|(n, v)| format!("{n} {:.3} → {:.3}", tenth(v, false), tenth(v, true))).collect::<Vec<_>>().join(", ")
    );
    if let Some(p) = save {
        std::fs::write(p, trainer.checkpoint().expect("ckpt")).expect("save");
    }
    for dir in &test {
        score(&mut trainer, &cfg, dir);
    }
}

/// One scored crop: kind (0 positive, 1 foreground negative, 2 random
/// negative), the true pixel, the crop origin and its two inputs.
type Crop = (usize, [f64; 2], [f32; 2], Vec<f32>, Vec<f32>);

fn score(trainer: &mut Trainer, cfg: &ModelConfig, dir: &Path) {
    let sim = common::SimDir::load(dir);
    let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let s = cfg.crop_px;
    let mut batch: Vec<Crop> = Vec::new();
    let mut counts = [[0usize; 2]; 3];
    let mut errs = Vec::new();
    let mut flush = |batch: &mut Vec<Crop>, trainer: &mut Trainer| {
        if batch.is_empty() {
            return;
        }
        let input = ServingInput {
            rgb: batch.iter().flat_map(|b| b.3.iter().copied()).collect(),
            event: batch.iter().flat_map(|b| b.4.iter().copied()).collect(),
            crop_origin_px: batch.iter().map(|b| b.2).collect(),
            x2_orb: vec![[0.0; 6]; batch.len()],
            track_time_s: vec![0.0; batch.len()],
            // Only the detector's outputs are read.
            pixel_ray: vec![uavcast_model::serving::NEUTRAL_RAY; batch.len()],
            ..Default::default()
        };
        let out = trainer.forward(&input).expect("forward");
        for (i, (kind, p, o, _, _)) in batch.iter().enumerate() {
            counts[*kind][0] += 1;
            let Some(q) = out.best_query(i) else { continue };
            let c = [f64::from(o[0]) + f64::from(q.box_cxcywh[0]) * s as f64, f64::from(o[1]) + f64::from(q.box_cxcywh[1]) * s as f64];
            let e = (c[0] - p[0]).hypot(c[1] - p[1]);
            if *kind == 0 {
                errs.push(e);
                counts[0][1] += usize::from(q.object_prob >= 0.5 && e <= 8.0);
            } else {
                counts[*kind][1] += usize::from(q.object_prob >= 0.6);
            }
        }
        batch.clear();
    };
    for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
        let f = f.expect("frame");
        let v = f.as_ref().expect("view");
        cues.events(&v, None).expect("events");
        let Some((_, p)) = sim.eligible(v.timestamp_ns) else { continue };
        let ev = cues.event_frame().counts();
        let push = |kind: usize, c: [f64; 2], batch: &mut Vec<_>| {
            if let Some(r) = window(c[0], c[1], s, v.width, v.height) {
                let rgb = rgb_to_input(cfg, &v.rgb_crop(r)).expect("rgb");
                let evt = events_to_input(cfg, &event_crop(ev, v.width, r)).expect("evt");
                batch.push((kind, p, [r.x as f32, r.y as f32], rgb, evt));
            }
        };
        let m = 0.35 * s as f64;
        push(0, [p[0] + rng.gen_range(-m..=m), p[1] + rng.gen_range(-m..=m)], &mut batch);
        let far = |c: [f64; 2]| (c[0] - p[0]).hypot(c[1] - p[1]) >= 64.0;
        if let Some(b) = cues.foreground_blobs().expect("blobs").iter().find(|b| far(b.centroid.map(f64::from))) {
            push(1, b.centroid.map(f64::from), &mut batch);
        }
        let c = [rng.gen_range(0.0..v.width as f64), rng.gen_range(0.0..v.height as f64)];
        if far(c) {
            push(2, c, &mut batch);
        }
        if batch.len() >= 32 {
            flush(&mut batch, trainer);
        }
    }
    flush(&mut batch, trainer);
    errs.sort_by(f64::total_cmp);
    let r = |k: usize| 100.0 * counts[k][1] as f64 / counts[k][0].max(1) as f64;
    println!(
        "{}: hit {:.1}% of {} (best-query centre error p50 {:.1} px); false positives: foreground windows {:.1}% of {}, random {:.1}% of {}",
        dir.display(),
        r(0),
        counts[0][0],
        errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN),
        r(1),
        counts[1][0],
        r(2),
        counts[2][0]
    );
}
