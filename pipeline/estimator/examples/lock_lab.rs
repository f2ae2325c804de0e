//! Why a track stays on something that is not the drone: the online
//! estimator runs over a simulated log; on every frame it reports a
//! detection more than 10 px from the true pixel (drone visible within
//! 50 m), a window centred on the true pixel measures what the model would
//! have said about the drone (its best `object_prob`), and a second cue
//! tracker says whether a foreground blob lay within 8 px of the tracked
//! pixel and of the true pixel (and the true one's rank by size), and how
//! often correct detections have such a blob. On frames where the drone is
//! in the image within 50 m but wholly hidden, what was reported instead
//! (score, window source, foreground support). Ground
//! truth places the extra window and scores; it measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example lock_lab -- MODEL_DIR SIM_DIR…`
//! (`ORT_DYLIB_PATH` names libonnxruntime, else the repository's copy).

mod common;

use std::path::PathBuf;

use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;
use uavcast_estimator::{EstimatorConfig, StreamState};

fn main() {
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let model_dir = args.next().expect("MODEL_DIR SIM_DIR…");
    let model_files = common::ModelFiles::load(&model_dir);
    for dir in args {
        let (sim, mut model, cfg, camera) = model_files.open(&dir);
        let est_cfg = EstimatorConfig::default();
        let mut state = StreamState::new(est_cfg.clone(), camera.clone()).expect("state");
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let (mut eligible, mut wrong, mut correct, mut fg_at_correct) = (0usize, 0usize, 0usize, 0usize);
        let (mut tracked_score, mut true_prob) = (Vec::new(), Vec::new());
        let (mut fg_at_track, mut fg_at_true, mut true_would_win, mut true_would_win_with_bonus) = (0usize, 0usize, 0usize, 0usize);
        let mut true_rank = Vec::new();
        let (mut hidden, mut hidden_reported, mut hidden_fg, mut hidden_score) = (0usize, 0usize, 0usize, Vec::new());
        let mut hidden_sources = std::collections::BTreeMap::new();
        // Runs of consecutive reports without a foreground blob within 8 px:
        // (on the drone, not on it) — frames that a "K unsupported frames
        // in a row end the track" rule would turn to "not detected".
        let (mut run, mut cut_correct, mut cut_other) = (0usize, [0usize; 4], [0usize; 4]);
        // The same with the support radius grown to half the box diagonal.
        let (mut run_sized, mut cut_correct_sized, mut cut_other_sized) = (0usize, [0usize; 4], [0usize; 4]);
        const KS: [usize; 4] = [5, 10, 15, 30];
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            let e = state.step(&mut model, view, None).expect("step");
            cues.events(&view, None).expect("events");
            let blobs = cues.foreground_blobs().expect("blobs");
            // The largest-first index of a blob whose centroid lies within `r` px of `q`.
            let near = |q: [f64; 2], r: f64| blobs.iter().position(|bl| (f64::from(bl.centroid[0]) - q[0]).hypot(f64::from(bl.centroid[1]) - q[1]) <= r);
            if let Some(b) = e.pixel_box.filter(|_| e.detected) {
                let supported = near([b.cx, b.cy], 8.0).is_some();
                let supported_sized = near([b.cx, b.cy], 8f64.max(0.5 * b.w.hypot(b.h))).is_some();
                run = if supported { 0 } else { run + 1 };
                run_sized = if supported_sized { 0 } else { run_sized + 1 };
                let on_drone = sim.eligible(view.timestamp_ns).is_some_and(|(_, p)| (b.cx - p[0]).hypot(b.cy - p[1]) <= 10.0);
                for (i, k) in KS.iter().enumerate() {
                    if run > *k {
                        if on_drone { cut_correct[i] += 1 } else { cut_other[i] += 1 }
                    }
                    if run_sized > *k {
                        if on_drone { cut_correct_sized[i] += 1 } else { cut_other_sized[i] += 1 }
                    }
                }
            } else {
                run = 0;
                run_sized = 0;
            }
            if sim.hidden(view.timestamp_ns) {
                hidden += 1;
                if let Some(b) = e.pixel_box.filter(|_| e.detected) {
                    hidden_reported += 1;
                    hidden_score.push(b.score);
                    *hidden_sources.entry(format!("{:?}", e.source)).or_insert(0usize) += 1;
                    hidden_fg += usize::from(near([b.cx, b.cy], 8.0).is_some());
                }
                continue;
            }
            let Some((_, p)) = sim.eligible(view.timestamp_ns) else { continue };
            eligible += 1;
            let Some(b) = e.pixel_box.filter(|_| e.detected) else { continue };
            if (b.cx - p[0]).hypot(b.cy - p[1]) <= 10.0 {
                correct += 1;
                fg_at_correct += usize::from(near([b.cx, b.cy], 8.0).is_some());
                continue;
            }
            wrong += 1;
            tracked_score.push(b.score);
            fg_at_track += usize::from(near([b.cx, b.cy], 8.0).is_some());
            if let Some(r) = near(p, 8.0) {
                fg_at_true += 1;
                true_rank.push(r as f64 + 1.0);
            }
            let Some((rect, input)) = common::window_at(&cfg, &view, &cues, &camera, p) else { continue };
            let out = model.run(&input).expect("model");
            let s = cfg.crop_px as f64;
            let on_drone = (0..out.queries)
                .filter_map(|m| out.query(0, m))
                .filter(|q| {
                    let c = [rect.x as f64 + f64::from(q.box_cxcywh[0]) * s, rect.y as f64 + f64::from(q.box_cxcywh[1]) * s];
                    (c[0] - p[0]).hypot(c[1] - p[1]) <= 10.0
                })
                .map(|q| f64::from(q.object_prob))
                .fold(0.0, f64::max);
            true_prob.push(on_drone);
            let acq = f64::from(est_cfg.acquisition_threshold);
            true_would_win += usize::from(on_drone >= acq && on_drone > b.score);
            true_would_win_with_bonus += usize::from(on_drone >= acq && on_drone > b.score + f64::from(est_cfg.gate_preference));
        }
        println!(
            "{}: eligible {eligible}, correct detections {correct} (a foreground blob within 8 px on {:.0} %), wrong {wrong}",
            dir.display(),
            100.0 * fg_at_correct as f64 / correct.max(1) as f64
        );
        println!(
            "  reports after more than K unsupported frames in a row (K {KS:?}): on the drone {cut_correct:?}, elsewhere (wrong, hidden or not eligible) {cut_other:?}"
        );
        println!(
            "  the same, support within half the box diagonal (at least 8 px): on the drone {cut_correct_sized:?}, elsewhere {cut_other_sized:?}"
        );
        if hidden > 0 {
            println!(
                "  hidden in the image within 50 m: {hidden} frames, something reported on {hidden_reported} (sources {hidden_sources:?}; a foreground blob within 8 px on {hidden_fg}); score {}",
                common::quantiles(hidden_score, 2)
            );
        }
        if wrong > 0 {
            println!("  tracked score {}", common::quantiles(tracked_score, 2));
            println!("  best object_prob on the drone (window at the true pixel) {}", common::quantiles(true_prob, 2));
            println!(
                "  foreground blob at the tracked pixel {:.0} %, at the drone {:.0} % (rank {})",
                100.0 * fg_at_track as f64 / wrong as f64,
                100.0 * fg_at_true as f64 / wrong as f64,
                common::quantiles(true_rank, 0)
            );
            println!(
                "  the drone's window would win: without the gate bonus {:.0} %, with it {:.0} %",
                100.0 * true_would_win as f64 / wrong as f64,
                100.0 * true_would_win_with_bonus as f64 / wrong as f64
            );
        }
    }
}
