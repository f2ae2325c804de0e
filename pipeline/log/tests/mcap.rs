//! MCAP files: round trips for every compression and encoding, topic
//! filtering, channel listing, truncation and corruption behaviour, and
//! per-topic stamp ordering.

mod common;

use common::{big_clouds, fix_at, write_log};

use std::io::Cursor;

use nalgebra::Point3;
use uavcast_log::{
    Compression, Encoding, Header, LogError, LogReader, LogWriter, PointStamped, RosMessage,
    list_channels,
};

/// (topic, log_time_ns, message) for a small rig: a cloud topic, a Livox
/// topic, a camera and ground truth, interleaved.
fn rig_messages(count: usize) -> Vec<(&'static str, u64, RosMessage)> {
    let mut out = Vec::new();
    for i in 0..count {
        for (j, message) in common::every_kind(i as u64).into_iter().enumerate() {
            let topic = match message.kind() {
                uavcast_log::MessageKind::PointCloud2 => ["/lidar/a", "/lidar/b", "/radar"][j % 3],
                uavcast_log::MessageKind::LivoxCustomMsg => "/livox/avia",
                uavcast_log::MessageKind::CompressedImage => "/cam0/image/compressed",
                uavcast_log::MessageKind::Image => "/cam0/image_raw",
                uavcast_log::MessageKind::CameraInfo => "/cam0/camera_info",
                uavcast_log::MessageKind::PointStamped => "/leica/position",
                uavcast_log::MessageKind::PoseStamped => "/leica/pose",
            };
            out.push((topic, 1_000_000 * i as u64 + j as u64, message));
        }
    }
    out
}

fn expected(message: &RosMessage, encoding: Encoding) -> RosMessage {
    match encoding {
        Encoding::Ros1 => message.clone(),
        Encoding::Ros2Cdr => common::without_seq(message.clone()),
    }
}

#[test]
fn round_trip_every_compression_and_encoding() {
    let messages = rig_messages(30);
    for encoding in [Encoding::Ros2Cdr, Encoding::Ros1] {
        for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
            let bytes = write_log(&messages, encoding, compression);
            let read: Vec<_> = LogReader::new(bytes.as_slice())
                .collect::<Result<_, _>>()
                .unwrap();
            assert_eq!(read.len(), messages.len(), "{encoding:?} {compression:?}");
            for (got, (topic, log_time, message)) in read.iter().zip(&messages) {
                assert_eq!(
                    (&*got.topic, got.log_time_ns, got.publish_time_ns),
                    (*topic, *log_time, *log_time)
                );
                assert_eq!(&*got.message_encoding, encoding.message_encoding());
                assert_eq!(&*got.schema_name, message.kind().schema_name(encoding));
                assert_eq!(got.decode().unwrap(), expected(message, encoding));
            }

            let list = list_channels(Cursor::new(&bytes)).unwrap();
            assert!(list.from_summary && list.damage.is_none());
            assert_eq!(list.channels.len(), 9);
            let lidar = list.find("/lidar/a").unwrap();
            assert_eq!(
                lidar.schema_name,
                uavcast_log::MessageKind::PointCloud2.schema_name(encoding)
            );
            assert_eq!(lidar.schema_encoding, encoding.schema_encoding());
            assert_eq!(lidar.message_count, Some(30));
            assert_eq!(list.missing(["/lidar/a", "/nope"]), ["/nope"]);
        }
    }
}

#[test]
fn topic_filter_yields_only_wanted_topics_in_order() {
    let messages = rig_messages(20);
    let bytes = write_log(&messages, Encoding::Ros2Cdr, Compression::Zstd);
    let wanted = ["/leica/position", "/livox/avia"];
    let got: Vec<_> = LogReader::new(bytes.as_slice())
        .with_topics(wanted)
        .map(Result::unwrap)
        .collect();
    let want: Vec<_> = messages
        .iter()
        .filter(|(t, _, _)| wanted.contains(t))
        .collect();
    assert_eq!(got.len(), want.len());
    for (g, (topic, log_time, _)) in got.iter().zip(want) {
        assert_eq!((&*g.topic, g.log_time_ns), (*topic, *log_time));
    }
    assert_eq!(
        LogReader::new(bytes.as_slice())
            .with_topics(["/absent"])
            .count(),
        0
    );
}

