//! Where the range error of correct detections comes from: the online
//! estimator with a trained model on simulated logs, and per eligible frame
//! whose detection lies within 10 px of the true pixel, the detector's box
//! side against the true apparent size (`truth.json`'s `size_px`) and the
//! estimated range against the true one, binned by true size. Ground truth
//! measures only.
//!
//! Run: `cargo run --release -p uavcast-estimator --example range_lab -- [--raw] [--range-sigma F] MODEL_DIR SIM_DIR[@K]…`
//! (`ORT_DYLIB_PATH` names libonnxruntime, else the repository's copy).

mod common;

use std::path::PathBuf;

use uavcast_estimator::frame::CameraStream;
use uavcast_estimator::{EstimatorConfig, OnlineEstimator};

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if v.is_empty() { f64::NAN } else { v[v.len() / 2] }
}

fn main() {
    const BINS: [f64; 6] = [0.0, 4.0, 6.0, 9.0, 14.0, 1e9];
    let mut args = std::env::args().skip(1).peekable();
    // `--raw`: f3's per-frame positions, without the position filter.
    let raw = args.next_if(|a| a == "--raw").is_some();
    // `--range-sigma F`: the position filter's range σ fraction.
    let mut cfg = EstimatorConfig { smoothing: !raw, ..EstimatorConfig::default() };
    if args.next_if(|a| a == "--range-sigma").is_some() {
        cfg.filter.range_sigma_fraction = args.next().and_then(|v| v.parse().ok()).expect("--range-sigma F");
    }
    let model_dir = PathBuf::from(args.next().expect("MODEL_DIR SIM_DIR…"));
    let model_files = common::ModelFiles::load(&model_dir);
    for arg in args {
        // `SIM_DIR@K`: also score the size law r = K / α (K in metres: the
        // airframe's physical extent), per frame and smoothed over time.
        let (dir, extent_m) = match arg.split_once('@') {
            Some((d, k)) => (PathBuf::from(d), k.parse::<f64>().ok()),
            None => (PathBuf::from(&arg), None),
        };
        let sim = common::SimDir::load(&dir);
        let model = model_files.session();
        let camera = uavcast_geometry::RigCamera::on_rig(sim.camera, &sim.rig);
        let mut est = OnlineEstimator::new(model, cfg.clone(), camera.clone()).expect("estimator");
        // Per bin: box side / true size, estimated / true range.
        let mut box_ratio = vec![Vec::new(); 5];
        let mut range_ratio = vec![Vec::new(); 5];
        let mut true_range = vec![Vec::new(); 5];
        // (true range, estimated range, r·α of the box, size-law range, smoothed size-law range)
        let mut rows: Vec<[f64; 5]> = Vec::new();
        let mut luma = Vec::new();
        let mut smooth_log_alpha: Option<(i64, f64)> = None;
        for f in CameraStream::new(sim.log.as_slice(), &sim.rig.camera.topic, None, None) {
            let f = f.expect("frame");
            luma.push(f.gray.iter().map(|&v| f64::from(v)).sum::<f64>() / f.gray.len() as f64);
            let e = est.step(f.as_ref().expect("frame"), None).expect("step");
            let Some((t, p)) = sim.eligible(e.timestamp_ns) else { continue };
            let (Some(b), Some(pos), Some(size)) = (e.pixel_box, e.position_m, t.size_px) else { continue };
            if (b.cx - p[0]).hypot(b.cy - p[1]) > 10.0 {
                continue;
            }
            let bin = BINS.windows(2).position(|w| (w[0]..w[1]).contains(&size)).unwrap_or(4);
            let c = sim.rig.camera.rig_from_camera.translation.vector;
            let r = ((pos[0] - c[0]).powi(2) + (pos[1] - c[1]).powi(2) + (pos[2] - c[2]).powi(2)).sqrt();
            let ray = camera.pixel_ray(nalgebra::Vector2::new(b.cx, b.cy)).expect("ray").to_row();
            let log_alpha = f64::from(uavcast_model::arch::heads::log_angular_size([b.w as f32, b.h as f32], &ray));
            // Exponential smoothing of ln α with a 0.5 s time constant, reset
            // after a 0.3 s gap.
            let s = match smooth_log_alpha {
                Some((t0, s)) if e.timestamp_ns - t0 < 300_000_000 => {
                    let k = 1.0 - (-((e.timestamp_ns - t0) as f64 * 1e-9) / 0.5).exp();
                    s + k * (log_alpha - s)
                }
                _ => log_alpha,
            };
            smooth_log_alpha = Some((e.timestamp_ns, s));
            let k = extent_m.unwrap_or(f64::NAN);
            rows.push([t.range_m, r, t.range_m * log_alpha.exp(), k / log_alpha.exp(), k / s.exp()]);
            box_ratio[bin].push(0.5 * (b.w + b.h) / size);
            range_ratio[bin].push(r / t.range_m);
            true_range[bin].push(t.range_m);
        }
        let rmse = |i: usize| (rows.iter().map(|r| (r[i] - r[0]).powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
        let k_oracle = median(rows.iter().map(|r| r[2]).collect());
        let oracle = (rows.iter().map(|r| (k_oracle / (r[2] / r[0]) - r[0]).powi(2)).sum::<f64>() / rows.len() as f64).sqrt();
        println!(
            "{}: {} correct frames; range RMSE model {:.2} m | size law K={:.2}: {:.2} m, smoothed {:.2} m | r·α of the box {} (oracle K {:.3}: {:.2} m) | frame mean grey {}",
            dir.display(),
            rows.len(),
            rmse(1),
            extent_m.unwrap_or(f64::NAN),
            rmse(3),
            rmse(4),
            common::quantiles(rows.iter().map(|r| r[2]).collect(), 3),
            k_oracle,
            oracle,
            common::quantiles(luma, 1),
        );
        for i in 0..5 {
            if box_ratio[i].is_empty() {
                continue;
            }
            println!(
                "  true size {:>2}-{:<3} px: {:>4} frames at {:>5.1} m | box/true size median {:.2} | est/true range median {:.2}",
                BINS[i],
                if BINS[i + 1] > 1e8 { "∞".to_string() } else { BINS[i + 1].to_string() },
                box_ratio[i].len(),
                median(true_range[i].clone()),
                median(box_ratio[i].clone()),
                median(range_ratio[i].clone()),
            );
        }
    }
}
