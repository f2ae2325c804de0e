//! What the detector's class head says about a drone, by its apparent size:
//! on every 3rd frame where the drone is visible within 50 m, one window
//! centred on the true pixel (ground truth places the window — this
//! measures the class head, not the search), the most confident query, and
//! its class probabilities (without "no object", renormalised), averaged
//! per true-size bin. With a shape head, also its mean size-class
//! probabilities for a crop cut about the true pixel at the true apparent
//! size ("true crop") and one cut about the best query's box ("box crop",
//! as the online estimator cuts it). Ground truth measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example class_lab -- [--csv FILE] MODEL_DIR SIM_DIR…`
//! (`--csv`: also every window's row — log, stamp, true size, the best
//! query's box side and its class logits — for offline analysis).
//! (`ORT_DYLIB_PATH` names libonnxruntime, else the repository's copy).

mod common;

use std::io::Write;
use std::path::PathBuf;

use uavcast_estimator::cues::{CueConfig, CueTracker};
use uavcast_estimator::frame::CameraStream;

fn main() {
    const BINS: [f64; 6] = [0.0, 4.0, 6.0, 9.0, 14.0, 1e9];
    let mut args = std::env::args().skip(1).map(PathBuf::from).peekable();
    let mut csv = args.next_if(|a| a.as_os_str() == "--csv").map(|_| {
        let path = args.next().expect("--csv FILE");
        let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("--csv FILE"));
        writeln!(f, "log,timestamp_ns,true_size_px,box_side_px,class_logits").expect("csv");
        f
    });
    let model_dir = args.next().expect("MODEL_DIR SIM_DIR…");
    let model_files = common::ModelFiles::load(&model_dir);
    for dir in args {
        let (sim, mut model, cfg, camera) = model_files.open(&dir);
        let mut cues = CueTracker::new(CueConfig::default()).expect("cues");
        let classes = cfg.num_classes;
        let mut sums = vec![vec![0.0f64; classes]; 5];
        let mut counts = [0usize; 5];
        let size_classes = cfg.shape_head.as_ref().map_or(0, |h| h.size_classes);
        let mut shape_true = vec![vec![0.0f64; size_classes]; 5];
        let mut shape_box = vec![vec![0.0f64; size_classes]; 5];
        for (i, f) in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None).enumerate() {
            let f = f.expect("frame");
            let view = f.as_ref().expect("frame");
            cues.events(&view, None).expect("events");
            let Some((t, p)) = sim.eligible(view.timestamp_ns) else { continue };
            let (Some(size), true) = (t.size_px, i % 3 == 0) else { continue };
            let Some((rect, mut input)) = common::window_at(&cfg, &view, &cues, &camera, p) else { continue };
            if let Some(h) = &cfg.shape_head {
                input.shape_crop = uavcast_model::samples::shape_crop(h, view.rgb, view.width, view.height, p, size).expect("crop");
            }
            let out = model.run(&input).expect("model");
            let best = (0..out.queries).filter_map(|m| out.query(0, m)).max_by(|a, b| a.object_prob.total_cmp(&b.object_prob));
            let Some(q) = best else { continue };
            let bin = BINS.windows(2).position(|w| (w[0]..w[1]).contains(&size)).unwrap_or(4);
            let softmax = |l: &[f32]| {
                let e: Vec<f64> = l.iter().map(|&v| f64::from(v).exp()).collect();
                let z: f64 = e.iter().sum();
                e.into_iter().map(move |v| v / z)
            };
            if let (Some(h), Some(l)) = (&cfg.shape_head, out.shape_logits_of(0)) {
                shape_true[bin].iter_mut().zip(softmax(l)).for_each(|(s, v)| *s += v);
                let s = cfg.crop_px as f64;
                let [cx, cy, bw, bh] = q.box_cxcywh.map(f64::from);
                let centre = [rect.x as f64 + cx * s, rect.y as f64 + cy * s];
                input.shape_crop = uavcast_model::samples::shape_crop(h, view.rgb, view.width, view.height, centre, 0.5 * (bw + bh) * s).expect("crop");
                let out = model.run(&input).expect("model");
                if let Some(l) = out.shape_logits_of(0) {
                    shape_box[bin].iter_mut().zip(softmax(l)).for_each(|(s, v)| *s += v);
                }
            }
            if let Some(f) = csv.as_mut() {
                let side = 0.5 * f64::from(q.box_cxcywh[2] + q.box_cxcywh[3]) * cfg.crop_px as f64;
                let logits: Vec<String> = q.class_logits.iter().map(|l| format!("{l:.4}")).collect();
                writeln!(f, "{},{},{size:.3},{side:.3},{}", dir.display(), view.timestamp_ns, logits.join(" ")).expect("csv");
            }
            let e: Vec<f64> = q.class_logits[..classes].iter().map(|&l| f64::from(l).exp()).collect();
            let total: f64 = e.iter().sum();
            for (s, v) in sums[bin].iter_mut().zip(&e) {
                *s += v / total;
            }
            counts[bin] += 1;
        }
        println!("{}", dir.display());
        for b in 0..5 {
            if counts[b] == 0 {
                continue;
            }
            let mean: Vec<String> = sums[b].iter().map(|s| format!("{:.2}", s / counts[b] as f64)).collect();
            let shape = |v: &[f64]| v.iter().map(|s| format!("{:.2}", s / counts[b] as f64)).collect::<Vec<_>>().join(", ");
            let shape_text = if size_classes > 0 {
                format!(" | shape head, true crop [{}], box crop [{}]", shape(&shape_true[b]), shape(&shape_box[b]))
            } else {
                String::new()
            };
            println!("  true size {:>2}-{:<3} px: {:>4} windows | mean class probabilities [{}]{shape_text}", BINS[b], BINS[b + 1].min(999.0), counts[b], mean.join(", "));
        }
    }
}
