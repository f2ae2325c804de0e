//! Size-normalised crops of the drone, for measuring whether its shape (not
//! its apparent size) tells the airframes apart: for every 2nd frame of each
//! SIM_DIR where the drone is visible within 50 m, a window of side
//! `3 × true apparent size` about its true pixel, area-resampled to 16×16
//! grey, printed as one CSV row `dir,drone,night,size_px,range_m,g0…g255`.
//! Ground truth places the crops: this measures the information in the
//! pixels, not the detector.
//!
//! With `SHAPE_JITTER=k` each crop's centre moves by up to ±0.15·k of the
//! size and its size is scaled by up to e^±0.25·k (seeded); k = 1 is how
//! `uavcast train` cut its first shape samples about a label.
//!
//! Run: `cargo run --release -p uavcast-estimator --example shape_crops -- SIM_DIR… > crops.csv`

mod common;

use std::io::Write;
use std::path::PathBuf;

use uavcast_estimator::frame::CameraStream;

const OUT_SIDE: usize = 16;
/// Sub-samples per output pixel side (area resampling).
const SUB: usize = 4;

fn main() {
    use rand::{Rng, SeedableRng};
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let jitter: f64 = std::env::var("SHAPE_JITTER").ok().and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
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
                let (j, z) = (0.15 * jitter * size, 0.25 * jitter);
                ([p[0] + rng.gen_range(-j..=j), p[1] + rng.gen_range(-j..=j)], size * rng.gen_range(-z..=z).exp())
            } else {
                (p, size)
            };
            let side = 3.0 * size;
            let (x0, y0) = (p[0] - side / 2.0, p[1] - side / 2.0);
            if x0 < 0.0 || y0 < 0.0 || x0 + side >= view.width as f64 - 1.0 || y0 + side >= view.height as f64 - 1.0 {
                continue;
            }
            let grey = |x: f64, y: f64| -> f64 {
                let (xi, yi) = (x.floor() as usize, y.floor() as usize);
                let (fx, fy) = (x - xi as f64, y - yi as f64);
                let at = |xx: usize, yy: usize| {
                    let i = (yy * view.width + xx) * 3;
                    0.299 * f64::from(view.rgb[i]) + 0.587 * f64::from(view.rgb[i + 1]) + 0.114 * f64::from(view.rgb[i + 2])
                };
                at(xi, yi) * (1.0 - fx) * (1.0 - fy) + at(xi + 1, yi) * fx * (1.0 - fy) + at(xi, yi + 1) * (1.0 - fx) * fy + at(xi + 1, yi + 1) * fx * fy
            };
            write!(out, "{},{drone},{},{size:.2},{:.2}", dir.display(), u8::from(night), t.range_m).expect("write");
            let cell = side / OUT_SIDE as f64;
            for oy in 0..OUT_SIDE {
                for ox in 0..OUT_SIDE {
                    let mut acc = 0.0;
                    for sy in 0..SUB {
                        for sx in 0..SUB {
                            let x = x0 + (ox as f64 + (sx as f64 + 0.5) / SUB as f64) * cell;
                            let y = y0 + (oy as f64 + (sy as f64 + 0.5) / SUB as f64) * cell;
                            acc += grey(x, y);
                        }
                    }
                    write!(out, ",{:.0}", acc / (SUB * SUB) as f64).expect("write");
                }
            }
            writeln!(out).expect("write");
        }
    }
}
