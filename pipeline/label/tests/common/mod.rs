//! Shared helpers of the integration tests: simulated logs (uavcast-sim,
//! in process) and the accuracy figures of a labelling run against the
//! simulator's truth. Only the tests read the truth; the labeller never does.

#![allow(dead_code)]

use nalgebra::{UnitQuaternion, Vector3};
use uavcast_geometry::{MeiCamera, Rig, camchain};
use uavcast_label::{LabelConfig, LabelOutput, label_log_bytes};
use uavcast_sim::{DroneType, RigLayout, SimConfig, SimTruth, simulate};

/// A simulated log with its rig, camera and truth.
pub struct SimLog {
    pub bytes: Vec<u8>,
    pub rig: Rig,
    pub camera: MeiCamera,
    pub truth: SimTruth,
    pub config: SimConfig,
}

pub fn sim(seed: u64, seconds: f64, drone: DroneType, night: bool, ros1: bool) -> SimLog {
    sim_on(RigLayout::Standard, seed, seconds, drone, night, ros1)
}

/// [`sim`] on the given rig.
pub fn sim_on(rig_layout: RigLayout, seed: u64, seconds: f64, drone: DroneType, night: bool, ros1: bool) -> SimLog {
    let config = SimConfig { rig_layout, ..SimConfig::cli(seed, seconds, drone, night, ros1) };
    let mut cursor = std::io::Cursor::new(Vec::new());
    let out = simulate(&config, &mut cursor).expect("simulate");
    let rig = Rig::from_yaml(&out.rig_yaml).expect("rig.yaml");
    let camera = camchain::parse(&out.camchain_yaml).expect("camchain").camera;
    SimLog { bytes: cursor.into_inner(), rig, camera, truth: out.truth, config }
}

/// [`sim`], cached in a directory (exploration runs only).
pub fn sim_cached(dir: &std::path::Path, seed: u64, seconds: f64, drone: DroneType, night: bool, ros1: bool) -> SimLog {
    let name = format!("{seed}_{seconds}_{}_{night}_{ros1}", drone.name());
    let base = dir.join(name);
    if let (Ok(bytes), Ok(rig), Ok(cam), Ok(truth)) = (
        std::fs::read(base.with_extension("mcap")),
        std::fs::read_to_string(base.with_extension("rig")),
        std::fs::read_to_string(base.with_extension("cam")),
        std::fs::read_to_string(base.with_extension("json")),
    ) {
        let parsed: Result<SimTruth, _> = serde_json::from_str(&truth);
        if let Err(e) = &parsed {
            eprintln!("cached truth does not parse: {e}");
        }
        if let Ok(truth) = parsed {
            return SimLog {
                bytes,
                rig: Rig::from_yaml(&rig).unwrap(),
                camera: camchain::parse(&cam).unwrap().camera,
                truth,
                config: SimConfig::cli(seed, seconds, drone, night, ros1),
            };
        }
    }
    let config = SimConfig::cli(seed, seconds, drone, night, ros1);
    let mut cursor = std::io::Cursor::new(Vec::new());
    let out = simulate(&config, &mut cursor).expect("simulate");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(base.with_extension("mcap"), cursor.get_ref()).unwrap();
    std::fs::write(base.with_extension("rig"), &out.rig_yaml).unwrap();
    std::fs::write(base.with_extension("cam"), &out.camchain_yaml).unwrap();
    std::fs::write(base.with_extension("json"), out.truth.to_json().unwrap()).unwrap();
    let rig = Rig::from_yaml(&out.rig_yaml).expect("rig.yaml");
    let camera = camchain::parse(&out.camchain_yaml).expect("camchain").camera;
    SimLog { bytes: cursor.into_inner(), rig, camera, truth: out.truth, config }
}

/// Drops the range sensors not named in `keep` from the rig (and their
/// scans from the truth, so that "observable" counts the kept ones only):
/// the log as a rig with fewer sensors would record it.
pub fn keep_range_sensors(log: &mut SimLog, keep: &[String]) {
    log.rig.lidars.retain(|s| keep.contains(&s.name));
    log.rig.radars.retain(|s| keep.contains(&s.name));
    log.truth.scans.retain(|s| keep.contains(&s.sensor));
}

