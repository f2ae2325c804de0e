//! The run: build the world and the rig from the seed, schedule every
//! sensor's frames on its own clock, simulate them in order of completion,
//! and write the log, rig.yaml, camchain.yaml and the truth.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use nalgebra::{Isometry3, Point3, Vector3};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use uavcast_geometry::camchain;

use crate::camera_render::{Background, CameraRays};
use crate::clocks::{LOG_START_NS, Recorder, SensorClock, reference_ns};
use crate::drone::DroneModel;
use crate::drone_render::{drone_outline_px, render_drone};
use crate::image_pipeline::{Develop, Exposure};
use crate::lidar::{LIDAR_PERIOD_NS, Lidar};
use crate::mounts::{AVIA_TOPIC, CAMERA_TOPIC, LEICA_TOPIC, MID360_TOPIC, Mounts, RADAR_TOPIC};
use crate::radar::{RADAR_PERIOD_NS, Radar};
use crate::raycast::Ray;
use crate::rng::{Stream, mix64, stream_rng};
use crate::scan_pattern::ScanPattern;
use crate::scene::Scene;
use crate::sky::Sky;
use crate::trajectory::Flight;
use crate::truth::{CameraTruth, FrameTruth, ScanTruth, SensorTruth, SimTruth};
use crate::world::{Lighting, World};
use crate::writer::SimLog;
use crate::{LidarMessageFormat, SimConfig, SimError};

const CAMERA_FPS: f64 = 30.0;
const LEICA_HZ: f64 = 20.0;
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

#[derive(Clone, Copy, Debug)]
enum Event {
    Camera { index: usize, t_mid_s: f64 },
    Lidar { sensor: usize, stamp_ns: i64 },
    Radar { stamp_ns: i64 },
    Leica { t_s: f64 },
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
    let seed = config.seed;
    let duration = config.duration_s;
    let mounts = Mounts::new(&mut stream_rng(seed, Stream::Extrinsics))?;
    let scene = Scene::generate(&mut stream_rng(seed, Stream::Scene), mix64(seed ^ 0x5CE1E));
    let drone = DroneModel::new(config.drone);
    let flight = Flight::plan(
        &drone,
        &scene,
        duration,
        &mut stream_rng(seed, Stream::Flight),
    )?;
    let lighting = Lighting::random(&mut stream_rng(seed, Stream::Sun), config.night);
    let world = World {
        scene,
        flight,
        drone,
        lighting,
    };
    let sky = Sky::new(lighting, mix64(seed ^ 0xC10D));

    let mut clock_rng = stream_rng(seed, Stream::Clocks);
    let clocks = [
        SensorClock::random(&mut clock_rng),
        SensorClock::random(&mut clock_rng),
        SensorClock::random(&mut clock_rng),
    ];
    let mut lidars = [
        Lidar::new(
            "avia",
            ScanPattern::Avia,
            mounts.rig_from_avia,
            clocks[0],
            stream_rng(seed, Stream::Avia),
        ),
        Lidar::new(
            "mid360",
            ScanPattern::Mid360,
            mounts.rig_from_mid360,
            clocks[1],
            stream_rng(seed, Stream::Mid360),
        ),
    ];
    let lidar_topics = [AVIA_TOPIC, MID360_TOPIC];
    let lidar_formats = [config.avia_format, config.mid360_format];
    let mut radar = Radar::new(
        mounts.rig_from_radar,
        clocks[2],
        stream_rng(seed, Stream::Radar),
    );

    let rays = CameraRays::new(mounts.camera, mounts.rig_from_camera);
    let bg = Background::render(&world, &sky, &rays);
    let exposure = Exposure::for_lighting(config.night);
    let mut develop = Develop::new(exposure, &bg, rays.width, rays.height, config.jpeg_quality);
    let camera_key = mix64(seed ^ mix64(Stream::Camera as u64));

