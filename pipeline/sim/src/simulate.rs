//! The run: simulate every scheduled sensor frame (see [`crate::setup`]) in
//! order of completion, queue its message for the recorder's arrival time,
//! and return rig.yaml, camchain.yaml, the truth and counts.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use nalgebra::{Isometry3, Point3, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use uavcast_geometry::camchain;

use crate::camera_render::CameraRays;
use crate::clocks::{LOG_START_NS, Recorder, SensorClock, reference_ns};
use crate::drone_render::{DroneRender, drone_outline_px, render_drone};
use crate::image_pipeline::Develop;
use crate::mounts::{AVIA_TOPIC, CAMERA_TOPIC, LEICA_TOPIC, MID360_TOPIC, RADAR_TOPIC};
use crate::radar::RADAR_PERIOD_NS;
use crate::raycast::Ray;
use crate::rng::{Stream, mix64, stream_rng};
use crate::setup::{CAMERA_FPS, Event, Setup};
use crate::truth::{CameraTruth, FrameTruth, ScanTruth, SensorTruth, SimTruth};
use crate::world::World;
use crate::writer::SimLog;
use crate::{LidarMessageFormat, SimConfig, SimError};

const LIDAR_TOPICS: [&str; 2] = [AVIA_TOPIC, MID360_TOPIC];
/// Total station position, rig frame (beside the rig, on its tripod).
const LEICA_STATION_M: [f64; 3] = [-2.0, 1.5, -0.1];

/// Counts of what was written.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimStats {
    pub messages_per_topic: BTreeMap<String, u64>,
    pub camera_frames: usize,
    pub lidar_points: u64,
    pub radar_points: u64,
    /// Size of the log, bytes (the sink's position after the footer).
    pub log_bytes: u64,
}

/// What a run returns besides the log itself.
#[derive(Clone, Debug)]
pub struct SimOutputs {
    /// rig.yaml text (camera extrinsic deliberately off by 1–2°).
    pub rig_yaml: String,
    /// camchain.yaml text (true intrinsics).
    pub camchain_yaml: String,
    pub truth: SimTruth,
    pub stats: SimStats,
}

fn rows(iso: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m = iso.to_homogeneous();
    [0, 1, 2, 3].map(|r| [0, 1, 2, 3].map(|c| m[(r, c)]))
}

/// Simulates a log into `log` (pass `&mut cursor` to keep the bytes).
pub fn simulate<W: Write + Seek>(config: &SimConfig, log: W) -> Result<SimOutputs, SimError> {
    simulate_with_progress(config, log, |_| {})
}

