//! Acquisition recall of the event-blob windows on a simulated log, scored
//! against the simulator's `truth.json` (ground truth used to *measure*
//! only): of the frames where the drone is visible within 50 m, how often
//! does one of the `k` largest candidate blobs put a `crop_px` window over
//! the true pixel, and what rank does the nearest blob have.
//!
//! Run: `cargo run --release -p uavcast-estimator --example acquisition -- SIM_DIR [SIM_DIR…]`
//! (each a `uavcast sim --out` directory: log.mcap, rig.yaml, truth.json).

use std::path::PathBuf;

use uavcast_estimator::frame::CameraStream;
use uavcast_estimator::cues::{CueConfig, CueTracker};

fn main() {
    let crop = 48.0f32;
    let half = crop / 2.0 - crop / 8.0;
    for dir in std::env::args().skip(1).map(PathBuf::from) {
        let log = std::fs::read(dir.join("log.mcap")).expect("log.mcap");
        let rig = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string(dir.join("rig.yaml")).expect("rig")).expect("rig");
        let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("truth.json")).expect("truth")).expect("json");
        let by_stamp: std::collections::HashMap<i64, &serde_json::Value> =
            truth["frames"].as_array().expect("frames").iter().map(|f| (f["timestamp_ns"].as_i64().unwrap_or(0), f)).collect();
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let ks = [1usize, 2, 4, 8, usize::MAX];
        let (mut eligible, mut hits, mut blobs_total) = (0usize, [0usize; 5], 0usize);
        let (mut fg_hits, mut fg_total) = ([0usize; 5], 0usize);
        let mut ranks = Vec::new();
        let mut sizes = Vec::new();
        for f in CameraStream::new(log.as_slice(), &rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let fr = f.as_ref().expect("frame");
            cues.events(&fr, None).expect("events");
            let blobs = cues.candidate_blobs().expect("blobs");
            let fg = cues.foreground_blobs().expect("foreground");
            let Some(t) = by_stamp.get(&fr.timestamp_ns) else { continue };
            if !t["visible"].as_bool().unwrap_or(false) || t["range_m"].as_f64().unwrap_or(1e9) > 50.0 {
                continue;
            }
            eligible += 1;
            blobs_total += blobs.len();
            sizes.push(t["size_px"].as_f64().unwrap_or(0.0));
            let p = [t["pixel"][0].as_f64().unwrap_or(0.0) as f32, t["pixel"][1].as_f64().unwrap_or(0.0) as f32];
            fg_total += fg.len();
            let on = |b: &uavcast_vision::events::EventBlob| (b.centroid[0] - p[0]).abs() <= half && (b.centroid[1] - p[1]).abs() <= half;
            if let Some(r) = fg.iter().position(on) {
                for (i, k) in ks.iter().enumerate() {
                    if r < *k {
                        fg_hits[i] += 1;
                    }
                }
            }
            let rank = blobs.iter().position(|b| (b.centroid[0] - p[0]).abs() <= half && (b.centroid[1] - p[1]).abs() <= half);
            if let Some(r) = rank {
                ranks.push(r);
                for (i, k) in ks.iter().enumerate() {
                    if r < *k {
                        hits[i] += 1;
                    }
                }
            }
        }
        ranks.sort_unstable();
        sizes.sort_by(f64::total_cmp);
        let pct = |n: usize| 100.0 * n as f64 / eligible.max(1) as f64;
        println!(
            "{}: eligible {eligible}, blobs/frame {:.1}, drone size p50 {:.1} px; window over the drone from top-1 {:.1}% top-2 {:.1}% top-4 {:.1}% top-8 {:.1}% any {:.1}%; rank p50 {:?}",
            dir.display(),
            blobs_total as f64 / eligible.max(1) as f64,
            sizes.get(sizes.len() / 2).copied().unwrap_or(0.0),
            pct(hits[0]), pct(hits[1]), pct(hits[2]), pct(hits[3]), pct(hits[4]),
            ranks.get(ranks.len() / 2)
        );
        println!(
            "  foreground blobs/frame {:.1}; window over the drone from top-1 {:.1}% top-2 {:.1}% top-4 {:.1}% top-8 {:.1}% any {:.1}%",
            fg_total as f64 / eligible.max(1) as f64,
            pct(fg_hits[0]), pct(fg_hits[1]), pct(fg_hits[2]), pct(fg_hits[3]), pct(fg_hits[4]),
        );
    }
}
