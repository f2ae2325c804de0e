//! Throughput of the labeller on a simulated log (prints figures; no
//! harness). `cargo bench -p uavcast-label` — release build.
//!
//! * range pipeline: points/s through read → rig frame → static removal →
//!   clustering → per-sensor and merged Temporal-KNN and tracks;
//! * Temporal-KNN alone: cluster points/s through `temporal_knn` (timed
//!   inside the run, per-sensor and merged passes);
//! * ORB: ms per camera frame and per crop as the labeller uses it
//!   (detection and matching in crops around the projected track);
//! * real-time factor: wall time of `label_log` over the log's duration.
//!
//! `UAVCAST_BENCH_SECONDS` (default 20) and `UAVCAST_BENCH_SEED` (default 4)
//! choose the log.

use std::time::Instant;

use uavcast_geometry::{Rig, camchain};
use uavcast_label::{LabelConfig, label_log_bytes};
use uavcast_sim::{DroneType, SimConfig, simulate};

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// CPU time of this process so far (every thread), s (Linux
/// `/proc/self/stat`, clock ticks of 10 ms; `None` elsewhere). Wall time on
/// a shared machine counts other processes' load; the process's own CPU
/// time does not.
fn process_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = &s[s.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn main() {
    let seconds: f64 = env_or("UAVCAST_BENCH_SECONDS", 20.0);
    let seed: u64 = env_or("UAVCAST_BENCH_SEED", 4);
    let t0 = Instant::now();
    let config = SimConfig::cli(seed, seconds, DroneType::Mavic2, false, false);
    let mut log = std::io::Cursor::new(Vec::new());
    let sim = simulate(&config, &mut log).expect("simulate");
    let bytes = log.into_inner();
    let rig = Rig::from_yaml(&sim.rig_yaml).expect("rig");
    let camera = camchain::parse(&sim.camchain_yaml).expect("camchain").camera;
    println!("simulated {seconds} s log (seed {seed}): {:.1} MB in {:.1} s", bytes.len() as f64 / 1e6, t0.elapsed().as_secs_f64());

    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("machine: {threads} hardware threads (the labeller decodes camera frames on a second thread and shares its alignment grids over up to four; other load on the machine slows it)");
    let mut best = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let mut out = None;
    for run in 0..3 {
        let t = Instant::now();
        let c0 = process_cpu_s();
        let o = label_log_bytes(&bytes, &rig, &camera, &LabelConfig::default(), &mut |_| {}).expect("label");
        let wall = t.elapsed().as_secs_f64();
        let cpu = c0.zip(process_cpu_s()).map(|(a, b)| b - a);
        println!("run {run}: label_log {wall:.2} s wall, {} CPU", cpu.map_or("?".to_owned(), |c| format!("{c:.2} s")));
        best_cpu = best_cpu.min(cpu.unwrap_or(f64::INFINITY));
        if wall < best {
            best = wall;
            out = Some(o);
        }
    }
    if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
        println!("load average during the runs: {}", load.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
    }
    let out = out.expect("three runs");
    let s = &out.summary;
    let range_s = s.seconds.read_range_sensors + s.seconds.per_sensor_tracking + s.seconds.clock_offsets + s.seconds.merged_tracking;
    println!("range pipeline: {} points in {:.3} s = {:.2} M points/s", s.points_total, range_s, s.points_total as f64 / range_s / 1e6);
    println!(
        "  read+static+cluster {:.3} s, per-sensor TKNN+tracks {:.3} s, clocks {:.3} s, merged TKNN+tracks {:.3} s",
        s.seconds.read_range_sensors, s.seconds.per_sensor_tracking, s.seconds.clock_offsets, s.seconds.merged_tracking
    );
    println!(
        "Temporal-KNN: {} cluster points ({} moving of {} range points) in {:.4} s = {:.2} M points/s (per-sensor and merged runs)",
        s.tknn_points,
        s.points_moving,
        s.points_total,
        s.seconds.temporal_knn,
        s.tknn_points as f64 / s.seconds.temporal_knn.max(1e-12) / 1e6
    );
    println!(
        "ORB: {:.3} ms per camera frame ({} frames; {} crops, {:.3} ms per crop, detection + matching)",
        1e3 * s.orb_seconds / s.frames.max(1) as f64,
        s.frames,
        s.orb_crops,
        1e3 * s.orb_seconds / s.orb_crops.max(1) as f64
    );
    println!(
        "camera pass {:.2} s for {} decoded frames ({:.2} ms/frame incl. JPEG decode, events, blobs, ORB)",
        s.seconds.read_camera,
        s.frames_decoded,
        1e3 * s.seconds.read_camera / s.frames_decoded.max(1) as f64
    );
    println!("alignment {:.3} s, bearings {:.3} s ({} in the tracks), labels {:.3} s", s.seconds.align, s.seconds.bearings, s.bearings, s.seconds.labels);
    println!(
        "real-time factor: {best:.2} s wall for a {seconds} s log = {:.3} (target: < 10 s on 2 cores); CPU time (all threads) {best_cpu:.2} s = {:.3}",
        best / seconds,
        best_cpu / seconds
    );
    println!("labelled {} of {} frames", s.labelled, s.frames);

    // ORB on whole frames (8 levels, scale 1.2, 500 features: the OpenCV
    // defaults), for comparison with the crops the labeller uses.
    let mut frames = Vec::new();
    let reader = uavcast_log::LogReader::new(std::io::Cursor::new(&bytes[..])).with_topics([rig.camera.topic.clone()]);
    for item in reader.stamp_ordered(uavcast_log::DEFAULT_REORDER_DEPTH) {
        let Ok(m) = item else { continue };
        let image = match &m.message {
            uavcast_log::RosMessage::CompressedImage(c) => c.to_dynamic_image(),
            uavcast_log::RosMessage::Image(i) => i.to_dynamic_image(),
            uavcast_log::RosMessage::PointCloud2(_)
            | uavcast_log::RosMessage::LivoxCustomMsg(_)
            | uavcast_log::RosMessage::CameraInfo(_)
            | uavcast_log::RosMessage::PointStamped(_)
            | uavcast_log::RosMessage::PoseStamped(_) => continue,
        };
        if let Ok(image) = image {
            frames.push(image);
        }
        if frames.len() == 20 {
            break;
        }
    }
    // The grey conversion of the decoded frames: `image`'s and the labeller's (same bytes).
    let grey_ms = |f: &dyn Fn(&image::DynamicImage) -> image::GrayImage| {
        let t = Instant::now();
        for image in &frames {
            std::hint::black_box(f(image));
        }
        1e3 * t.elapsed().as_secs_f64() / frames.len().max(1) as f64
    };
    let (theirs, ours) = (grey_ms(&|i| i.to_luma8()), grey_ms(&uavcast_label::luma::to_luma8));
    println!("grey levels of a decoded frame: image's to_luma8 {theirs:.2} ms, uavcast_label::luma {ours:.2} ms");
    let frames: Vec<image::GrayImage> = frames.iter().map(uavcast_label::luma::to_luma8).collect();
    let mut orb = uavcast_vision::orb::Orb::new(uavcast_vision::orb::OrbConfig::default()).expect("orb");
    let t = Instant::now();
    let mut keypoints = 0;
    for f in &frames {
        let view = uavcast_vision::GrayView::try_from_image(f).expect("view");
        keypoints += orb.detect_and_compute(view).map_or(0, |x| x.keypoints().len());
    }
    println!(
        "ORB on whole {}×{} frames (8 levels, 500 features): {:.2} ms/frame over {} frames, {:.0} keypoints/frame",
        frames.first().map_or(0, |f| f.width()),
        frames.first().map_or(0, |f| f.height()),
        1e3 * t.elapsed().as_secs_f64() / frames.len().max(1) as f64,
        frames.len(),
        keypoints as f64 / frames.len().max(1) as f64
    );
}