/// [`simulate`], calling `progress` with the fraction of the log done.
pub fn simulate_with_progress<W: Write + Seek, F: FnMut(f64)>(
    config: &SimConfig,
    log: W,
    mut progress: F,
) -> Result<SimOutputs, SimError> {
    config.validate()?;
    let mut setup = Setup::new(config)?;
    let mut develop = Develop::new(
        setup.exposure,
        &setup.background,
        setup.rays.width,
        setup.rays.height,
        config.jpeg_quality,
    );
    let formats = [config.avia_format, config.mid360_format];
    let mut out = SimLog::new(log, config.encoding)?;
    let recorder = Recorder::new();
    let mut rec_rng = stream_rng(config.seed, Stream::Recorder);
    let mut leica_rng = stream_rng(config.seed, Stream::Leica);
    let (mut frames, mut scans) = (Vec::new(), Vec::new());
    let mut stats = SimStats::default();
    for (ready_s, event) in setup.schedule(config.duration_s) {
        // Anything still to come arrives after `ready_s`.
        out.flush_until(reference_ns(ready_s) as u64)?;
        let s = &mut setup;
        match event {
            Event::Camera { index, t_mid_s } => {
                let key = mix64(s.camera_key ^ index as u64);
                let exposure_s = s.exposure.exposure_s;
                let render = render_drone(
                    &s.world,
                    &s.sky,
                    &s.rays,
                    &s.background,
                    t_mid_s,
                    exposure_s,
                    key,
                );
                develop.develop(&s.background, render.patch.as_ref(), key);
                let msg = out.image(
                    CAMERA_TOPIC,
                    reference_ns(t_mid_s),
                    develop.encode_jpeg(index)?,
                );
                out.push(
                    CAMERA_TOPIC,
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.012),
                    msg,
                );
                frames.push(frame_record(&s.world, &s.rays, t_mid_s, &render));
                stats.camera_frames += 1;
                progress(t_mid_s / config.duration_s);
            }
            Event::Lidar { sensor, stamp_ns } => {
                let lidar = &mut s.lidars[sensor];
                let scan = lidar.scan(&s.world, stamp_ns);
                let topic = LIDAR_TOPICS[sensor];
                let msg = out.lidar(topic, lidar.name, &scan, formats[sensor], sensor as u8);
                out.push(
                    topic,
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.002),
                    msg,
                );
                let mid = s
                    .world
                    .drone_state(0.5 * (scan.start_s + scan.end_s))
                    .position_m;
                let labels: Vec<bool> = scan.points.iter().map(|p| p.from_drone).collect();
                scans.push(scan_record(
                    lidar.name,
                    stamp_ns,
                    scan.start_s,
                    scan.shots as usize,
                    &labels,
                    &mid,
                    &lidar.rig_from_sensor,
                ));
                stats.lidar_points += scan.points.len() as u64;
            }
            Event::Radar { stamp_ns } => {
                let frame = s.radar.frame(&s.world, stamp_ns);
                stats.radar_points += frame.points.len() as u64;
                let at = s.world.drone_state(frame.time_s).position_m;
                let labels: Vec<bool> = frame.points.iter().map(|p| p.from_drone).collect();
                scans.push(scan_record(
                    "radar",
                    stamp_ns,
                    frame.time_s,
                    0,
                    &labels,
                    &at,
                    &s.radar.rig_from_sensor,
                ));
                let msg = out.radar(RADAR_TOPIC, &frame);
                out.push(
                    RADAR_TOPIC,
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.004),
                    msg,
                );
            }
            Event::Leica { t_s } => {
                if let Some(p) = leica_measurement(&s.world, t_s, &mut leica_rng) {
                    let msg = out.ground_truth(LEICA_TOPIC, reference_ns(t_s), p);
                    out.push(
                        LEICA_TOPIC,
                        recorder.log_time_ns(&mut rec_rng, ready_s, 0.006),
                        msg,
                    );
                }
            }
        }
    }
    let (mut sink, counts) = out.finish()?;
    stats.messages_per_topic = counts;
    stats.log_bytes = sink
        .stream_position()
        .map_err(|e| SimError::Log(format!("reading the log size: {e}")))?;
    Ok(SimOutputs {
        rig_yaml: setup.mounts.rig().to_yaml(),
        camchain_yaml: camchain::to_yaml(setup.camera(), CAMERA_TOPIC),
        truth: truth(config, &setup, frames, scans),
        stats,
    })
}