pub fn label(log: &SimLog, config: &LabelConfig) -> LabelOutput {
    label_log_bytes(&log.bytes, &log.rig, &log.camera, config, &mut |_| {}).expect("label")
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Accuracy of a run against the truth.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    pub labels: usize,
    pub median_px: f64,
    pub p90_px: f64,
    /// Within 50 m of the camera.
    pub median_pos_m: f64,
    pub median_vel_mps: f64,
    pub p90_pos_m: f64,
    /// Fraction of those labels whose 3-D error is within twice the σ they
    /// claim (largest axis): 0.74 (isotropic) … 0.95 (one dominant axis)
    /// when the σ is honest.
    pub within_2sigma: f64,
    /// Labelled fraction of frames where the drone is visible within 50 m.
    pub coverage: f64,
    pub visible_frames_50m: usize,
    /// The same over the frames where also some range sensor returned from
    /// the drone within ±0.3 s (what a LiDAR/radar labeller can see).
    pub observable_coverage: f64,
    pub observable_frames: usize,
    /// Labels on frames where the drone is not in the image / not visible.
    pub labels_not_in_image: usize,
    pub labels_not_visible: usize,
    /// Angle between the estimated and the true rotation correction, degrees.
    pub rotation_error_deg: f64,
    /// That error split about the labels' mean viewing ray (a roll about
    /// the line of sight, which a track seen in a narrow cone hardly shows)
    /// and across it, degrees; NaN without labels in the image.
    pub rotation_error_about_view_deg: f64,
    pub rotation_error_across_view_deg: f64,
    /// |estimated − true| camera offset against the reference sensor, ms.
    pub camera_offset_error_ms: f64,
    /// The σ the labeller claims for that offset, ms.
    pub camera_offset_sigma_ms: f64,
    /// Largest |estimated − true| range-sensor offset to the camera, ms.
    pub sensor_offset_error_ms: f64,
}

pub fn figures(log: &SimLog, out: &LabelOutput) -> Figures {
    let truth = &log.truth;
    let by_stamp: std::collections::HashMap<i64, &uavcast_sim::FrameTruth> =
        truth.frames.iter().map(|f| (f.timestamp_ns, f)).collect();
    let mut px = Vec::new();
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    let mut within = 0usize;
    let mut f = Figures { labels: out.rows.len(), ..Figures::default() };
    let mut labelled = std::collections::HashSet::new();
    for r in &out.rows {
        let Some(t) = by_stamp.get(&r.timestamp_ns) else { continue };
        labelled.insert(r.timestamp_ns);
        if !t.in_image {
            f.labels_not_in_image += 1;
        }
        if !t.visible {
            f.labels_not_visible += 1;
        }
        if let (Some(p), true) = (t.pixel, t.in_image) {
            px.push(((r.pixel[0] - p[0]).powi(2) + (r.pixel[1] - p[1]).powi(2)).sqrt());
        }
        if t.range_m <= 50.0 {
            let e = |a: [f64; 3], b: [f64; 3]| Vector3::from(a).metric_distance(&Vector3::from(b));
            let error_m = e(r.position_in_rig_m, t.position_m);
            pos.push(error_m);
            within += usize::from(error_m <= 2.0 * r.position_sigma_m);
            vel.push(e(r.velocity_in_rig_mps, t.velocity_mps));
        }
    }
    let visible: Vec<_> = truth.frames.iter().filter(|t| t.visible && t.range_m <= 50.0).collect();
    f.visible_frames_50m = visible.len();
    f.coverage = visible.iter().filter(|t| labelled.contains(&t.timestamp_ns)).count() as f64 / visible.len().max(1) as f64;
    // Scans with drone returns, by the camera-clock middle of the scan.
    let mut returns: Vec<i64> =
        truth.scans.iter().filter(|s| s.drone_returns > 0).map(|s| s.reference_start_ns + 50_000_000).collect();
    returns.sort_unstable();
    let observed = |t: i64| {
        let i = returns.partition_point(|&r| r < t - 300_000_000);
        returns.get(i).is_some_and(|&r| r <= t + 300_000_000)
    };
    let observable: Vec<_> = visible.iter().filter(|t| observed(t.timestamp_ns)).collect();
    f.observable_frames = observable.len();
    f.observable_coverage =
        observable.iter().filter(|t| labelled.contains(&t.timestamp_ns)).count() as f64 / observable.len().max(1) as f64;
    f.within_2sigma = within as f64 / pos.len().max(1) as f64;
    f.median_px = quantile(&mut px.clone(), 0.5);
    f.p90_px = quantile(&mut px, 0.9);
    f.median_pos_m = quantile(&mut pos.clone(), 0.5);
    f.p90_pos_m = quantile(&mut pos, 0.9);
    f.median_vel_mps = quantile(&mut vel, 0.5);
    let s = &out.summary;
    let none = uavcast_label::RotationCorrection { axis_angle_rad: [0.0; 3], angle_deg: 0.0, sigma_deg: f64::NAN };
    let estimate = s.rotation_correction.as_ref().unwrap_or(&none);
    f.rotation_error_deg = rotation_error_deg(log, estimate);
    let view = out
        .rows
        .iter()
        .filter_map(|r| log.camera.lift(&nalgebra::Vector2::from(r.pixel)))
        .fold(Vector3::zeros(), |a, ray| a + ray.into_inner());
    let (about, across) = if view.norm() > 0.0 {
        let error = rotation_error_vector(log, estimate);
        let along = error.dot(&view.normalize());
        (along.abs().to_degrees(), (error - view.normalize() * along).norm().to_degrees())
    } else {
        (f64::NAN, f64::NAN)
    };
    f.rotation_error_about_view_deg = about;
    f.rotation_error_across_view_deg = across;
    // Clocks: sensor_ns = camera_ns + offset ⇒ t_camera = t_sensor − offset.
    let mut worst: f64 = 0.0;
    let mut cam_err = f64::NAN;
    for est in &s.sensor_clocks {
        let Some(st) = truth.sensors.iter().find(|t| t.topic == est.topic) else { continue };
        if !est.estimated {
            continue;
        }
        let err_ms = (est.offset_to_camera_ns as f64 + st.clock.offset_ns as f64).abs() * 1e-6;
        worst = worst.max(err_ms);
        if est.reference {
            cam_err = err_ms;
        }
    }
    f.sensor_offset_error_ms = worst;
    f.camera_offset_error_ms = cam_err;
    f.camera_offset_sigma_ms = s.camera_offset_sigma_ns * 1e-6;
    f
}

