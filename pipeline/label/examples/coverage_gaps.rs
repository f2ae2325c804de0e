//! Where a log's labels are missing, and why: a timeline in 0.5-s bins of
//! the frames where the drone is visible within 50 m, the frames labelled,
//! the drone returns per range sensor (from the simulator's truth), the
//! labeller's reject reasons, the clusters each sensor formed within 1.5 m
//! of the drone (after static removal: what the tracker could use) and the
//! drone's true speed, then the labeller's tracks and sensor clocks.
//!
//! ```text
//! cargo run --release -p uavcast-label --example coverage_gaps -- [--seconds S] [--frames] [--no-bearings] [--tracklets] [--bearing-gap] [--clock-extrapolate S] [--steady-psd Q] [--tknn-skip S] [--sensors NAME,...] [--profile] CASE...
//! ```
//!
//! A CASE is `SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]`, as in the
//! `accuracy` example.
//! `--frames` adds the cues of each frame the labeller found uncertain and
//! every label more than 3 px off (with the track's member clusters about
//! it and their mean offset from the truth); `--no-bearings` labels without
//! the image bearings; `--tracklets` and `--bearing-gap` turn on the
//! session-15 experiment (as in `accuracy`); `--clock-extrapolate S` as in
//! `accuracy`; `--tknn-skip S` sets `LabelConfig::tknn_skip_s` (0: Algorithm
//! 1's consecutive frames only); `--sensors` keeps only the named range sensors (as
//! in `accuracy`); `--profile` prints Algorithm 2's loss over the camera
//! clock offset, with the true offset.
//! The truth is used here for the report only.

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::{BTreeMap, HashMap, HashSet};

use uavcast_label::LabelConfig;

