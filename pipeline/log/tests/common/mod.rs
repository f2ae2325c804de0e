//! Sample messages shared by the integration tests, built from a seed.

#![allow(dead_code)]

use std::io::Cursor;

use nalgebra::{Point3, Quaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_log::{
    CameraInfo, CompressedImage, Compression, Encoding, Header, Image, LivoxCustomMsg, LivoxPoint,
    LogWriter, Point, PointCloud, PointStamped, Pose, PoseStamped, RegionOfInterest, RosMessage,
};

pub const STAMP0_NS: i64 = 1_700_000_000_123_456_789;

pub fn header(seq: u32, stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        seq,
        stamp_ns,
        frame_id: frame_id.to_owned(),
    }
}

pub fn cloud(
    rng: &mut ChaCha8Rng,
    n: usize,
    has_intensity: bool,
    has_time: bool,
    stamp_ns: i64,
) -> PointCloud {
    let points = (0..n)
        .map(|i| Point {
            x: rng.gen_range(-50.0..50.0),
            y: rng.gen_range(-50.0..50.0),
            z: rng.gen_range(-5.0..20.0),
            intensity: if has_intensity {
                rng.gen_range(0.0..255.0)
            } else {
                0.0
            },
            time_offset_ns: if has_time { i as i64 * 10_000 } else { 0 },
        })
        .collect();
    PointCloud {
        header: header(0, stamp_ns, "avia"),
        points,
        has_intensity,
        has_time,
    }
}

pub fn livox(rng: &mut ChaCha8Rng, n: usize, stamp_ns: i64) -> LivoxCustomMsg {
    LivoxCustomMsg {
        header: header(0, stamp_ns, "livox_frame"),
        timebase_ns: stamp_ns as u64 + 5_000,
        lidar_id: 3,
        rsvd: [1, 2, 3],
        points: (0..n)
            .map(|i| LivoxPoint {
                offset_time_ns: i as u32 * 4_167,
                x: rng.gen_range(1.0..200.0),
                y: rng.gen_range(-30.0..30.0),
                z: rng.gen_range(-10.0..10.0),
                reflectivity: rng.r#gen(),
                tag: 0x10,
                line: (i % 6) as u8,
            })
            .collect(),
    }
}

/// One message of every kind, with awkward values (empty strings, odd
/// lengths that exercise CDR alignment, negative coordinates).
pub fn every_kind(seed: u64) -> Vec<RosMessage> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data: Vec<u8> = (0..37).map(|_| rng.r#gen()).collect();
    vec![
        RosMessage::PointCloud2(cloud(&mut rng, 33, true, true, STAMP0_NS)),
        RosMessage::PointCloud2(cloud(&mut rng, 5, false, false, STAMP0_NS + 1)),
        RosMessage::PointCloud2(cloud(&mut rng, 0, true, false, STAMP0_NS + 2)),
        RosMessage::LivoxCustomMsg(livox(&mut rng, 17, STAMP0_NS + 3)),
        RosMessage::CompressedImage(CompressedImage {
            header: header(7, STAMP0_NS + 4, "cam0"),
            format: "jpeg".to_owned(),
            data: data.clone(),
        }),
        RosMessage::Image(Image {
            header: header(8, STAMP0_NS + 5, ""),
            height: 3,
            width: 5,
            encoding: "rgb8".to_owned(),
            is_bigendian: 0,
            step: 15,
            data: (0..45).collect(),
        }),
        RosMessage::CameraInfo(Box::new(CameraInfo {
            header: header(9, STAMP0_NS + 6, "cam0"),
            height: 720,
            width: 1280,
            distortion_model: "plumb_bob".to_owned(),
            d: vec![-0.1, 0.01, 0.001, -0.002, 0.0],
            k: [600.0, 0.0, 640.0, 0.0, 601.0, 360.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                600.0, 0.0, 640.0, 0.0, 0.0, 601.0, 360.0, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 1,
            binning_y: 2,
            roi: RegionOfInterest {
                x_offset: 4,
                y_offset: 5,
                height: 6,
                width: 7,
                do_rectify: true,
            },
        })),
        RosMessage::PointStamped(PointStamped {
            header: header(10, STAMP0_NS + 7, "rig"),
            point: Point3::new(-12.5, 3.25, 40.125),
        }),
        RosMessage::PoseStamped(PoseStamped {
            header: header(11, STAMP0_NS + 8, "rig_frame_with_a_longer_name"),
            pose: Pose {
                position: Point3::new(1.5, -2.5, 3.5),
                orientation: Quaternion::new(0.9, 0.1, -0.2, 0.3),
            },
        }),
    ]
}

/// `every_kind` with the ROS1 sequence numbers cleared, as CDR decodes them.
pub fn without_seq(mut message: RosMessage) -> RosMessage {
    let header = match &mut message {
        RosMessage::PointCloud2(m) => &mut m.header,
        RosMessage::LivoxCustomMsg(m) => &mut m.header,
        RosMessage::CompressedImage(m) => &mut m.header,
        RosMessage::Image(m) => &mut m.header,
        RosMessage::CameraInfo(m) => &mut m.header,
        RosMessage::PointStamped(m) => &mut m.header,
        RosMessage::PoseStamped(m) => &mut m.header,
    };
    header.seq = 0;
    message
}

/// Writes `(topic, log_time_ns, message)`s to an in-memory MCAP file.
pub fn write_log(
    messages: &[(&str, u64, RosMessage)],
    encoding: Encoding,
    compression: Compression,
) -> Vec<u8> {
    let mut writer =
        LogWriter::with_compression(Cursor::new(Vec::new()), encoding, compression).unwrap();
    for (topic, log_time, message) in messages {
        writer.write(topic, *log_time, message).unwrap();
    }
    writer.finish().unwrap().into_inner()
}
/// A PointStamped at `stamp_ns` (the smallest message with a header).
pub fn fix_at(stamp_ns: i64) -> RosMessage {
    RosMessage::PointStamped(PointStamped {
        header: header(0, stamp_ns, ""),
        point: Point3::origin(),
    })
}

/// Clouds of 5000 points (~100 kB each) on two topics, so a log spans
/// several 1 MiB chunks.
pub fn big_clouds(
    count: usize,
    stamp: impl Fn(usize) -> i64,
) -> Vec<(&'static str, u64, RosMessage)> {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(9);
    (0..count)
        .map(|i| {
            let cloud = cloud(&mut rng, 5000, true, true, stamp(i));
            (
                ["/lidar/a", "/lidar/b"][i % 2],
                i as u64 * 1000,
                RosMessage::PointCloud2(cloud),
            )
        })
        .collect()
}
