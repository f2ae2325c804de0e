//! Message codecs: round trips in both encodings, hand-built foreign
//! payloads (big-endian CDR, PointCloud2 layouts of real drivers), and the
//! error messages for malformed input.

mod common;

use uavcast_log::{
    decode, decode_kind, encode, CompressedImage, Encoding, Header, Image, LogError, MessageKind, PointCloud,
    RosMessage,
};

#[test]
fn every_kind_round_trips_in_both_encodings() {
    for seed in 0..4 {
        for message in common::every_kind(seed) {
            for encoding in [Encoding::Ros1, Encoding::Ros2Cdr] {
                let bytes = encode(encoding, &message).expect("encode");
                let name = message.kind().schema_name(encoding);
                let decoded = decode(encoding.message_encoding(), name, &bytes).expect("decode");
                let expected = match encoding {
                    Encoding::Ros1 => message.clone(),
                    Encoding::Ros2Cdr => common::without_seq(message.clone()),
                };
                assert_eq!(decoded, expected, "{name} in {encoding:?}");
            }
        }
    }
}

#[test]
fn schema_names_resolve_in_both_spellings() {
    for kind in MessageKind::ALL {
        for encoding in [Encoding::Ros1, Encoding::Ros2Cdr] {
            assert_eq!(MessageKind::from_schema_name(kind.schema_name(encoding)), Some(kind));
        }
    }
    assert_eq!(MessageKind::from_schema_name("sensor_msgs/PointCloud2"), Some(MessageKind::PointCloud2));
    assert_eq!(MessageKind::from_schema_name("livox_ros_driver/msg/CustomMsg"), Some(MessageKind::LivoxCustomMsg));
    assert_eq!(MessageKind::from_schema_name("std_msgs/msg/String"), None);
    assert_eq!(MessageKind::ALL.len(), 7);
}

#[test]
fn unknown_schema_and_encoding_are_clear_errors() {
    let err = decode("cdr", "std_msgs/msg/String", &[0, 1, 0, 0]).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, LogError::UnknownSchema { .. }), "{err:?}");
    assert!(text.contains("std_msgs/msg/String") && text.contains("sensor_msgs/msg/PointCloud2"), "{text}");
    let err = decode("json", "sensor_msgs/msg/PointCloud2", b"{}").unwrap_err();
    assert!(err.to_string().contains("`json`"), "{err}");
}

/// Appends a ROS1 string.
fn ros1_string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

/// A ROS1 PointCloud2 payload written field by field, independently of the
/// crate's encoder: fields are (name, offset, datatype).
#[allow(clippy::too_many_arguments)]
fn ros1_cloud(
    stamp: (u32, u32),
    frame_id: &str,
    height: u32,
    width: u32,
    fields: &[(&str, u32, u8)],
    big_endian: bool,
    point_step: u32,
    row_step: u32,
    data: &[u8],
) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&stamp.0.to_le_bytes());
    out.extend_from_slice(&stamp.1.to_le_bytes());
    ros1_string(&mut out, frame_id);
    out.extend_from_slice(&height.to_le_bytes());
    out.extend_from_slice(&width.to_le_bytes());
    out.extend_from_slice(&(fields.len() as u32).to_le_bytes());
    for (name, offset, datatype) in fields {
        ros1_string(&mut out, name);
        out.extend_from_slice(&offset.to_le_bytes());
        out.push(*datatype);
        out.extend_from_slice(&1u32.to_le_bytes());
    }
    out.push(u8::from(big_endian));
    out.extend_from_slice(&point_step.to_le_bytes());
    out.extend_from_slice(&row_step.to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out.push(1);
    out
}

fn decode_cloud(bytes: &[u8]) -> Result<PointCloud, LogError> {
    match decode_kind(Encoding::Ros1, MessageKind::PointCloud2, bytes)? {
        RosMessage::PointCloud2(cloud) => Ok(cloud),
        other => panic!("decoded as {:?}", other.kind()),
    }
}

/// Writes `value` at `offset` of `point`.
fn put(point: &mut [u8], offset: usize, value: &[u8]) {
    point[offset..offset + value.len()].copy_from_slice(value);
}