fn main() {
    let mut seconds = 14.0;
    let mut per_frame = false;
    let mut bearings = true;
    let mut tracklet_min_points = LabelConfig::default().bearing_tracklet_min_points;
    let mut bearing_max_gap_s = LabelConfig::default().bearing_max_gap_s;
    let mut clock_extrapolate_s = LabelConfig::default().clock_extrapolate_s;
    let mut steady_jerk_psd_m2_per_s5 = LabelConfig::default().steady_jerk_psd_m2_per_s5;
    let mut tknn_skip_s = LabelConfig::default().tknn_skip_s;
    let mut sensors: Option<Vec<String>> = None;
    let mut profile = false;
    let mut cases = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--seconds" {
            seconds = args.next().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
                eprintln!("--seconds needs a number");
                std::process::exit(2)
            });
            continue;
        }
        if a == "--no-bearings" {
            bearings = false;
            continue;
        }
        if a == "--tracklets" {
            tracklet_min_points = 8;
            continue;
        }
        if a == "--clock-extrapolate" {
            clock_extrapolate_s = args.next().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
                eprintln!("--clock-extrapolate needs a number of seconds");
                std::process::exit(2)
            });
            continue;
        }
        if a == "--steady-psd" {
            steady_jerk_psd_m2_per_s5 = args.next().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
                eprintln!("--steady-psd needs m²/s⁵ (0: one mode)");
                std::process::exit(2)
            });
            continue;
        }
        if a == "--tknn-skip" {
            tknn_skip_s = args.next().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
                eprintln!("--tknn-skip needs seconds (0: the paper's pairing only)");
                std::process::exit(2)
            });
            continue;
        }
        if a == "--bearing-gap" {
            bearing_max_gap_s = 0.1;
            continue;
        }
        if a == "--sensors" {
            sensors = args.next().map(|s| s.split(',').map(str::to_string).collect());
            continue;
        }
        if a == "--profile" {
            profile = true;
            continue;
        }
        if a == "--frames" {
            per_frame = true;
            continue;
        }
        let case = common::parse_case(&a).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
        cases.push(case);
    }
    for (seed, drone, night, ros1, layout) in cases {
        let mut log = common::sim_on(layout, seed, seconds, drone, night, ros1);
        if let Some(keep) = &sensors {
            common::keep_range_sensors(&mut log, keep);
        }
        let config = LabelConfig {
            diagnostics: true,
            bearings,
            bearing_tracklet_min_points: tracklet_min_points,
            bearing_max_gap_s,
            clock_extrapolate_s,
            steady_jerk_psd_m2_per_s5,
            tknn_skip_s,
            ..LabelConfig::default()
        };
        let out = common::label(&log, &config);
        let f = common::figures(&log, &out);
        println!("## seed {seed} {} {} {}", drone.name(), if night { "night" } else { "day" }, if ros1 { "ros1" } else { "ros2" });
        println!("{}", f.line());
        if profile {
            let reference = out.summary.sensor_clocks.iter().find(|c| c.reference);
            let true_offset_ms = reference
                .and_then(|c| log.truth.sensors.iter().find(|t| t.topic == c.topic))
                .map(|t| t.clock.offset_ns as f64 * 1e-6);
            let estimate_ms = out.summary.camera_to_reference_ns as f64 * 1e-6;
            println!("offset profile (δ ms: loss), estimate {estimate_ms:.1} ms, truth {true_offset_ms:?} ms:");
            if let Some(d) = &out.diagnostics {
                let line: Vec<String> = d.offset_profile.iter().map(|(o, l, _)| format!("{:.0}: {l:.2}", o * 1e3)).collect();
                println!("  {}", line.join(", "));
            }
        }
        let t0 = log.truth.frames.first().map_or(0, |f| f.timestamp_ns);
        let bin = |t: i64| ((t - t0) as f64 * 1e-9 / 0.5).floor() as i64;
        let labelled: HashSet<i64> = out.rows.iter().map(|r| r.timestamp_ns).collect();
        let rejects: HashMap<i64, &str> = out.diagnostics.as_ref().map_or_else(HashMap::new, |d| {
            d.rejects.iter().map(|(t, r)| (*t, r.as_str())).collect()
        });
        let mut sensors: Vec<String> = Vec::new();
        for s in &log.truth.scans {
            if !sensors.contains(&s.sensor) {
                sensors.push(s.sensor.clone());
            }
        }
        #[derive(Default)]
        struct Bin {
            visible: usize,
            labelled: usize,
            range_m: f64,
            returns: BTreeMap<String, usize>,
            reasons: BTreeMap<String, usize>,
            clusters: BTreeMap<String, usize>,
            speed_mps: f64,
            /// Per label: 3-D error against the truth and its claimed σ, m.
            errors: Vec<(f64, f64)>,
        }
        let mut bins: BTreeMap<i64, Bin> = BTreeMap::new();
        for fr in &log.truth.frames {
            let b = bins.entry(bin(fr.timestamp_ns)).or_default();
            b.range_m = fr.range_m;
            b.speed_mps = nalgebra::Vector3::from(fr.velocity_mps).norm();
            if fr.visible && fr.range_m <= 50.0 {
                b.visible += 1;
                if labelled.contains(&fr.timestamp_ns) {
                    b.labelled += 1;
                } else {
                    *b.reasons.entry(rejects.get(&fr.timestamp_ns).copied().unwrap_or("NoTrack").to_string()).or_default() += 1;
                }
            }
        }
        for r in &out.rows {
            let Some(fr) = log.truth.frames.iter().find(|f| f.timestamp_ns == r.timestamp_ns) else { continue };
            let e = (nalgebra::Vector3::from(r.position_in_rig_m) - nalgebra::Vector3::from(fr.position_m)).norm();
            bins.entry(bin(r.timestamp_ns)).or_default().errors.push((e, r.position_sigma_m));
        }
        for s in &log.truth.scans {
            *bins.entry(bin(s.reference_start_ns)).or_default().returns.entry(s.sensor.clone()).or_default() += s.drone_returns;
        }
        // Clusters within 1.5 m of the true position at the cluster's true time.
        let data = uavcast_label::ingest::read_range_data(
            std::io::Cursor::new(&log.bytes[..]),
            log.bytes.len() as u64,
            &log.rig,
            &LabelConfig::default(),
            &mut |_| {},
        )
        .expect("the simulated log reads");
        let names: Vec<String> = log.rig.range_sensors().map(|s| s.name.clone()).collect();
        let truth_at = |t_ns: i64| {
            let i = log.truth.frames.partition_point(|f| f.timestamp_ns < t_ns).min(log.truth.frames.len() - 1);
            nalgebra::Vector3::from(log.truth.frames[i].position_m)
        };
        // Each cluster's true time on the camera clock (the truth's sensor clocks).
        let cluster_times_ns: Vec<Option<i64>> = data
            .clusters
            .iter()
            .map(|c| {
                let clock = log.truth.sensors.iter().find(|s| s.name == names[c.sensor_index])?.clock;
                Some(data.epoch_ns + (c.sensor_time_s * 1e9) as i64 - clock.offset_ns)
            })
            .collect();
        for (c, t) in data.clusters.iter().zip(&cluster_times_ns) {
            let Some(t_cam_ns) = *t else { continue };
            if (truth_at(t_cam_ns) - c.centroid_in_rig).norm() <= 1.5 {
                *bins.entry(bin(t_cam_ns)).or_default().clusters.entry(names[c.sensor_index].clone()).or_default() += 1;
            }
        }
        println!(
            "| t s | range m | speed m/s | visible≤50 | labelled | 3-D err m (median; within 2σ) | drone returns ({}) | drone clusters ({}) | unlabelled because |",
            sensors.join(", "),
            names.join(", ")
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        for (k, b) in &bins {
            let returns: Vec<String> = sensors.iter().map(|s| b.returns.get(s).copied().unwrap_or(0).to_string()).collect();
            let clusters: Vec<String> = names.iter().map(|s| b.clusters.get(s).copied().unwrap_or(0).to_string()).collect();
            let reasons: Vec<String> = b.reasons.iter().map(|(r, n)| format!("{r} {n}")).collect();
            let error = if b.errors.is_empty() {
                String::new()
            } else {
                let mut e: Vec<f64> = b.errors.iter().map(|x| x.0).collect();
                e.sort_by(f64::total_cmp);
                let within = b.errors.iter().filter(|(e, s)| *e <= 2.0 * s).count() as f64 / b.errors.len() as f64;
                format!("{:.2}; {within:.2}", e[e.len() / 2])
            };
            println!(
                "| {:.1} | {:.1} | {:.1} | {} | {} | {error} | {} | {} | {} |",
                *k as f64 * 0.5,
                b.range_m,
                b.speed_mps,
                b.visible,
                b.labelled,
                returns.join(" / "),
                clusters.join(" / "),
                reasons.join(", ")
            );
        }
        if per_frame {
            print_uncertain_frames(&log, &out);
            print_bad_labels(&log, &out, &data.clusters, &cluster_times_ns, &names);
        }
        let s = &out.summary;
        for t in &s.track_list {
            println!(
                "track {:.2}–{:.2} s: {} clusters {:?}, mean range {:.1} m, speed {:.1} m/s",
                (t.start_ns - t0) as f64 * 1e-9,
                (t.end_ns - t0) as f64 * 1e-9,
                t.clusters,
                t.clusters_per_sensor,
                t.mean_range_m,
                t.mean_speed_mps
            );
        }
        for c in &s.sensor_clocks {
            let truth = log.truth.sensors.iter().find(|t| t.topic == c.topic);
            println!(
                "clock {}: estimated {} reference {}{} inliers {} rms {:.3} m, offset error {} (true clock offset {})",
                c.name,
                c.estimated,
                c.reference,
                if c.sparse_pairing { " sparse pairing" } else { "" },
                c.inliers,
                c.rms_m,
                truth.map_or("?".into(), |t| format!("{:.1} ms", (c.offset_to_camera_ns as f64 + t.clock.offset_ns as f64) * 1e-6)),
                truth.map_or("?".into(), |t| format!("{:.1} ms", t.clock.offset_ns as f64 * 1e-6))
            );
        }
        println!("rejected {:?}, align matched {}/{}, bearings {}", s.rejected, s.align_frames_matched, s.align_frames_considered, s.bearings);
        println!("seconds {:?}", s.seconds);
        println!();
    }
}