/// Small files with one message per chunk, so truncation loses little.
fn fixes(count: usize) -> Vec<(&'static str, u64, RosMessage)> {
    (0..count)
        .map(|i| {
            let fix = PointStamped {
                header: Header {
                    seq: i as u32,
                    stamp_ns: 1_000 + i as i64,
                    frame_id: "rig".into(),
                },
                point: Point3::new(i as f64, 0.0, 0.0),
            };
            ("/fix", i as u64, RosMessage::PointStamped(fix))
        })
        .collect()
}

#[test]
fn truncated_file_yields_good_messages_then_one_error() {
    let messages = big_clouds(40, |i| common::STAMP0_NS + i as i64);
    for compression in [Compression::Zstd, Compression::None] {
        let bytes = write_log(&messages, Encoding::Ros2Cdr, compression);
        let cut = &bytes[..bytes.len() * 3 / 5];
        let items: Vec<_> = LogReader::new(cut).collect();
        let (last, good) = items.split_last().unwrap();
        let err = last.as_ref().unwrap_err();
        assert!(matches!(err, LogError::McapTruncated { .. }), "{err}");
        assert!(
            err.to_string()
                .contains(&format!("the input ended after {} bytes", cut.len())),
            "{err}"
        );
        assert!(!good.is_empty(), "messages before the damage are delivered");
        for (got, (topic, log_time, message)) in good.iter().zip(&messages) {
            let got = got.as_ref().unwrap();
            assert_eq!((&*got.topic, got.log_time_ns), (*topic, *log_time));
            assert_eq!(got.decode().unwrap(), expected(message, Encoding::Ros2Cdr));
        }

        // No summary: the channels come from a scan, which reports the damage.
        let list = list_channels(Cursor::new(cut)).unwrap();
        assert!(!list.from_summary);
        assert!(matches!(list.damage, Some(LogError::McapTruncated { .. })));
        assert!(list.find("/lidar/a").is_some());
        let counted: u64 = list.channels.iter().map(|c| c.message_count.unwrap()).sum();
        assert!(counted >= good.len() as u64);
    }
}

/// End offsets of the top-level Message records of an unchunked file.
fn message_ends(bytes: &[u8]) -> Vec<u64> {
    let mut ends = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let opcode = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if opcode == 0x05 {
            ends.push((pos + 9 + len) as u64);
        }
        if opcode == 0x0F {
            break;
        }
        pos += 9 + len;
    }
    ends
}

#[test]
fn truncation_inside_unchunked_stream_keeps_every_whole_message() {
    // Written with mcap directly, unchunked, so every message is its own
    // top-level record: a cut loses only the message it falls in.
    let encoding = Encoding::Ros1;
    let messages = fixes(50);
    let mut w = mcap::WriteOptions::new()
        .use_chunks(false)
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let kind = uavcast_log::MessageKind::PointStamped;
    let schema = w
        .add_schema(
            kind.schema_name(encoding),
            "ros1msg",
            kind.schema_text(encoding).as_bytes(),
        )
        .unwrap();
    let channel = w
        .add_channel(schema, "/fix", "ros1", &Default::default())
        .unwrap();
    for (_, log_time, message) in &messages {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: *log_time,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, &uavcast_log::encode(encoding, message).unwrap())
            .unwrap();
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let ends = message_ends(&bytes);
    assert_eq!(ends.len(), 50);
    assert_eq!(
        LogReader::new(bytes.as_slice())
            .filter(Result::is_ok)
            .count(),
        50
    );
    for cut_at in [ends[10] - 3, ends[10], ends[30] + 5] {
        let items: Vec<_> = LogReader::new(&bytes[..cut_at as usize]).collect();
        let whole = ends.iter().filter(|&&end| end <= cut_at).count();
        assert_eq!(items.len(), whole + 1, "cut at {cut_at}");
        for (item, (_, _, message)) in items.iter().zip(&messages).take(whole) {
            assert_eq!(&item.as_ref().unwrap().decode().unwrap(), message);
        }
        let err = items[whole].as_ref().unwrap_err();
        assert!(matches!(err, LogError::McapTruncated { .. }), "{err}");
    }
}

