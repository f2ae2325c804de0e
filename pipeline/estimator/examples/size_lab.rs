//! Apparent size measured from the pixels against the simulator's truth:
//! per eligible frame (drone visible within 50 m), the foreground blob whose
//! centroid lies nearest the true pixel (within 3 px + the true size), and
//! its bbox side and √pixels beside `truth.json`'s `size_px`, binned by true
//! size. Ground truth measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example size_lab -- SIM_DIR…`

mod common;

use std::path::PathBuf;

use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;

fn main() {
    const BINS: [f64; 6] = [0.0, 4.0, 6.0, 9.0, 14.0, 1e9];
    for dir in std::env::args().skip(1).map(PathBuf::from) {
        let sim = common::SimDir::load(&dir);
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let mut side = vec![Vec::new(); 5];
        let mut root = vec![Vec::new(); 5];
        let mut found = [0usize; 5];
        let mut eligible = [0usize; 5];
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            let fr = f.as_ref().expect("frame");
            cues.events(&fr, None).expect("events");
            let Some((t, p)) = sim.eligible(fr.timestamp_ns) else { continue };
            let Some(size) = t.size_px else { continue };
            let bin = BINS.windows(2).position(|w| size >= w[0] && size < w[1]).unwrap_or(4);
            eligible[bin] += 1;
            let d = |c: [f32; 2]| (f64::from(c[0]) - p[0]).hypot(f64::from(c[1]) - p[1]);
            let blobs = cues.foreground_blobs().expect("foreground");
            let Some(b) = blobs.iter().filter(|b| d(b.centroid) <= 3.0 + size).min_by(|a, b| d(a.centroid).total_cmp(&d(b.centroid))) else {
                continue;
            };
            found[bin] += 1;
            side[bin].push(b.bbox.width.max(b.bbox.height) as f64 / size);
            root[bin].push((b.pixels as f64).sqrt() / size);
        }
        println!("{}:", dir.display());
        for k in 0..5 {
            println!(
                "  true {:>2}-{:<3} px: {:>4}/{:<4} found; bbox side / true {}; √pixels / true {}",
                BINS[k], BINS[k + 1].min(99.0), found[k], eligible[k], common::quantiles(std::mem::take(&mut side[k]), 2), common::quantiles(std::mem::take(&mut root[k]), 2)
            );
        }
    }
}
