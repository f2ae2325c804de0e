//! `sensor_msgs/PointCloud2` layouts of real drivers (Velodyne, Ouster,
//! Livox ROS driver 2, Hesai), written byte by byte independently of the
//! crate's encoder, and the errors for layouts that cannot be read.

use uavcast_log::{Encoding, LogError, MessageKind, PointCloud, RosMessage, decode_kind};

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
    let decoded = decode_kind(Encoding::Ros1, MessageKind::PointCloud2, bytes)?;
    let kind = decoded.kind();
    let RosMessage::PointCloud2(cloud) = decoded else {
        panic!("decoded as {kind:?}")
    };
    Ok(cloud)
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
    let fields = [
        ("x", 0, F32),
        ("y", 4, F32),
        ("z", 8, F32),
        ("intensity", 16, F32),
        ("ring", 20, U16),
        ("time", 24, F32),
    ];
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
    let cloud = decode_cloud(&ros1_cloud(
        (100, 5),
        "velodyne",
        1,
        4,
        &fields,
        false,
        32,
        128,
        &data,
    ))
    .unwrap();
    assert_eq!(cloud.header.stamp_ns, 100_000_000_005);
    assert!(cloud.has_intensity && cloud.has_time);
    assert_eq!(cloud.points.len(), 4);
    for (i, (p, t)) in cloud.points.iter().zip(times).enumerate() {
        assert_eq!(
            (p.x, p.y, p.z, p.intensity),
            (i as f32, -(i as f32), 0.5, 10.0 * i as f32)
        );
        assert_eq!(p.time_offset_ns, (f64::from(t) * 1e9).round() as i64);
    }
}

#[test]
fn ouster_layout_organised_with_row_padding_and_nan_points() {
    // x,y,z,(pad),intensity f32, t u32, reflectivity u16, ring u16: 48-byte
    // points; 2 rows of 3 with 8 bytes of padding after each row.
    let fields = [
        ("x", 0, F32),
        ("y", 4, F32),
        ("z", 8, F32),
        ("intensity", 16, F32),
        ("t", 20, U32),
        ("reflectivity", 24, U16),
        ("ring", 26, U16),
    ];
    let (point_step, row_step) = (48u32, 3 * 48 + 8);
    let mut data = vec![0u8; 2 * row_step as usize];
    for row in 0..2 {
        for col in 0..3 {
            let at = row * row_step as usize + col * point_step as usize;
            let p = &mut data[at..at + point_step as usize];
            let x = if (row, col) == (1, 1) {
                f32::NAN
            } else {
                (row * 3 + col) as f32
            };
            put(p, 0, &x.to_le_bytes());
            put(p, 4, &1.0f32.to_le_bytes());
            put(p, 8, &2.0f32.to_le_bytes());
            put(p, 16, &7.5f32.to_le_bytes());
            put(p, 20, &((row * 3 + col) as u32 * 1_000_000).to_le_bytes());
        }
    }
    let cloud = decode_cloud(&ros1_cloud(
        (7, 0),
        "os_lidar",
        2,
        3,
        &fields,
        false,
        point_step,
        row_step,
        &data,
    ))
    .unwrap();
    let xs: Vec<f32> = cloud.points.iter().map(|p| p.x).collect();
    assert_eq!(
        xs,
        [0.0, 1.0, 2.0, 3.0, 5.0],
        "the NaN point is dropped, row padding skipped"
    );
    let ts: Vec<i64> = cloud.points.iter().map(|p| p.time_offset_ns).collect();
    assert_eq!(ts, [0, 1_000_000, 2_000_000, 3_000_000, 5_000_000]);
    assert!(cloud.points.iter().all(|p| p.intensity == 7.5));
}