/// The truth file's header and the per-frame records.
fn truth(
    config: &SimConfig,
    setup: &Setup,
    frames: Vec<FrameTruth>,
    scans: Vec<ScanTruth>,
) -> SimTruth {
    let sensor =
        |name: &str, topic: &str, clock: SensorClock, rate_hz: f64, format: LidarMessageFormat| {
            SensorTruth {
                name: name.into(),
                topic: topic.into(),
                clock,
                rate_hz,
                message: match format {
                    LidarMessageFormat::LivoxCustom => "LivoxCustomMsg".into(),
                    LidarMessageFormat::PointCloud2 => "PointCloud2".into(),
                },
            }
        };
    let (m, c) = (&setup.mounts, setup.camera());
    let [avia, mid] = &setup.lidars;
    SimTruth {
        seed: config.seed,
        drone: config.drone,
        drone_dimensions: setup.world.drone.dims.clone(),
        night: config.night,
        duration_s: config.duration_s,
        log_start_ns: LOG_START_NS,
        camera: CameraTruth {
            topic: CAMERA_TOPIC.into(),
            rig_from_camera: rows(&m.rig_from_camera),
            rig_from_camera_reported: rows(&m.rig_from_camera_reported),
            extrinsic_error_deg: m.extrinsic_error_deg,
            extrinsic_error_axis_in_camera: m.extrinsic_error_axis.into(),
            intrinsics: [c.xi, c.fu, c.fv, c.pu, c.pv],
            distortion: [c.k1, c.k2, c.p1, c.p2],
            frame_rate_hz: CAMERA_FPS,
            exposure_s: setup.exposure.exposure_s,
        },
        sensors: vec![
            sensor("avia", AVIA_TOPIC, avia.clock, 10.0, config.avia_format),
            sensor(
                "mid360",
                MID360_TOPIC,
                mid.clock,
                10.0,
                config.mid360_format,
            ),
            sensor(
                "radar",
                RADAR_TOPIC,
                setup.radar.clock,
                1e9 / RADAR_PERIOD_NS as f64,
                LidarMessageFormat::PointCloud2,
            ),
        ],
        ground_truth_topic: LEICA_TOPIC.into(),
        ground_truth_station_m: LEICA_STATION_M,
        sun_direction: setup.world.lighting.sun_dir.into(),
        frames,
        scans,
    }
}

/// The truth record of one LiDAR scan or radar frame.
fn scan_record(
    sensor: &str,
    stamp_ns: i64,
    start_s: f64,
    shots: usize,
    from_drone: &[bool],
    drone_at_m: &Vector3<f64>,
    rig_from_sensor: &Isometry3<f64>,
) -> ScanTruth {
    let drone_point_indices: Vec<u32> = (0..from_drone.len() as u32)
        .filter(|&i| from_drone[i as usize])
        .collect();
    ScanTruth {
        sensor: sensor.to_owned(),
        stamp_ns,
        reference_start_ns: reference_ns(start_s),
        shots,
        points: from_drone.len(),
        drone_returns: drone_point_indices.len(),
        drone_point_indices,
        drone_range_m: (drone_at_m - rig_from_sensor.translation.vector).norm(),
    }
}

/// The truth record of one camera frame.
pub(crate) fn frame_record(
    world: &World,
    rays: &CameraRays,
    t_s: f64,
    render: &DroneRender,
) -> FrameTruth {
    let st = world.drone_state(t_s);
    let outline = drone_outline_px(world, rays, &st);
    let pixel = rays.project(&st.position_m);
    let in_image = pixel.is_some_and(|p| rays.camera.in_image(&p));
    let visible = in_image && render.unoccluded_fraction.is_some_and(|f| f >= 0.5);
    FrameTruth {
        timestamp_ns: reference_ns(t_s),
        position_m: st.position_m.into(),
        velocity_mps: st.velocity_mps.into(),
        acceleration_mps2: st.acceleration_mps2.into(),
        range_m: (st.position_m - rays.origin()).norm(),
        pixel: pixel.map(|p| [p.x, p.y]),
        in_image,
        bbox_px: outline.map(|(_, b)| b),
        size_px: outline.map(|(_, b)| (b[2] - b[0]).max(b[3] - b[1])),
        coverage_px: render.coverage_px,
        unoccluded_fraction: render.unoccluded_fraction,
        visible,
    }
}

/// A total-station fix: the drone's body centre with ~2 mm noise, or
/// nothing when the line of sight from the station is blocked.
fn leica_measurement(world: &World, t_s: f64, rng: &mut ChaCha8Rng) -> Option<[f64; 3]> {
    let p = world.drone_state(t_s).position_m;
    let station = Vector3::from(LEICA_STATION_M);
    let range = (p - station).norm();
    let los = world
        .scene
        .trace(&Ray::new(station, (p - station) / range), range);
    if los.opaque.is_some() || los.transmittance_to(&world.scene, range) < 0.3 {
        return None;
    }
    let sigma = 1.5e-3 + 2e-6 * range;
    let n = Normal::new(0.0, sigma).ok()?;
    let q = Point3::from(p) + Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng));
    Some(q.coords.into())
}
