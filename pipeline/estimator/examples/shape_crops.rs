//! Size-normalised crops of the drone, for measuring whether its shape (not
//! its apparent size) tells the airframes apart: for every 2nd frame of each
//! SIM_DIR where the drone is visible within 50 m, the model's own
//! `shape_crop` (16 × 16, a window 3 × the true apparent size about the
//! true pixel, normalised; `SHAPE_REFRAME=1` reframes it on the target's
//! contrast), printed as one CSV row `dir,drone,night,size_px,range_m,v0…v255`.
//! Ground truth places the crops: this measures the information in the
//! pixels, not the detector.
//!
//! With `SHAPE_JITTER=k` each crop's centre moves by up to ±k ·
//! `SHAPE_CENTRE_JITTER` of the size and its size is scaled by up to
//! e^±k·`SHAPE_SCALE_JITTER` (seeded); k = 1 is how `uavcast train` cuts its
//! shape samples about a label.
//!
//! Run: `cargo run --release -p uavcast-estimator --example shape_crops -- SIM_DIR… > crops.csv`

mod common;

use std::io::Write;
use std::path::PathBuf;

use uavcast_estimator::frame::CameraStream;

const OUT_SIDE: usize = 16;

fn main() {
    use rand::{Rng, SeedableRng};
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let jitter: f64 = std::env::var("SHAPE_JITTER").ok().and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let reframe = std::env::var("SHAPE_REFRAME").is_ok_and(|v| v == "1");
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for dir in &dirs {
        let sim = common::SimDir::load(dir);
        let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("truth.json")).expect("truth.json")).expect("json");
        let drone = truth["drone"].as_str().unwrap_or("?").to_string();
        let night = truth["night"].as_bool().unwrap_or(false);
        for (k, f) in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None).enumerate() {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            if k % 2 != 0 {
                continue;
            }
            let Some((t, p)) = sim.eligible(view.timestamp_ns) else { continue };
            let Some(size) = t.size_px.filter(|s| *s >= 2.0) else { continue };
            let (p, size) = if jitter > 0.0 {
                use uavcast_estimator::dataset::{SHAPE_CENTRE_JITTER, SHAPE_SCALE_JITTER};
                let (j, z) = (SHAPE_CENTRE_JITTER * jitter * size, SHAPE_SCALE_JITTER * jitter);
                ([p[0] + rng.gen_range(-j..=j), p[1] + rng.gen_range(-j..=j)], size * rng.gen_range(-z..=z).exp())
            } else {
                (p, size)
            };
            let head = uavcast_model::config::ShapeHeadConfig { crop_px: OUT_SIDE, reframe, ..uavcast_model::config::ShapeHeadConfig::standard() };
            let Some(crop) = uavcast_model::samples::shape_crop(&head, view.rgb, view.width, view.height, p, size) else { continue };
            write!(out, "{},{drone},{},{size:.2},{:.2}", dir.display(), u8::from(night), t.range_m).expect("write");
            for v in crop {
                write!(out, ",{v:.3}").expect("write");
            }
            writeln!(out).expect("write");
        }
    }
}