const F32: u8 = 7;
const F64: u8 = 8;
const U8: u8 = 2;
const U16: u8 = 4;
const U32: u8 = 6;
const I8: u8 = 1;

#[test]
fn velodyne_layout_with_float32_seconds_time() {
    // PCL PointXYZIRT as velodyne_pointcloud publishes it: 32-byte points.
    let fields = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32), ("intensity", 16, F32), ("ring", 20, U16), ("time", 24, F32)];
    let times = [-0.05f32, 0.0, 0.012_345, 0.099_9];
    let mut data = Vec::new();
    for (i, t) in times.iter().enumerate() {
        let mut p = [0u8; 32];
        put(&mut p, 0, &(i as f32).to_le_bytes());
        put(&mut p, 4, &(-(i as f32)).to_le_bytes());
        put(&mut p, 8, &0.5f32.to_le_bytes());
        put(&mut p, 16, &(10.0 * i as f32).to_le_bytes());
        put(&mut p, 20, &(i as u16).to_le_bytes());
        put(&mut p, 24, &t.to_le_bytes());
        data.extend_from_slice(&p);
    }
    let cloud = decode_cloud(&ros1_cloud((100, 5), "velodyne", 1, 4, &fields, false, 32, 128, &data)).unwrap();
    assert_eq!(cloud.header.stamp_ns, 100_000_000_005);
    assert!(cloud.has_intensity && cloud.has_time);
    assert_eq!(cloud.points.len(), 4);
    for (i, (p, t)) in cloud.points.iter().zip(times).enumerate() {
        assert_eq!((p.x, p.y, p.z, p.intensity), (i as f32, -(i as f32), 0.5, 10.0 * i as f32));
        assert_eq!(p.time_offset_ns, (f64::from(t) * 1e9).round() as i64);
    }
}

#[test]
fn ouster_layout_organised_with_row_padding_and_nan_points() {
    // x,y,z,(pad),intensity f32, t u32, reflectivity u16, ring u16: 48-byte
    // points; 2 rows of 3 with 8 bytes of padding after each row.
    let fields = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32), ("intensity", 16, F32), ("t", 20, U32), ("reflectivity", 24, U16), ("ring", 26, U16)];
    let (point_step, row_step) = (48u32, 3 * 48 + 8);
    let mut data = vec![0u8; 2 * row_step as usize];
    for row in 0..2 {
        for col in 0..3 {
            let at = row * row_step as usize + col * point_step as usize;
            let p = &mut data[at..at + point_step as usize];
            let x = if (row, col) == (1, 1) { f32::NAN } else { (row * 3 + col) as f32 };
            put(p, 0, &x.to_le_bytes());
            put(p, 4, &1.0f32.to_le_bytes());
            put(p, 8, &2.0f32.to_le_bytes());
            put(p, 16, &7.5f32.to_le_bytes());
            put(p, 20, &((row * 3 + col) as u32 * 1_000_000).to_le_bytes());
        }
    }
    let cloud = decode_cloud(&ros1_cloud((7, 0), "os_lidar", 2, 3, &fields, false, point_step, row_step, &data)).unwrap();
    let xs: Vec<f32> = cloud.points.iter().map(|p| p.x).collect();
    assert_eq!(xs, [0.0, 1.0, 2.0, 3.0, 5.0], "the NaN point is dropped, row padding skipped");
    let ts: Vec<i64> = cloud.points.iter().map(|p| p.time_offset_ns).collect();
    assert_eq!(ts, [0, 1_000_000, 2_000_000, 3_000_000, 5_000_000]);
    assert!(cloud.points.iter().all(|p| p.intensity == 7.5));
}

