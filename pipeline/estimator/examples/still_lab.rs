//! What the still-window cue proposes at a stream's start: on every frame
//! of the first `STILL_LAB_S` seconds (default 3), the salient blobs
//! (`CueTracker::salient_blobs`), where the drone's blob ranks among them
//! (within 8 px of the true pixel, frames where it is visible within
//! 50 m), and for each of the top `still_candidates` the best query's
//! `object_prob` of a window on it — so how often a candidate that is not
//! the drone would start a track (≥ the estimator's
//! `acquisition_threshold`). Ground truth only measures.
//!
//! Run: `cargo run --release -p uavcast-estimator --example still_lab -- MODEL_DIR SIM_DIR…`
//! (`ORT_DYLIB_PATH` names libonnxruntime, else the repository's copy;
//! `STILL_LAB_SERIES` prints every frame).

mod common;

use std::path::PathBuf;

use uavcast_estimator::EstimatorConfig;
use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;

fn main() {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let model_dir = args.next().expect("MODEL_DIR SIM_DIR…");
    let seconds: f64 = std::env::var("STILL_LAB_S").ok().and_then(|s| s.parse().ok()).unwrap_or(3.0);
    let series = std::env::var_os("STILL_LAB_SERIES").is_some();
    let est = EstimatorConfig::default();
    let model_files = common::ModelFiles::load(&model_dir);
    for dir in args {
        let (sim, mut model, cfg, camera) = model_files.open(&dir);
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let (mut frames, mut eligible, mut ranked, mut drone_hits, mut other_windows, mut other_hits) = (0, 0, 0, 0, 0, 0);
        let mut blob_counts = Vec::new();
        let mut t0 = None;
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            let t = view.timestamp_ns;
            if (t - *t0.get_or_insert(t)) as f64 * 1e-9 >= seconds {
                break;
            }
            cues.events(&view, None).expect("events");
            let blobs = cues.salient_blobs(&view).expect("salient blobs");
            frames += 1;
            blob_counts.push(blobs.len() as f64);
            let truth = sim.eligible(t).map(|(_, p)| p);
            let near = |c: [f32; 2], p: [f64; 2]| (f64::from(c[0]) - p[0]).hypot(f64::from(c[1]) - p[1]) <= 8.0;
            let rank = truth.and_then(|p| blobs.iter().position(|b| near(b.centroid, p)));
            eligible += usize::from(truth.is_some());
            ranked += usize::from(rank.is_some_and(|r| r < est.still_candidates));
            let mut probs = Vec::new();
            for b in blobs.iter().take(est.still_candidates) {
                let c = b.centroid.map(f64::from);
                let Some((_, input)) = common::window_at(&cfg, &view, &cues, &camera, c) else { continue };
                let out = model.run(&input).expect("model");
                let prob = (0..out.queries).filter_map(|m| out.query(0, m)).map(|q| q.object_prob).fold(0.0, f32::max);
                let hit = prob >= est.acquisition_threshold;
                if truth.is_some_and(|p| near(b.centroid, p)) {
                    drone_hits += usize::from(hit);
                } else {
                    other_windows += 1;
                    other_hits += usize::from(hit);
                }
                probs.push((c.map(|v| v.round() as i64), b.pixels, b.events, prob));
            }
            if series {
                println!("  {:.3} s: {} salient blobs, drone's rank {rank:?}, top: {probs:?}", (t - t0.unwrap_or(t)) as f64 * 1e-9, blobs.len());
            }
        }
        println!(
            "{}: {frames} frames in {seconds} s, salient blobs {}; drone eligible on {eligible}, among the top {} on {ranked}, its window ≥ {} on {drone_hits}; other candidates {other_windows}, ≥ {} on {other_hits}",
            dir.display(),
            common::quantiles(blob_counts, 0),
            est.still_candidates,
            est.acquisition_threshold,
            est.acquisition_threshold
        );
    }
}
