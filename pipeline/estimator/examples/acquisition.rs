//! Acquisition recall of the cue windows on a simulated log, scored
//! against the simulator's `truth.json` (ground truth used to *measure*
//! only): of the frames where the drone is visible within 50 m, how often
//! does one of the `k` largest candidate blobs — event blobs, then
//! foreground blobs — put a 48-px window over the true pixel, and what rank
//! does the nearest event blob have.
//!
//! Run: `cargo run --release -p uavcast-estimator --example acquisition -- SIM_DIR [SIM_DIR…]`
//! (each a `uavcast sim --out` directory: log.mcap, rig.yaml, truth.json).

mod common;

use std::path::PathBuf;

use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;
use uavcast_vision::events::EventBlob;

const TOP_K: [usize; 5] = [1, 2, 4, 8, usize::MAX];

/// Blobs seen and, per `TOP_K`, frames where one of the k largest lay on the drone.
#[derive(Default)]
struct Recall {
    blobs: usize,
    hits: [usize; 5],
    ranks: Vec<usize>,
}

impl Recall {
    fn add(&mut self, blobs: &[EventBlob], p: [f32; 2], half: f32) {
        self.blobs += blobs.len();
        let on = |b: &EventBlob| (b.centroid[0] - p[0]).abs() <= half && (b.centroid[1] - p[1]).abs() <= half;
        if let Some(r) = blobs.iter().position(on) {
            self.ranks.push(r);
            for (hit, k) in self.hits.iter_mut().zip(TOP_K) {
                *hit += usize::from(r < k);
            }
        }
    }

    fn line(&mut self, eligible: usize) -> String {
        self.ranks.sort_unstable();
        let pct = |n: usize| 100.0 * n as f64 / eligible.max(1) as f64;
        let h = self.hits.map(pct);
        format!(
            "blobs/frame {:.1}; window over the drone from top-1 {:.1}% top-2 {:.1}% top-4 {:.1}% top-8 {:.1}% any {:.1}%; rank p50 {:?}",
            self.blobs as f64 / eligible.max(1) as f64,
            h[0], h[1], h[2], h[3], h[4],
            self.ranks.get(self.ranks.len() / 2)
        )
    }
}

fn main() {
    let crop = 48.0f32;
    let half = crop / 2.0 - crop / 8.0;
    for dir in std::env::args().skip(1).map(PathBuf::from) {
        let sim = common::SimDir::load(&dir);
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let (mut eligible, mut events, mut foreground, mut sizes) = (0usize, Recall::default(), Recall::default(), Vec::new());
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let fr = f.as_ref().expect("frame");
            cues.events(&fr, None).expect("events");
            let Some((t, p)) = sim.eligible(fr.timestamp_ns) else { continue };
            eligible += 1;
            sizes.push(t.size_px.unwrap_or(0.0));
            let p = p.map(|v| v as f32);
            events.add(&cues.candidate_blobs().expect("blobs"), p, half);
            foreground.add(&cues.foreground_blobs().expect("foreground"), p, half);
        }
        sizes.sort_by(f64::total_cmp);
        println!(
            "{}: eligible {eligible}, drone size p50 {:.1} px\n  event blobs: {}\n  foreground blobs: {}",
            dir.display(),
            sizes.get(sizes.len() / 2).copied().unwrap_or(0.0),
            events.line(eligible),
            foreground.line(eligible)
        );
    }
}
