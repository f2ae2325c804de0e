//! End-to-end checks of `simulate` through its public API: determinism, the
//! log read back with `uavcast-log`, sensor clocks visible in the stamps,
//! and the camera frames agreeing with the truth.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::sync::OnceLock;

use uavcast_geometry::{Rig, camchain};
use uavcast_log::{LogReader, MessageKind, RosMessage};
use uavcast_sim::{DroneType, LOG_START_NS, LidarMessageFormat, SimConfig, SimOutputs, simulate};

struct Run {
    bytes: Vec<u8>,
    out: SimOutputs,
}

fn run(config: &SimConfig) -> Run {
    let mut log = Cursor::new(Vec::new());
    let out = simulate(config, &mut log).unwrap();
    Run {
        bytes: log.into_inner(),
        out,
    }
}

/// A 1.2 s daytime ROS 2 log with the Mavic 2 hovering 12.8 m away (seed 5).
fn ros2() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| run(&SimConfig::cli(5, 1.2, DroneType::Mavic2, false, false)))
}

/// Every message of a log, decoded, with its topic and log time.
fn decode_all(bytes: &[u8]) -> Vec<(String, u64, RosMessage)> {
    LogReader::new(bytes)
        .map(|m| {
            let m = m.unwrap();
            let decoded = m.decode().unwrap();
            (m.topic.to_string(), m.log_time_ns, decoded)
        })
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let config = SimConfig {
        seed: 42,
        duration_s: 0.4,
        ..SimConfig::default()
    };
    let (a, b) = (run(&config), run(&config));
    assert!(a.bytes.len() > 100_000);
    assert!(a.bytes == b.bytes, "two runs of seed 42 differ");
    assert_eq!(a.out.truth, b.out.truth);
    assert_eq!(a.out.rig_yaml, b.out.rig_yaml);
    let c = run(&SimConfig { seed: 43, ..config });
    assert!(a.bytes != c.bytes && a.out.rig_yaml != c.out.rig_yaml);
}

#[test]
fn the_log_decodes_and_agrees_with_the_truth() {
    let r = ros2();
    let messages = decode_all(&r.bytes);
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    for (topic, _, _) in &messages {
        *counts.entry(topic.clone()).or_default() += 1;
    }
    assert_eq!(counts, r.out.stats.messages_per_topic);
    // 30 fps, 10 Hz, 15 Hz, 20 Hz (minus any blocked total-station fixes).
    assert_eq!(counts["/cam0/image/compressed"], 36);
    assert!(
        (11..=13).contains(&counts["/livox/avia"]) && (11..=13).contains(&counts["/livox/mid360"])
    );
    assert!((17..=19).contains(&counts["/radar/points"]));
    assert!(counts["/leica/position"] >= 20 && counts["/leica/position"] <= 24);
    // log_time never decreases (a recorder writes in arrival order).
    assert!(messages.windows(2).all(|w| w[0].1 <= w[1].1));

    let mut frame = 0;
    for (topic, _, msg) in &messages {
        match (topic.as_str(), msg) {
            ("/cam0/image/compressed", RosMessage::CompressedImage(img)) => {
                let truth = &r.out.truth.frames[frame];
                assert_eq!(img.header.stamp_ns, truth.timestamp_ns);
                let decoded = img.to_dynamic_image().unwrap();
                assert_eq!((decoded.width(), decoded.height()), (1280, 720));
                frame += 1;
            }
            ("/livox/avia" | "/livox/mid360", RosMessage::PointCloud2(cloud)) => {
                assert!(cloud.has_time && cloud.has_intensity && cloud.points.len() > 300);
                assert!(
                    cloud
                        .points
                        .iter()
                        .all(|p| (0..100_000_000).contains(&p.time_offset_ns))
                );
                assert!(
                    cloud
                        .points
                        .iter()
                        .all(|p| (0.0..=150.0).contains(&p.intensity))
                );
            }
            ("/radar/points", RosMessage::PointCloud2(cloud)) => assert!(cloud.points.len() < 60),
            ("/leica/position", RosMessage::PointStamped(fix)) => {
                // Against the truth frame nearest in time, moved by its
                // velocity: a few mm of total-station noise.
                let t = fix.header.stamp_ns;
                let nearest = r
                    .out
                    .truth
                    .frames
                    .iter()
                    .min_by_key(|f| (f.timestamp_ns - t).abs())
                    .unwrap();
                let dt = (t - nearest.timestamp_ns) as f64 * 1e-9;
                let expected: Vec<f64> = (0..3)
                    .map(|k| {
                        nearest.position_m[k]
                            + nearest.velocity_mps[k] * dt
                            + 0.5 * nearest.acceleration_mps2[k] * dt * dt
                    })
                    .collect();
                let err = ((fix.point.x - expected[0]).powi(2)
                    + (fix.point.y - expected[1]).powi(2)
                    + (fix.point.z - expected[2]).powi(2))
                .sqrt();
                assert!(err < 0.02, "total station fix off by {err} m");
                assert_eq!(fix.header.frame_id, "rig");
            }
            (t, m) => panic!("unexpected {:?} on {t}", m.kind()),
        }
    }
    assert_eq!(frame, 36);
    // rig.yaml and camchain.yaml parse with the geometry crate.
    let rig = Rig::from_yaml(&r.out.rig_yaml).unwrap();
    assert_eq!(rig.lidars.len(), 2);
    assert_eq!(rig.ground_truth_topic.as_deref(), Some("/leica/position"));
    let chain = camchain::parse(&r.out.camchain_yaml).unwrap();
    assert_eq!(chain.camera.width_px, 1280);
    assert_eq!(
        [chain.camera.xi, chain.camera.fu],
        [
            r.out.truth.camera.intrinsics[0],
            r.out.truth.camera.intrinsics[1]
        ]
    );
    // and the reported extrinsic is the truth rotated by the stated error
    let reported = rig.camera.rig_from_camera.rotation.to_rotation_matrix();
    let true_m = &r.out.truth.camera.rig_from_camera;
    let true_r = nalgebra::Matrix3::from_fn(|i, j| true_m[i][j]);
    let delta = nalgebra::Rotation3::from_matrix_unchecked(true_r.transpose() * reported.matrix());
    assert!((delta.angle().to_degrees() - r.out.truth.camera.extrinsic_error_deg).abs() < 1e-6);
    assert!((1.0..=2.0).contains(&r.out.truth.camera.extrinsic_error_deg));
}