    // Schedule, ordered by when each frame's data is complete.
    let mut events: Vec<(f64, Event)> = Vec::new();
    let frames = (duration * CAMERA_FPS).floor() as usize;
    for index in 0..frames {
        let t_mid_s = (index as f64 + 0.5) / CAMERA_FPS;
        events.push((
            t_mid_s + exposure.exposure_s / 2.0 + 0.008,
            Event::Camera { index, t_mid_s },
        ));
    }
    for (sensor, lidar) in lidars.iter().enumerate() {
        for stamp_ns in lidar
            .clock
            .frame_stamps(LIDAR_PERIOD_NS, lidar.phase_ns, 0.0, duration)
        {
            events.push((
                lidar.clock.reference_s(stamp_ns + LIDAR_PERIOD_NS),
                Event::Lidar { sensor, stamp_ns },
            ));
        }
    }
    for stamp_ns in radar
        .clock
        .frame_stamps(RADAR_PERIOD_NS, radar.phase_ns, 0.0, duration)
    {
        events.push((
            radar.clock.reference_s(stamp_ns) + 0.015,
            Event::Radar { stamp_ns },
        ));
    }
    let leica_count = ((duration * LEICA_HZ) - 0.37).ceil().max(0.0) as usize;
    for j in 0..leica_count {
        let t_s = (j as f64 + 0.37) / LEICA_HZ;
        events.push((t_s, Event::Leica { t_s }));
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));

    let mut out = SimLog::new(log, config.encoding)?;
    let recorder = Recorder::new();
    let mut rec_rng = stream_rng(seed, Stream::Recorder);
    let mut leica_rng = stream_rng(seed, Stream::Leica);
    let mut frame_truth = Vec::with_capacity(frames);
    let mut scan_truth = Vec::new();
    let mut stats = SimStats::default();
    for (ready_s, event) in events {
        out.flush_until(reference_ns(ready_s) as u64)?;
        match event {
            Event::Camera { index, t_mid_s } => {
                let key = mix64(camera_key ^ index as u64);
                let render =
                    render_drone(&world, &sky, &rays, &bg, t_mid_s, exposure.exposure_s, key);
                develop.develop(&bg, render.patch.as_ref(), key);
                let jpeg = develop.encode_jpeg(index)?;
                let stamp = reference_ns(t_mid_s);
                let msg = out.image(CAMERA_TOPIC, stamp, jpeg);
                out.push(
                    CAMERA_TOPIC,
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.012),
                    msg,
                );
                frame_truth.push(frame_record(&world, &rays, t_mid_s, &render));
                stats.camera_frames += 1;
                progress(t_mid_s / duration);
            }
            Event::Lidar { sensor, stamp_ns } => {
                let scan = lidars[sensor].scan(&world, stamp_ns);
                let msg = out.lidar(
                    lidar_topics[sensor],
                    lidars[sensor].name,
                    &scan,
                    lidar_formats[sensor],
                    sensor as u8,
                );
                out.push(
                    lidar_topics[sensor],
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.002),
                    msg,
                );
                let mid = world
                    .drone_state(0.5 * (scan.start_s + scan.end_s))
                    .position_m;
                scan_truth.push(ScanTruth {
                    sensor: lidars[sensor].name.to_owned(),
                    stamp_ns,
                    reference_start_ns: reference_ns(scan.start_s),
                    shots: scan.shots as usize,
                    points: scan.points.len(),
                    drone_returns: scan.drone_returns as usize,
                    drone_point_indices: (0..scan.points.len() as u32)
                        .filter(|&i| scan.points[i as usize].from_drone)
                        .collect(),
                    drone_range_m: (mid - lidars[sensor].rig_from_sensor.translation.vector).norm(),
                });
                stats.lidar_points += scan.points.len() as u64;
            }
            Event::Radar { stamp_ns } => {
                let frame = radar.frame(&world, stamp_ns);
                stats.radar_points += frame.points.len() as u64;
                let drone_point_indices: Vec<u32> = (0..frame.points.len() as u32)
                    .filter(|&i| frame.points[i as usize].from_drone)
                    .collect();
                scan_truth.push(ScanTruth {
                    sensor: "radar".into(),
                    stamp_ns,
                    reference_start_ns: reference_ns(frame.time_s),
                    shots: 0,
                    points: frame.points.len(),
                    drone_returns: drone_point_indices.len(),
                    drone_point_indices,
                    drone_range_m: (world.drone_state(frame.time_s).position_m
                        - radar.rig_from_sensor.translation.vector)
                        .norm(),
                });
                let msg = out.radar(RADAR_TOPIC, &frame);
                out.push(
                    RADAR_TOPIC,
                    recorder.log_time_ns(&mut rec_rng, ready_s, 0.004),
                    msg,
                );
            }
            Event::Leica { t_s } => {
                if let Some(p) = leica_measurement(&world, t_s, &mut leica_rng) {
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

    let sensor = |name: &str,
                  topic: &str,
                  clock: SensorClock,
                  rate_hz: f64,
                  format: Option<LidarMessageFormat>| SensorTruth {
        name: name.into(),
        topic: topic.into(),
        clock,
        rate_hz,
        message: match format {
            Some(LidarMessageFormat::LivoxCustom) => "LivoxCustomMsg".into(),
            Some(LidarMessageFormat::PointCloud2) | None => "PointCloud2".into(),
        },
    };
    let c = &mounts.camera;
    let truth = SimTruth {
        seed,
        drone: config.drone,
        drone_dimensions: world.drone.dims.clone(),
        night: config.night,
        duration_s: duration,
        log_start_ns: LOG_START_NS,
        camera: CameraTruth {
            topic: CAMERA_TOPIC.into(),
            rig_from_camera: rows(&mounts.rig_from_camera),
            rig_from_camera_reported: rows(&mounts.rig_from_camera_reported),
            extrinsic_error_deg: mounts.extrinsic_error_deg,
            extrinsic_error_axis_in_camera: mounts.extrinsic_error_axis.into(),
            intrinsics: [c.xi, c.fu, c.fv, c.pu, c.pv],
            distortion: [c.k1, c.k2, c.p1, c.p2],
            frame_rate_hz: CAMERA_FPS,
            exposure_s: exposure.exposure_s,
        },
        sensors: vec![
            sensor(
                "avia",
                AVIA_TOPIC,
                clocks[0],
                10.0,
                Some(config.avia_format),
            ),
            sensor(
                "mid360",
                MID360_TOPIC,
                clocks[1],
                10.0,
                Some(config.mid360_format),
            ),
            sensor(
                "radar",
                RADAR_TOPIC,
                clocks[2],
                1e9 / RADAR_PERIOD_NS as f64,
                None,
            ),
        ],
        ground_truth_topic: LEICA_TOPIC.into(),
        ground_truth_station_m: LEICA_STATION_M,
        sun_direction: world.lighting.sun_dir.into(),
        frames: frame_truth,
        scans: scan_truth,
    };
    Ok(SimOutputs {
        rig_yaml: mounts.rig().to_yaml(),
        camchain_yaml: camchain::to_yaml(&mounts.camera, CAMERA_TOPIC),
        truth,
        stats,
    })
}

/// The truth record of one camera frame.
pub(crate) fn frame_record(
    world: &World,
    rays: &CameraRays,
    t_s: f64,
    render: &crate::drone_render::DroneRender,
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