/// Per frame rejected as `Uncertain`: the true pixel and speed in the image,
/// and the cues the labeller had, nearest the truth first.
fn print_uncertain_frames(log: &common::SimLog, out: &uavcast_label::LabelOutput) {
    let Some(d) = out.diagnostics.as_ref() else { return };
    let t0 = log.truth.frames.first().map_or(0, |f| f.timestamp_ns);
    let index: HashMap<i64, usize> = log.truth.frames.iter().enumerate().map(|(k, f)| (f.timestamp_ns, k)).collect();
    for (stamp, reason) in &d.rejects {
        let (Some(&k), true) = (index.get(stamp), reason == "Uncertain") else { continue };
        let fr = &log.truth.frames[k];
        let Some(px) = fr.pixel else { continue };
        let truth = nalgebra::Vector2::from(px);
        let next = log.truth.frames.get(k + 1).and_then(|f| f.pixel).map(nalgebra::Vector2::from);
        let v_true = next.map_or(f64::NAN, |n| (n - truth).norm() * 30.0);
        let mut cues: Vec<(f64, String)> = d.cues.get(k).map_or_else(Vec::new, |c| {
            c.iter()
                .map(|c| {
                    let e = (c.position_px - truth).norm();
                    (e, format!("{:?} {:.1}px v{:.0} s{:.1}", c.source, e, c.velocity_px_per_s.norm(), c.size_px))
                })
                .collect()
        });
        cues.sort_by(|a, b| a.0.total_cmp(&b.0));
        let shown: Vec<String> = cues.iter().take(4).map(|c| c.1.clone()).collect();
        println!(
            "  {:.2} s size {:.1}px v {:.0}px/s cues {}: {}",
            (stamp - t0) as f64 * 1e-9,
            fr.size_px.unwrap_or(f64::NAN),
            v_true,
            cues.len(),
            shown.join("; ")
        );
    }
}