#[test]
fn float64_timestamps_absolute_ns_absolute_s_and_offsets() {
    let fields = [
        ("x", 0, F32),
        ("y", 4, F32),
        ("z", 8, F32),
        ("intensity", 12, U8),
        ("timestamp", 13, F64),
    ];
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
        let cloud = decode_cloud(&ros1_cloud(
            stamp, "hesai", 1, 1, &fields, false, 21, 21, &p,
        ))
        .unwrap();
        assert_eq!(cloud.header.stamp_ns, stamp_ns);
        let got = cloud.points[0].time_offset_ns;
        assert!(
            (got - expected).abs() <= tolerance,
            "{value}: got {got}, expected {expected}"
        );
        assert_eq!(cloud.points[0].intensity, 200.0);
    }
}

#[test]
fn big_endian_point_data_with_uint16_intensity_and_float64_coordinates() {
    let fields = [
        ("x", 0, F64),
        ("y", 8, F64),
        ("z", 16, F64),
        ("intensity", 24, U16),
    ];
    let mut p = [0u8; 26];
    put(&mut p, 0, &1.25f64.to_be_bytes());
    put(&mut p, 8, &(-2.5f64).to_be_bytes());
    put(&mut p, 16, &1e3f64.to_be_bytes());
    put(&mut p, 24, &513u16.to_be_bytes());
    let cloud = decode_cloud(&ros1_cloud(
        (1, 2),
        "radar",
        1,
        1,
        &fields,
        true,
        26,
        26,
        &p,
    ))
    .unwrap();
    let q = cloud.points[0];
    assert_eq!((q.x, q.y, q.z, q.intensity), (1.25, -2.5, 1000.0, 513.0));
    assert!(cloud.has_intensity && !cloud.has_time);
}

#[test]
fn layout_errors_name_the_problem() {
    let xyz = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32)];
    let err = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        1,
        1,
        &xyz[..2],
        false,
        12,
        12,
        &[0; 12],
    ))
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("no `z` field; the cloud has [x, y]"),
        "{err}"
    );

    let err = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        1,
        1,
        &xyz,
        false,
        10,
        10,
        &[0; 10],
    ))
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("field `z` (float32, at byte 8) does not fit in point_step 10"),
        "{err}"
    );

    let bad_type = [("x", 0, F32), ("y", 4, F32), ("z", 8, U8)];
    let err = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        1,
        1,
        &bad_type,
        false,
        12,
        12,
        &[0; 12],
    ))
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("coordinate field `z` has datatype uint8 (2), expected float32 or float64"),
        "{err}"
    );

    let bad_time = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32), ("t", 12, I8)];
    let err = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        1,
        1,
        &bad_time,
        false,
        13,
        13,
        &[0; 13],
    ))
    .unwrap_err();
    assert!(
        err.to_string().contains("time field `t` has datatype int8"),
        "{err}"
    );

    let err = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        2,
        2,
        &xyz,
        false,
        12,
        24,
        &[0; 40],
    ))
    .unwrap_err();
    assert!(
        err.to_string().starts_with("PointCloud2.data at offset"),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("expected at least 48 bytes for 2 rows of 2 points"),
        "{err}"
    );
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
    assert_eq!(
        err.to_string(),
        "PointCloud2.data: expected 4096 bytes at offset 88, only 12 remain"
    );
}

#[test]
fn empty_clouds_with_absurd_heights_are_cheap() {
    // Found by the corruption corpus: height 4e9 with width 0 once meant a
    // four-billion-step empty loop.
    let xyz = [("x", 0, F32), ("y", 4, F32), ("z", 8, F32)];
    let start = std::time::Instant::now();
    let cloud = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        u32::MAX,
        0,
        &xyz,
        false,
        12,
        0,
        &[],
    ))
    .unwrap();
    assert!(cloud.points.is_empty());
    let cloud = decode_cloud(&ros1_cloud(
        (0, 0),
        "f",
        0,
        u32::MAX,
        &xyz,
        false,
        12,
        0,
        &[],
    ))
    .unwrap();
    assert!(cloud.points.is_empty());
    assert!(
        start.elapsed() < std::time::Duration::from_millis(500),
        "{:?}",
        start.elapsed()
    );
}