#[test]
fn corrupt_chunk_is_reported_with_its_file_offset() {
    let messages = rig_messages(10);
    let mut bytes = write_log(&messages, Encoding::Ros2Cdr, Compression::None);
    // The first chunk starts after the magic and the Header record.
    let header_len = u64::from_le_bytes(bytes[9..17].try_into().unwrap()) as usize;
    let chunk_at = 8 + 9 + header_len;
    assert_eq!(bytes[chunk_at], 0x06, "a Chunk record");
    let flip = chunk_at + 200;
    bytes[flip] ^= 0x40;
    let items: Vec<_> = LogReader::new(bytes.as_slice()).collect();
    let err = items.last().unwrap().as_ref().unwrap_err();
    assert!(
        err.to_string().starts_with(&format!(
            "MCAP Chunk record at file offset {chunk_at}: chunk CRC mismatch"
        )),
        "{err}"
    );
    assert_eq!(
        items.len(),
        1,
        "nothing from the damaged first chunk is delivered"
    );
}

#[test]
fn not_an_mcap_file() {
    let items: Vec<_> = LogReader::new(&b"#ROSBAG V2.0\nrest of a ROS1 bag"[..]).collect();
    assert_eq!(items.len(), 1);
    let err = items[0].as_ref().unwrap_err();
    assert_eq!(
        err.to_string(),
        "MCAP error at file offset 0: Bad magic number"
    );
    let items: Vec<_> = LogReader::new(&b""[..]).collect();
    assert!(
        matches!(
            items[..],
            [Err(LogError::McapTruncated {
                offset: 0,
                file_len: 0
            })]
        ),
        "{items:?}"
    );
}

#[test]
fn record_size_limit_is_enforced() {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
    let big = RosMessage::PointCloud2(common::cloud(&mut rng, 20_000, true, true, 5));
    let bytes = write_log(&[("/lidar", 1, big)], Encoding::Ros2Cdr, Compression::Zstd);
    assert!(LogReader::new(bytes.as_slice()).next().unwrap().is_ok());
    let items: Vec<_> = LogReader::new(bytes.as_slice())
        .with_max_record_bytes(64 << 10)
        .collect();
    let err = items.last().unwrap().as_ref().unwrap_err();
    assert!(
        err.to_string()
            .starts_with("MCAP Chunk record at file offset"),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("exceeds the record size limit of 65536 bytes"),
        "{err}"
    );
}

#[test]
fn writer_refuses_a_second_type_on_a_topic() {
    let mut writer = LogWriter::new(Cursor::new(Vec::new()), Encoding::Ros2Cdr).unwrap();
    writer.write("/x", 0, &fix_at(0)).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
    let cloud = RosMessage::PointCloud2(common::cloud(&mut rng, 3, false, false, 0));
    let err = writer.write("/x", 1, &cloud).unwrap_err();
    assert_eq!(
        err.to_string(),
        "topic `/x` was registered for geometry_msgs/msg/PointStamped, cannot write sensor_msgs/msg/PointCloud2 to it"
    );
}

#[test]
fn streams_from_a_file_through_std_io() {
    let messages = rig_messages(5);
    let bytes = write_log(&messages, Encoding::Ros2Cdr, Compression::Lz4);
    let mut file = tempfile::tempfile().unwrap();
    std::io::Write::write_all(&mut file, &bytes).unwrap();
    std::io::Seek::rewind(&mut file).unwrap();
    let mut reader = LogReader::new(file);
    assert_eq!(
        reader.by_ref().filter(Result::is_ok).count(),
        messages.len()
    );
    assert!(
        reader.bytes_read() <= bytes.len() as u64,
        "stops at DataEnd, before the summary"
    );
}

#[test]
fn writing_is_deterministic() {
    let messages = rig_messages(10);
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let a = write_log(&messages, Encoding::Ros2Cdr, compression);
        let b = write_log(&messages, Encoding::Ros2Cdr, compression);
        assert!(
            a == b,
            "{compression:?}: two writes of the same messages differ"
        );
    }
}