/// Labels more than 3 px off the true projection: error, σ, evidence; for
/// those more than 2 m off, the clusters within 3 m and 50 ms of the label
/// (which sensor put the track there). `cluster_times_ns`: each cluster's
/// true camera-clock time.
fn print_bad_labels(
    log: &common::SimLog,
    out: &uavcast_label::LabelOutput,
    clusters: &[uavcast_label::cluster::Cluster],
    cluster_times_ns: &[Option<i64>],
    names: &[String],
) {
    let t0 = log.truth.frames.first().map_or(0, |f| f.timestamp_ns);
    let index: HashMap<i64, usize> = log.truth.frames.iter().enumerate().map(|(k, f)| (f.timestamp_ns, k)).collect();
    for r in &out.rows {
        let Some(fr) = index.get(&r.timestamp_ns).map(|&k| &log.truth.frames[k]) else { continue };
        let Some(px) = fr.pixel else { continue };
        let e = (nalgebra::Vector2::from(r.pixel) - nalgebra::Vector2::from(px)).norm();
        if e <= 3.0 {
            continue;
        }
        let d3 = nalgebra::Vector3::from(r.position_in_rig_m) - nalgebra::Vector3::from(fr.position_m);
        let e3 = d3.norm();
        // The track's member clusters of each sensor within ±0.25 s: how
        // many, their mean offset from the truth (rig frame) and how many lie
        // more than 1.5 m from it.
        let mut bias = String::new();
        let members = out.diagnostics.as_ref().map_or(&[][..], |d| &d.track_members[..]);
        for (s, name) in names.iter().enumerate() {
            let (mut sum, mut n, mut far) = (nalgebra::Vector3::zeros(), 0usize, 0usize);
            for m in members.iter().filter(|m| m.sensor_index == s) {
                let Some(t_cam_ns) = clusters
                    .iter()
                    .zip(cluster_times_ns)
                    .find(|(c, _)| c.sensor_index == s && c.scan_index == m.scan_index && c.centroid_in_rig == m.centroid_in_rig)
                    .and_then(|(_, t)| *t)
                else {
                    continue;
                };
                if (t_cam_ns - r.timestamp_ns).abs() > 250_000_000 {
                    continue;
                }
                let k = log.truth.frames.partition_point(|f| f.timestamp_ns < t_cam_ns).min(log.truth.frames.len() - 1);
                let d = m.centroid_in_rig - nalgebra::Vector3::from(log.truth.frames[k].position_m);
                sum += d;
                n += 1;
                far += usize::from(d.norm() > 1.5);
            }
            if n > 0 {
                let m = sum / n as f64;
                bias.push_str(&format!(" {name} {n} ({far} far): ({:.2}, {:.2}, {:.2})", m.x, m.y, m.z));
            }
        }
        println!(
            "  bad {:.2} s: {e:.1} px, {e3:.2} m ({:.2}, {:.2}, {:.2}; along the ray {:.2}, truth {:.1?}), σ {:.2} px {:.2} m, track {:.1} px/s, evidence {:?};{bias}",
            (r.timestamp_ns - t0) as f64 * 1e-9,
            d3.x,
            d3.y,
            d3.z,
            d3.dot(&nalgebra::Vector3::from(fr.position_m).normalize()),
            fr.position_m,
            r.pixel_sigma_px,
            r.position_sigma_m,
            nalgebra::Vector2::from(r.pixel_velocity_px_per_s).norm(),
            r.evidence.as_ref().map(|v| (v.source, (nalgebra::Vector2::from(v.offset_px).norm() * 10.0).round() / 10.0))
        );
        if e3 < 2.0 {
            continue;
        }
        let p = nalgebra::Vector3::from(r.position_in_rig_m);
        for (c, t) in clusters.iter().zip(cluster_times_ns) {
            let Some(t_cam_ns) = *t else { continue };
            if (t_cam_ns - r.timestamp_ns).abs() < 50_000_000 && (c.centroid_in_rig - p).norm() < 3.0 {
                println!(
                    "  near bad label {:.2} s: {} cluster of {} points, {:.2} m from the label, extent {:.2} m",
                    (r.timestamp_ns - t0) as f64 * 1e-9,
                    names[c.sensor_index],
                    c.points.len(),
                    (c.centroid_in_rig - p).norm(),
                    c.extent_m
                );
            }
        }
    }
}
