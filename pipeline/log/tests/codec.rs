//! Message codecs: round trips in both encodings, dispatch by schema name,
//! hand-built big-endian CDR, Livox, and the errors for values the wire
//! cannot hold.

mod common;

use uavcast_log::{
    Encoding, Header, LogError, MessageKind, PointCloud, RosMessage, decode, encode,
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
            assert_eq!(
                MessageKind::from_schema_name(kind.schema_name(encoding)),
                Some(kind)
            );
        }
    }
    assert_eq!(
        MessageKind::from_schema_name("sensor_msgs/PointCloud2"),
        Some(MessageKind::PointCloud2)
    );
    assert_eq!(
        MessageKind::from_schema_name("livox_ros_driver/msg/CustomMsg"),
        Some(MessageKind::LivoxCustomMsg)
    );
    assert_eq!(MessageKind::from_schema_name("std_msgs/msg/String"), None);
    assert_eq!(MessageKind::ALL.len(), 7);
}

#[test]
fn unknown_schema_and_encoding_are_clear_errors() {
    let err = decode("cdr", "std_msgs/msg/String", &[0, 1, 0, 0]).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, LogError::UnknownSchema { .. }), "{err:?}");
    assert!(
        text.contains("std_msgs/msg/String") && text.contains("sensor_msgs/msg/PointCloud2"),
        "{text}"
    );
    let err = decode("json", "sensor_msgs/msg/PointCloud2", b"{}").unwrap_err();
    assert!(err.to_string().contains("`json`"), "{err}");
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
    let RosMessage::PointStamped(p) = decode("cdr", "geometry_msgs/msg/PointStamped", &b).unwrap()
    else {
        panic!("wrong kind")
    };
    assert_eq!(
        p.header,
        Header {
            seq: 0,
            stamp_ns: 1_700_000_000_123_456_789,
            frame_id: "rig1".into()
        }
    );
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
    let RosMessage::CompressedImage(image) =
        decode("cdr", "sensor_msgs/msg/CompressedImage", &b).unwrap()
    else {
        panic!("wrong kind")
    };
    assert_eq!(image.header.stamp_ns, -2_999_999_995);
    assert_eq!(
        (
            image.header.frame_id.as_str(),
            image.format.as_str(),
            image.data.as_slice()
        ),
        ("", "png", &[9u8, 8, 7][..])
    );
    // Our writer encodes the same message little endian; it must round trip.
    let le = encode(
        Encoding::Ros2Cdr,
        &RosMessage::CompressedImage(image.clone()),
    )
    .unwrap();
    assert_eq!(
        decode("cdr", "sensor_msgs/msg/CompressedImage", &le).unwrap(),
        RosMessage::CompressedImage(image)
    );
}

#[test]
fn unsupported_cdr_encapsulation_is_reported() {
    let err = decode(
        "cdr",
        "geometry_msgs/msg/PointStamped",
        &[0x00, 0x07, 0, 0, 1, 2, 3],
    )
    .unwrap_err();
    assert!(err.to_string().contains("found 00 07"), "{err}");
    let err = decode("cdr", "geometry_msgs/msg/PointStamped", &[0x00]).unwrap_err();
    assert!(
        err.to_string()
            .contains("expected 4 bytes at offset 0, only 1 remain"),
        "{err}"
    );
}

#[test]
fn encode_rejects_values_the_wire_cannot_hold() {
    let mut cloud = PointCloud {
        header: Header {
            stamp_ns: -1,
            ..Header::default()
        },
        ..PointCloud::default()
    };
    let err = encode(Encoding::Ros1, &RosMessage::PointCloud2(cloud.clone())).unwrap_err();
    assert!(
        err.to_string().contains("uint32 seconds of ROS1 time"),
        "{err}"
    );
    assert!(
        encode(Encoding::Ros2Cdr, &RosMessage::PointCloud2(cloud.clone())).is_ok(),
        "CDR time is signed"
    );
    cloud.has_time = true;
    cloud.points.push(uavcast_log::Point {
        time_offset_ns: -5,
        ..Default::default()
    });
    let err = encode(Encoding::Ros2Cdr, &RosMessage::PointCloud2(cloud)).unwrap_err();
    assert!(
        err.to_string().contains("point 0 has time_offset_ns -5"),
        "{err}"
    );
}

#[test]
fn livox_points_become_a_cloud_with_absolute_time_offsets() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let mut livox = common::livox(&mut rng, 4, common::STAMP0_NS);
    livox.points[2].x = f32::NAN;
    let cloud = RosMessage::LivoxCustomMsg(livox.clone())
        .into_point_cloud()
        .unwrap();
    assert_eq!(cloud.points.len(), 3);
    let offsets: Vec<i64> = cloud.points.iter().map(|p| p.time_offset_ns).collect();
    assert_eq!(offsets, [5_000, 5_000 + 4_167, 5_000 + 3 * 4_167]);
    assert_eq!(
        cloud.points[1].intensity,
        f32::from(livox.points[1].reflectivity)
    );
    assert_eq!(
        cloud.points[1].stamp_ns(&cloud),
        common::STAMP0_NS + 5_000 + 4_167
    );
}

#[test]
fn livox_point_num_must_match_the_points() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(4);
    let livox = common::livox(&mut rng, 2, common::STAMP0_NS);
    let mut bytes = encode(Encoding::Ros1, &RosMessage::LivoxCustomMsg(livox)).unwrap();
    let at = 4 + 8 + 4 + "livox_frame".len() + 8; // seq, stamp, frame_id, timebase
    bytes[at] = 3;
    let err = decode("ros1", "livox_ros_driver/CustomMsg", &bytes).unwrap_err();
    assert!(
        err.to_string()
            .contains("says 3 points, but the points sequence holds 2"),
        "{err}"
    );
}