#[test]
fn every_sensor_stamps_with_its_own_clock() {
    let r = ros2();
    let messages = decode_all(&r.bytes);
    for sensor in &r.out.truth.sensors {
        let stamps: Vec<(i64, u64)> = messages
            .iter()
            .filter(|m| m.0 == sensor.topic)
            .map(|m| (m.2.stamp_ns(), m.1))
            .collect();
        // Periodic in the sensor's own clock, to the nanosecond.
        let period = (1e9 / sensor.rate_hz).round() as i64;
        assert!(
            stamps.windows(2).all(|w| w[1].0 - w[0].0 == period),
            "{}: not periodic in its clock",
            sensor.name
        );
        // The recorder clock is the camera clock: stamp − log_time is the
        // sensor's offset minus how long after its stamp a frame arrives.
        let arrival_after_stamp = if sensor.name == "radar" { 0.019 } else { 0.102 };
        let gaps: Vec<f64> = stamps
            .iter()
            .map(|(s, l)| (*s - *l as i64) as f64 * 1e-9)
            .collect();
        let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
        let offset_s = sensor.clock.offset_ns as f64 * 1e-9;
        assert!(
            (mean - (offset_s - arrival_after_stamp)).abs() < 0.002,
            "{}: stamp − log_time {mean} s, clock offset {offset_s} s",
            sensor.name
        );
        assert!(
            sensor.clock.offset_ns.abs() >= 20_000_000
                && sensor.clock.offset_ns.abs() <= 200_000_000
        );
    }
    // Camera stamps are the reference: 30 fps, mid-exposure, from the start.
    let cam: Vec<i64> = messages
        .iter()
        .filter(|m| m.0 == "/cam0/image/compressed")
        .map(|m| m.2.stamp_ns())
        .collect();
    assert_eq!(cam[0], LOG_START_NS + 16_666_667);
    // Offsets differ between sensors (they are drawn independently).
    let offsets: Vec<i64> = r
        .out
        .truth
        .sensors
        .iter()
        .map(|s| s.clock.offset_ns)
        .collect();
    assert!(offsets[0] != offsets[1] && offsets[1] != offsets[2]);
}

