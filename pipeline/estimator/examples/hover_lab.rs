//! Whether the detector sees a drone that holds still: on every 3rd frame
//! where the drone is visible within 50 m, one window centred on the true
//! pixel, the best query's `object_prob` (a hit at the estimator's
//! `object_threshold`) and the window's |events| (summed as the model sees
//! them: each pixel clamped at `event_count_scale`), and the same window
//! with its event crop zeroed; binned by the drone's
//! true image speed. With `HOVER_LAB_SERIES` set, also every such frame:
//! speed, both scores, the event count, and whether a foreground blob
//! (the acquisition cue) lies within 8 px of the true pixel. Ground truth
//! places the window; it measures only.
//!
//! Session 28 (`pipeline/estimator/RESULTS.md`): on s201 the shipped model
//! scores 0.95 up to the moment the drone decelerates to a hover against
//! grey ground, then 0.15 for 6 s, while the foreground cue holds it; at
//! night the drone's event crop is sensor noise and zeroing it raises the
//! score.
//!
//! Run: `cargo run --release -p uavcast-estimator --example hover_lab -- MODEL_DIR SIM_DIR…`
//! (`ORT_DYLIB_PATH` names libonnxruntime, else the repository's copy).

mod common;

use std::path::PathBuf;

use uavcast_estimator::EstimatorConfig;
use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;
use uavcast_model::serving::ServingOutput;

/// The most confident query's `object_prob` of the first window.
fn best_prob(out: &ServingOutput) -> f32 {
    (0..out.queries).filter_map(|m| out.query(0, m)).map(|q| q.object_prob).fold(0.0, f32::max)
}

fn main() {
    const BINS: [f64; 5] = [0.0, 10.0, 30.0, 100.0, 1e9];
    let mut args = std::env::args().skip(1).map(PathBuf::from);
    let model_dir = args.next().expect("MODEL_DIR SIM_DIR…");
    let series = std::env::var_os("HOVER_LAB_SERIES").is_some();
    let hit = EstimatorConfig::default().object_threshold;
    let model_files = common::ModelFiles::load(&model_dir);
    for dir in args {
        let (sim, mut model, cfg, camera) = model_files.open(&dir);
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let mut prev: Option<(i64, [f64; 2])> = None;
        // Per speed bin: windows, hits, hits without events, summed |events|.
        let mut stats = [[0.0f64; 4]; 4];
        for (i, f) in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None).enumerate() {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            cues.events(&view, None).expect("events");
            let Some((_, p)) = sim.eligible(view.timestamp_ns) else {
                prev = None;
                continue;
            };
            let speed = prev.map(|(t, q)| (p[0] - q[0]).hypot(p[1] - q[1]) / ((view.timestamp_ns - t) as f64 * 1e-9));
            prev = Some((view.timestamp_ns, p));
            let (Some(speed), true) = (speed, i % 3 == 0) else { continue };
            let Some((_, mut input)) = common::window_at(&cfg, &view, &cues, &camera, p) else { continue };
            let with = best_prob(&model.run(&input).expect("model"));
            let events: f64 = input.event.iter().map(|e| f64::from(e.abs())).sum::<f64>() * f64::from(cfg.event_count_scale);
            input.event.iter_mut().for_each(|e| *e = 0.0);
            let without = best_prob(&model.run(&input).expect("model"));
            if series {
                let fg = cues.foreground_blobs().expect("blobs");
                let near = fg.iter().position(|bl| (f64::from(bl.centroid[0]) - p[0]).hypot(f64::from(bl.centroid[1]) - p[1]) <= 8.0);
                println!("  frame {i}: speed {speed:.0} px/s, object_prob {with:.2} ({without:.2} without events), events {events:.0}, foreground blob within 8 px: {near:?} of {}", fg.len());
            }
            let b = BINS.windows(2).position(|w| (w[0]..w[1]).contains(&speed)).unwrap_or(3);
            let s = &mut stats[b];
            s[0] += 1.0;
            s[1] += f64::from(u8::from(with >= hit));
            s[2] += f64::from(u8::from(without >= hit));
            s[3] += events;
        }
        println!("{}", dir.display());
        for (b, s) in stats.iter().enumerate() {
            if s[0] > 0.0 {
                println!(
                    "  image speed {:>3}-{:<4} px/s: {:>4} windows, object_prob ≥ {hit} on {:.0} % ({:.0} % with the events zeroed), mean |events| per window {:.0}",
                    BINS[b], BINS[b + 1].min(9999.0), s[0], 100.0 * s[1] / s[0], 100.0 * s[2] / s[0], s[3] / s[0]
                );
            }
        }
    }
}