/// Angle of `estimate · truth⁻¹`, degrees: camera_from_rig(true) =
/// E · camera_from_rig(reported), E = exp(axis · angle).
pub fn rotation_error_deg(log: &SimLog, estimate: &uavcast_label::RotationCorrection) -> f64 {
    rotation_error_vector(log, estimate).norm().to_degrees()
}

/// `estimate · truth⁻¹` as a rotation vector in the camera frame, rad.
pub fn rotation_error_vector(log: &SimLog, estimate: &uavcast_label::RotationCorrection) -> Vector3<f64> {
    let axis = Vector3::from(log.truth.camera.extrinsic_error_axis_in_camera);
    let e_true = UnitQuaternion::from_scaled_axis(axis * log.truth.camera.extrinsic_error_deg.to_radians());
    let e_est = UnitQuaternion::from_scaled_axis(Vector3::from(estimate.axis_angle_rad));
    (e_est * e_true.inverse()).scaled_axis()
}

impl Figures {
    /// One line for the report.
    pub fn line(&self) -> String {
        format!(
            "labels {:4} | px median {:5.2} p90 {:6.2} | 3-D median {:.3} m p90 {:.3} m (within 2σ {:.2}) vel {:.3} m/s | coverage {:.2} ({} vis) observable {:.2} ({}) | not-in-image {} not-visible {} | rot err {:.3}° (about the view {:.3}°, across {:.3}°) | cam clock err {:.1} ms (σ {:.1}) sensor {:.1} ms",
            self.labels,
            self.median_px,
            self.p90_px,
            self.median_pos_m,
            self.p90_pos_m,
            self.within_2sigma,
            self.median_vel_mps,
            self.coverage,
            self.visible_frames_50m,
            self.observable_coverage,
            self.observable_frames,
            self.labels_not_in_image,
            self.labels_not_visible,
            self.rotation_error_deg,
            self.rotation_error_about_view_deg,
            self.rotation_error_across_view_deg,
            self.camera_offset_error_ms,
            self.camera_offset_sigma_ms,
            self.sensor_offset_error_ms
        )
    }
}

/// A `SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]` case of the
/// examples: seed, drone, night, ROS 1, the simulated rig; the error says
/// which field is wrong.
pub fn parse_case(s: &str) -> Result<(u64, DroneType, bool, bool, RigLayout), String> {
    let parts: Vec<&str> = s.split(':').collect();
    let (seed, drone, light, ros, layout) = match parts.as_slice() {
        [a, b, c, d] => (*a, *b, *c, *d, None),
        [a, b, c, d, e] => (*a, *b, *c, *d, Some(*e)),
        _ => return Err(format!("case {s:?}: expected SEED:DRONE:day|night:ros1|ros2[:standard|compact|fine]")),
    };
    let rig_layout = match layout {
        None => RigLayout::Standard,
        Some(l) => l.parse().map_err(|e| format!("case {s:?}: {e}"))?,
    };
    let seed = seed.parse().map_err(|e| format!("case {s:?}: seed: {e}"))?;
    let drone = DroneType::ALL
        .iter()
        .copied()
        .find(|d| d.name() == drone)
        .ok_or_else(|| format!("case {s:?}: drone must be one of {:?}", DroneType::ALL.map(|d| d.name())))?;
    let night = match light {
        "day" => false,
        "night" => true,
        other => return Err(format!("case {s:?}: expected day or night, got {other:?}")),
    };
    let ros1 = match ros {
        "ros1" => true,
        "ros2" => false,
        other => return Err(format!("case {s:?}: expected ros1 or ros2, got {other:?}")),
    };
    Ok((seed, drone, night, ros1, rig_layout))
}

/// The command line of the examples that take `[--seconds S] CASE...`
/// (seconds default 14); exits with status 2 and a message on a bad one.
pub fn seconds_and_cases() -> (f64, Vec<(u64, DroneType, bool, bool, RigLayout)>) {
    let mut seconds = 14.0;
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
        cases.push(parse_case(&a).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        }));
    }
    (seconds, cases)
}

/// The upper median (NaN when empty); sorts `v`.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