#[test]
fn the_drone_is_dark_where_the_truth_projects_it() {
    let r = ros2();
    let messages = decode_all(&r.bytes);
    let mut checked = 0;
    for (i, img) in messages
        .iter()
        .filter_map(|m| {
            if let RosMessage::CompressedImage(c) = &m.2 {
                Some(c)
            } else {
                None
            }
        })
        .enumerate()
    {
        let truth = &r.out.truth.frames[i];
        assert!(
            truth.visible && truth.size_px.unwrap() > 8.0,
            "seed 5 starts with a near, visible drone"
        );
        let gray = img.to_dynamic_image().unwrap().to_luma8();
        let [u, v] = truth.pixel.unwrap();
        let size = truth.size_px.unwrap();
        let mean = |r0: f64, r1: f64| {
            let (mut sum, mut n) = (0.0, 0.0);
            let r = r1.ceil() as i64;
            for dv in -r..=r {
                for du in -r..=r {
                    let d = ((du * du + dv * dv) as f64).sqrt();
                    if d >= r0 && d <= r1 {
                        sum += f64::from(
                            gray.get_pixel(
                                (u.round() as i64 + du) as u32,
                                (v.round() as i64 + dv) as u32,
                            )[0],
                        );
                        n += 1.0;
                    }
                }
            }
            sum / n
        };
        // The body (a third of the span) against the sky around the rotors.
        let (body, around) = (mean(0.0, 1.5), mean(0.8 * size, 1.3 * size));
        assert!(
            around - body > 40.0,
            "frame {i}: body {body} vs surroundings {around}"
        );
        checked += 1;
    }
    assert_eq!(checked, 36);
}

#[test]
fn ros1_logs_carry_the_mid360_as_livox_custom_messages() {
    // Through a buffered file, as the CLI writes it.
    let config = SimConfig::cli(3, 0.35, DroneType::Phantom4, true, true);
    let mut file = tempfile::tempfile().unwrap();
    let out = simulate(&config, std::io::BufWriter::new(&mut file)).unwrap();
    let mut bytes = Vec::new();
    std::io::Seek::rewind(&mut file).unwrap();
    std::io::Read::read_to_end(&mut file, &mut bytes).unwrap();
    assert_eq!(bytes.len() as u64, out.stats.log_bytes);
    let r = Run { bytes, out };
    let messages = decode_all(&r.bytes);
    let kinds: BTreeMap<&str, MessageKind> = messages
        .iter()
        .map(|m| (m.0.as_str(), m.2.kind()))
        .collect();
    assert_eq!(kinds["/livox/mid360"], MessageKind::LivoxCustomMsg);
    assert_eq!(kinds["/livox/avia"], MessageKind::PointCloud2);
    assert_eq!(
        kinds["/cam0/image/compressed"],
        MessageKind::CompressedImage
    );
    let mid = r
        .out
        .truth
        .sensors
        .iter()
        .find(|s| s.name == "mid360")
        .unwrap();
    assert_eq!(mid.message, "LivoxCustomMsg");
    for (topic, _, msg) in messages {
        if let RosMessage::LivoxCustomMsg(livox) = msg {
            assert_eq!(topic, "/livox/mid360");
            assert_eq!(livox.timebase_ns as i64, livox.header.stamp_ns);
            let cloud = livox.to_point_cloud();
            assert!(cloud.points.len() > 300);
            assert!(
                cloud
                    .points
                    .iter()
                    .all(|p| (0..100_000_000).contains(&p.time_offset_ns))
            );
            assert!(livox.points.iter().all(|p| p.line < 4));
        }
    }
    assert_eq!(
        SimConfig::cli(3, 0.35, DroneType::Phantom4, true, true).mid360_format,
        LidarMessageFormat::LivoxCustom
    );
    assert!(r.out.truth.night);
}

#[test]
fn the_compact_rig_writes_its_own_optics_and_poses_and_frames_of_its_size() {
    let config = SimConfig {
        seed: 42,
        duration_s: 0.2,
        rig_layout: uavcast_sim::RigLayout::Compact,
        ..SimConfig::default()
    };
    let compact = run(&config);
    let standard = run(&SimConfig { rig_layout: uavcast_sim::RigLayout::Standard, ..config });
    let cam = camchain::parse(&compact.out.camchain_yaml).unwrap().camera;
    assert_eq!((cam.width_px, cam.height_px), (1024, 768));
    assert_eq!(compact.out.truth.camera.intrinsics, [cam.xi, cam.fu, cam.fv, cam.pu, cam.pv]);
    let (a, b) = (Rig::from_yaml(&compact.out.rig_yaml).unwrap(), Rig::from_yaml(&standard.out.rig_yaml).unwrap());
    assert!(a.camera.rig_from_camera.rotation.angle_to(&b.camera.rig_from_camera.rotation) > 10f64.to_radians());
    assert_eq!(a.lidars.len(), 2);
    assert_eq!(compact.out.truth.camera.extrinsic_error_deg, standard.out.truth.camera.extrinsic_error_deg);
    let mut frames = 0;
    for (_, _, message) in decode_all(&compact.bytes) {
        if let RosMessage::CompressedImage(img) = message {
            let decoded = img.to_dynamic_image().unwrap();
            assert_eq!((decoded.width(), decoded.height()), (1024, 768));
            frames += 1;
        }
    }
    assert_eq!(frames, 6);
}