#[test]
fn float64_timestamps_absolute_ns_absolute_s_and_offsets() {
    let fields = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32), ("intensity", 12, U8), ("timestamp", 13, F64)];
    let stamp = (1_700_000_000u32, 250_000_000u32);
    let stamp_ns = 1_700_000_000_250_000_000i64;
    let cases: [(f64, i64, i64); 3] = [
        // livox_ros_driver2: absolute nanoseconds as float64
        (1_700_000_000_250_100_000.0, 100_000, 256),
        // Hesai / Robosense: absolute seconds as float64
        (1_700_000_000.250_2, 200_000, 512),
        // a small float64 is a seconds offset
        (0.000_3, 300_000, 1),
    ];
    for (value, expected, tolerance) in cases {
        let mut p = [0u8; 21];
        put(&mut p, 0, &1.0f32.to_le_bytes());
        put(&mut p, 12, &[200]);
        put(&mut p, 13, &value.to_le_bytes());
        let cloud = decode_cloud(&ros1_cloud(stamp, "hesai", 1, 1, &fields, false, 21, 21, &p)).unwrap();
        assert_eq!(cloud.header.stamp_ns, stamp_ns);
        let got = cloud.points[0].time_offset_ns;
        assert!((got - expected).abs() <= tolerance, "{value}: got {got}, expected {expected}");
        assert_eq!(cloud.points[0].intensity, 200.0);
    }
}

#[test]
fn big_endian_point_data_with_uint16_intensity_and_float64_coordinates() {
    let fields = [("x", 0, F64), ("y", 8, F64), ("z", 16, F64), ("intensity", 24, U16)];
    let mut p = [0u8; 26];
    put(&mut p, 0, &1.25f64.to_be_bytes());
    put(&mut p, 8, &(-2.5f64).to_be_bytes());
    put(&mut p, 16, &1e3f64.to_be_bytes());
    put(&mut p, 24, &513u16.to_be_bytes());
    let cloud = decode_cloud(&ros1_cloud((1, 2), "radar", 1, 1, &fields, true, 26, 26, &p)).unwrap();
    let q = cloud.points[0];
    assert_eq!((q.x, q.y, q.z, q.intensity), (1.25, -2.5, 1000.0, 513.0));
    assert!(cloud.has_intensity && !cloud.has_time);
}

#[test]
fn layout_errors_name_the_problem() {
    let xyz = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32)];
    let err = decode_cloud(&ros1_cloud((0, 0), "f", 1, 1, &xyz[..2], false, 12, 12, &[0; 12])).unwrap_err();
    assert!(err.to_string().contains("no `z` field; the cloud has [x, y]"), "{err}");

    let err = decode_cloud(&ros1_cloud((0, 0), "f", 1, 1, &xyz, false, 10, 10, &[0; 10])).unwrap_err();
    assert!(err.to_string().contains("field `z` (float32, at byte 8) does not fit in point_step 10"), "{err}");

    let bad_type = [("x", 0, F32), ("y", 4, F32), ("z", 8, U8)];
    let err = decode_cloud(&ros1_cloud((0, 0), "f", 1, 1, &bad_type, false, 12, 12, &[0; 12])).unwrap_err();
    assert!(err.to_string().contains("coordinate field `z` has datatype uint8 (2), expected float32 or float64"), "{err}");

    let bad_time = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32), ("t", 12, I8)];
    let err = decode_cloud(&ros1_cloud((0, 0), "f", 1, 1, &bad_time, false, 13, 13, &[0; 13])).unwrap_err();
    assert!(err.to_string().contains("time field `t` has datatype int8"), "{err}");

    let err = decode_cloud(&ros1_cloud((0, 0), "f", 2, 2, &xyz, false, 12, 24, &[0; 40])).unwrap_err();
    assert!(err.to_string().starts_with("PointCloud2.data at offset"), "{err}");
    assert!(err.to_string().contains("expected at least 48 bytes for 2 rows of 2 points"), "{err}");
}

#[test]
fn truncated_data_error_names_field_offset_and_sizes() {
    let xyz = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32)];
    let mut bytes = ros1_cloud((0, 0), "avian", 1, 1, &xyz, false, 12, 12, &[0; 12]);
    // Claim 4096 bytes of data where 12 follow (and drop is_dense).
    let len_at = bytes.len() - 1 - 12 - 4;
    bytes[len_at..len_at + 4].copy_from_slice(&4096u32.to_le_bytes());
    bytes.pop();
    let err = decode_cloud(&bytes).unwrap_err();
    assert_eq!(err.to_string(), "PointCloud2.data: expected 4096 bytes at offset 88, only 12 remain");
}

#[test]
fn big_endian_cdr_point_stamped_hand_built() {
    let mut b = vec![0x00, 0x00, 0x00, 0x00]; // CDR_BE
    b.extend_from_slice(&1_700_000_000i32.to_be_bytes());
    b.extend_from_slice(&123_456_789u32.to_be_bytes());
    b.extend_from_slice(&5u32.to_be_bytes());
    b.extend_from_slice(b"rig1\0");
    b.extend_from_slice(&[0; 7]); // 17 bytes after the encapsulation -> align to 24
    for v in [1.5f64, -2.0, 1000.0] {
        b.extend_from_slice(&v.to_be_bytes());
    }
    let RosMessage::PointStamped(p) = decode("cdr", "geometry_msgs/msg/PointStamped", &b).unwrap() else {
        panic!("wrong kind")
    };
    assert_eq!(p.header, Header { seq: 0, stamp_ns: 1_700_000_000_123_456_789, frame_id: "rig1".into() });
    assert_eq!((p.point.x, p.point.y, p.point.z), (1.5, -2.0, 1000.0));
}

#[test]
fn big_endian_cdr_compressed_image_hand_built() {
    let mut b = vec![0x00, 0x00, 0x00, 0x00];
    b.extend_from_slice(&(-3i32).to_be_bytes()); // before the epoch
    b.extend_from_slice(&5u32.to_be_bytes());
    b.extend_from_slice(&1u32.to_be_bytes());
    b.push(0); // empty frame_id: just the NUL
    b.extend_from_slice(&[0; 3]);
    b.extend_from_slice(&4u32.to_be_bytes());
    b.extend_from_slice(b"png\0");
    b.extend_from_slice(&3u32.to_be_bytes());
    b.extend_from_slice(&[9, 8, 7]);
    let RosMessage::CompressedImage(image) = decode("cdr", "sensor_msgs/msg/CompressedImage", &b).unwrap() else {
        panic!("wrong kind")
    };
    assert_eq!(image.header.stamp_ns, -2_999_999_995);
    assert_eq!((image.header.frame_id.as_str(), image.format.as_str(), image.data.as_slice()), ("", "png", &[9u8, 8, 7][..]));
    // Our writer encodes the same message little endian; it must round trip.
    let le = encode(Encoding::Ros2Cdr, &RosMessage::CompressedImage(image.clone())).unwrap();
    assert_eq!(decode("cdr", "sensor_msgs/msg/CompressedImage", &le).unwrap(), RosMessage::CompressedImage(image));
}

#[test]
fn unsupported_cdr_encapsulation_is_reported() {
    let err = decode("cdr", "geometry_msgs/msg/PointStamped", &[0x00, 0x07, 0, 0, 1, 2, 3]).unwrap_err();
    assert!(err.to_string().contains("found 00 07"), "{err}");
    let err = decode("cdr", "geometry_msgs/msg/PointStamped", &[0x00]).unwrap_err();
    assert!(err.to_string().contains("expected 4 bytes at offset 0, only 1 remain"), "{err}");
}

#[test]
fn encode_rejects_values_the_wire_cannot_hold() {
    let mut cloud = PointCloud { header: Header { stamp_ns: -1, ..Header::default() }, ..PointCloud::default() };
    let err = encode(Encoding::Ros1, &RosMessage::PointCloud2(cloud.clone())).unwrap_err();
    assert!(err.to_string().contains("uint32 seconds of ROS1 time"), "{err}");
    assert!(encode(Encoding::Ros2Cdr, &RosMessage::PointCloud2(cloud.clone())).is_ok(), "CDR time is signed");
    cloud.has_time = true;
    cloud.points.push(uavcast_log::Point { time_offset_ns: -5, ..Default::default() });
    let err = encode(Encoding::Ros2Cdr, &RosMessage::PointCloud2(cloud)).unwrap_err();
    assert!(err.to_string().contains("point 0 has time_offset_ns -5"), "{err}");
}

#[test]
fn livox_points_become_a_cloud_with_absolute_time_offsets() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let mut livox = common::livox(&mut rng, 4, common::STAMP0_NS);
    livox.points[2].x = f32::NAN;
    let cloud = RosMessage::LivoxCustomMsg(livox.clone()).into_point_cloud().unwrap();
    assert_eq!(cloud.points.len(), 3);
    let offsets: Vec<i64> = cloud.points.iter().map(|p| p.time_offset_ns).collect();
    assert_eq!(offsets, [5_000, 5_000 + 4_167, 5_000 + 3 * 4_167]);
    assert_eq!(cloud.points[1].intensity, f32::from(livox.points[1].reflectivity));
    assert_eq!(cloud.points[1].stamp_ns(&cloud), common::STAMP0_NS + 5_000 + 4_167);
}

#[test]
fn livox_point_num_must_match_the_points() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(4);
    let livox = common::livox(&mut rng, 2, common::STAMP0_NS);
    let mut bytes = encode(Encoding::Ros1, &RosMessage::LivoxCustomMsg(livox)).unwrap();
    let at = 4 + 8 + 4 + "livox_frame".len() + 8; // seq, stamp, frame_id, timebase
    bytes[at] = 3;
    let err = decode("ros1", "livox_ros_driver/CustomMsg", &bytes).unwrap_err();
    assert!(err.to_string().contains("says 3 points, but the points sequence holds 2"), "{err}");
}

fn image(encoding: &str, width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
    Image { header: Header::default(), height, width, encoding: encoding.into(), is_bigendian: 0, step, data }
}

#[test]
fn image_pixels_for_rgb8_bgr8_mono8() {
    // 2x2 bgr8 with 2 bytes of row padding.
    let bgr = image("bgr8", 2, 2, 8, vec![1, 2, 3, 4, 5, 6, 0, 0, 7, 8, 9, 10, 11, 12, 0, 0]);
    let rgb = bgr.to_dynamic_image().unwrap().into_rgb8();
    assert_eq!(rgb.into_raw(), [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
    let mono = image("mono8", 3, 1, 3, vec![10, 20, 30]).to_dynamic_image().unwrap();
    assert_eq!(mono.as_luma8().unwrap().as_raw(), &[10, 20, 30]);
    let rgb = image("rgb8", 1, 1, 3, vec![1, 2, 3]).to_dynamic_image().unwrap();
    assert_eq!(rgb.as_rgb8().unwrap().as_raw(), &[1, 2, 3]);

    let err = image("bayer_rggb8", 2, 2, 2, vec![0; 4]).to_dynamic_image().unwrap_err();
    assert_eq!(err.to_string(), "Image: encoding `bayer_rggb8` is not supported (supported: rgb8, bgr8, mono8)");
    let err = image("rgb8", 2, 2, 6, vec![0; 11]).to_dynamic_image().unwrap_err();
    assert!(err.to_string().contains("data holds 11 bytes, expected step 6 × height 2 = 12"), "{err}");
    let err = image("rgb8", 2, 2, 5, vec![0; 12]).to_dynamic_image().unwrap_err();
    assert!(err.to_string().contains("step 5 is less than width 2"), "{err}");
}

#[test]
fn compressed_png_and_jpeg_decode() {
    let source = image::RgbImage::from_fn(16, 8, |x, y| image::Rgb([(x * 16) as u8, (y * 32) as u8, 128]));
    for (format, image_format) in [("png", image::ImageFormat::Png), ("rgb8; jpeg compressed bgr8", image::ImageFormat::Jpeg)] {
        let mut data = std::io::Cursor::new(Vec::new());
        source.write_to(&mut data, image_format).unwrap();
        let compressed = CompressedImage { header: Header::default(), format: format.into(), data: data.into_inner() };
        let decoded = compressed.to_dynamic_image().unwrap().into_rgb8();
        assert_eq!(decoded.dimensions(), (16, 8));
        if image_format == image::ImageFormat::Png {
            assert_eq!(decoded, source);
        }
    }
    let broken = CompressedImage { header: Header::default(), format: "jpeg".into(), data: vec![0xFF, 0xD8, 0xFF] };
    assert!(broken.to_dynamic_image().unwrap_err().to_string().starts_with("CompressedImage (jpeg): "));
}
