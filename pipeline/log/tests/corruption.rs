//! A seeded corpus of damaged input: truncations, bit flips and overwritten
//! length fields, over encoded messages and over whole MCAP files. Nothing
//! may panic (a panic fails the test), every iteration must end, and what is
//! delivered must be what was written.

mod common;

use std::io::Cursor;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_log::{
    Encoding, LogReader, MessageKind, RosMessage, decode_kind, encode, list_channels,
};

/// Damages `bytes` in one of several ways that real corruption (and an
/// adversary) produces.
fn mutate(rng: &mut ChaCha8Rng, bytes: &mut [u8]) {
    if bytes.is_empty() {
        return;
    }
    match rng.gen_range(0..4) {
        0 => {
            let at = rng.gen_range(0..bytes.len());
            bytes[at] ^= 1 << rng.gen_range(0..8);
        }
        1 => {
            for _ in 0..rng.gen_range(2..8) {
                let at = rng.gen_range(0..bytes.len());
                bytes[at] = rng.r#gen();
            }
        }
        _ => {
            // An overwritten length: huge, negative-looking or off by a little.
            let at = rng.gen_range(0..bytes.len());
            let value: u32 = match rng.gen_range(0..4) {
                0 => u32::MAX,
                1 => 0x7FFF_FFFF,
                2 => rng.gen_range(0..4096),
                _ => rng.r#gen(),
            };
            for (i, b) in value.to_le_bytes().iter().enumerate() {
                if let Some(slot) = bytes.get_mut(at + i) {
                    *slot = *b;
                }
            }
        }
    }
}

#[test]
fn damaged_messages_never_panic_and_prefixes_always_fail() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut slowest = Duration::ZERO;
    let mut decoded_ok = 0usize;
    for seed in 0..3 {
        for message in common::every_kind(seed) {
            for encoding in [Encoding::Ros1, Encoding::Ros2Cdr] {
                let bytes = encode(encoding, &message).unwrap();
                for len in 0..bytes.len() {
                    let result = decode_kind(encoding, message.kind(), &bytes[..len]);
                    assert!(
                        result.is_err(),
                        "{:?} {encoding:?}: a {len}-byte prefix decoded",
                        message.kind()
                    );
                }
                for _ in 0..400 {
                    let mut damaged = bytes.clone();
                    mutate(&mut rng, &mut damaged);
                    if rng.gen_bool(0.3) {
                        damaged.truncate(rng.gen_range(0..=damaged.len()));
                    }
                    // Decode as every type, in both encodings: type confusion too.
                    for kind in MessageKind::ALL {
                        for as_encoding in [Encoding::Ros1, Encoding::Ros2Cdr] {
                            let start = Instant::now();
                            let result = decode_kind(as_encoding, kind, &damaged);
                            slowest = slowest.max(start.elapsed());
                            if let Ok(decoded) = result {
                                decoded_ok += 1;
                                let _ = encode(as_encoding, &decoded);
                                let _ = exercise(decoded);
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        decoded_ok > 0,
        "some damage (e.g. in point data) still decodes"
    );
    // A decode takes microseconds; a damaged length must not turn it into a
    // long loop (height 4e9 × width 0 once did).
    assert!(
        slowest < Duration::from_millis(200),
        "slowest decode: {slowest:?}"
    );
}

/// Runs the conversions a consumer would on a decoded (possibly garbage) message.
fn exercise(message: RosMessage) -> usize {
    match message {
        RosMessage::Image(image) => usize::from(image.to_dynamic_image().is_ok()),
        RosMessage::CompressedImage(image) => usize::from(image.to_dynamic_image().is_ok()),
        RosMessage::PoseStamped(pose) => usize::from(pose.pose.to_isometry().is_some()),
        cloud @ (RosMessage::PointCloud2(_) | RosMessage::LivoxCustomMsg(_)) => cloud
            .into_point_cloud()
            .map_or(0, |cloud| cloud.points.len()),
        RosMessage::CameraInfo(info) => info.d.len(),
        RosMessage::PointStamped(point) => {
            usize::from(point.point.coords.iter().all(|c| c.is_finite()))
        }
    }
}

/// A log with small chunks (4 KiB), so damage lands in many kinds of record.
fn corpus_file(
    encoding: Encoding,
    compression: Option<mcap::Compression>,
    seed: u64,
) -> (Vec<u8>, Vec<mcap::Message<'static>>) {
    let mut writer = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(4096))
        .profile(encoding.profile())
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut channels = std::collections::HashMap::new();
    for round in 0..6u64 {
        for (i, message) in common::every_kind(seed * 100 + round)
            .into_iter()
            .enumerate()
        {
            let kind = message.kind();
            let channel = *channels.entry(i).or_insert_with(|| {
                let schema = writer
                    .add_schema(
                        kind.schema_name(encoding),
                        encoding.schema_encoding(),
                        kind.schema_text(encoding).as_bytes(),
                    )
                    .unwrap();
                writer
                    .add_channel(
                        schema,
                        &format!("/topic/{i}"),
                        encoding.message_encoding(),
                        &Default::default(),
                    )
                    .unwrap()
            });
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: 0,
                log_time: round * 100 + i as u64,
                publish_time: 0,
            };
            writer
                .write_to_known_channel(&header, &encode(encoding, &message).unwrap())
                .unwrap();
        }
    }
    writer.finish().unwrap();
    let bytes = writer.into_inner().into_inner();
    let originals = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap();
    let originals = originals
        .into_iter()
        .map(|m| mcap::Message {
            data: m.data.into_owned().into(),
            ..m
        })
        .collect();
    (bytes, originals)
}

/// File offset of the DataEnd record.
fn data_end_offset(bytes: &[u8]) -> usize {
    let mut pos = 8;
    loop {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if bytes[pos] == 0x0F {
            return pos;
        }
        pos += 9 + len;
    }
}

/// Reads `bytes` fully; checks that at most one error is yielded, last, and
/// that the messages before it are the file's first messages, unaltered.
fn check_read(bytes: &[u8], originals: &[mcap::Message<'static>], context: &str) -> (usize, bool) {
    let start = Instant::now();
    let items: Vec<_> = LogReader::new(bytes).collect();
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(2),
        "{context}: reading took {took:?}"
    );
    let errors = items.iter().filter(|item| item.is_err()).count();
    assert!(errors <= 1, "{context}: {errors} errors");
    if errors == 1 {
        assert!(
            items.last().unwrap().is_err(),
            "{context}: the error is not last"
        );
    }
    let good: Vec<_> = items.into_iter().filter_map(Result::ok).collect();
    assert!(
        good.len() <= originals.len(),
        "{context}: more messages than written"
    );
    for (index, (got, want)) in good.iter().zip(originals).enumerate() {
        assert_eq!(
            (got.log_time_ns, &*got.topic),
            (want.log_time, want.channel.topic.as_str()),
            "{context}"
        );
        assert!(
            got.data == *want.data,
            "{context}: the payload of message {index} was altered"
        );
        let _ = got.decode().map(exercise);
    }
    let _ = list_channels(Cursor::new(bytes)).map(|list| list.channels.len());
    (good.len(), errors == 1)
}

#[test]
fn damaged_mcap_files_never_panic_and_deliver_only_good_messages() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xfeed);
    let compressions = [
        None,
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
    ];
    let mut corpus: Vec<(String, Vec<u8>, Vec<mcap::Message<'static>>)> =
        [Encoding::Ros2Cdr, Encoding::Ros1]
            .into_iter()
            .flat_map(|e| compressions.map(|c| (e, c)))
            .enumerate()
            .map(|(seed, (encoding, compression))| {
                let (bytes, originals) = corpus_file(encoding, compression, seed as u64);
                (format!("{encoding:?} {compression:?}"), bytes, originals)
            })
            .collect();
    // The files the official Python writers made (one chunk each).
    for (name, bytes) in [
        ("python ros2", &include_bytes!("data/ros2_python.mcap")[..]),
        ("python ros1", &include_bytes!("data/ros1_python.mcap")[..]),
    ] {
        let originals = mcap::MessageStream::new(bytes)
            .unwrap()
            .collect::<Result<Vec<_>, _>>()
            .unwrap();
        let originals = originals
            .into_iter()
            .map(|m| mcap::Message {
                data: m.data.into_owned().into(),
                ..m
            })
            .collect();
        corpus.push((name.to_owned(), bytes.to_vec(), originals));
    }
    for (context, bytes, originals) in corpus {
        assert_eq!(
            check_read(&bytes, &originals, &context),
            (originals.len(), false)
        );
        let data_end = data_end_offset(&bytes);
        let has_data_crc = bytes[data_end + 9..data_end + 13] != [0; 4];
        assert_eq!(has_data_crc, !context.starts_with("python"));

        let mut partial = 0;
        for _ in 0..150 {
            let cut = rng.gen_range(0..data_end);
            let (good, failed) = check_read(
                &bytes[..cut],
                &originals,
                &format!("{context}, cut at {cut}"),
            );
            assert!(failed, "{context}: cut at {cut} went unreported");
            partial += usize::from(good > 0 && good < originals.len());
        }
        if !context.starts_with("python") {
            assert!(
                partial > 50,
                "{context}: cuts mostly keep a prefix ({partial})"
            );
        }

        for _ in 0..300 {
            let mut damaged = bytes.clone();
            let at = rng.gen_range(0..damaged.len());
            mutate(&mut rng, &mut damaged[at..]);
            let first_change = damaged.iter().zip(&bytes).position(|(a, b)| a != b);
            let (_, failed) = check_read(
                &damaged,
                &originals,
                &format!("{context}, damaged from {at}"),
            );
            // Detectable only with a data-section CRC (the Python writers leave it 0).
            if has_data_crc && first_change.is_some_and(|change| change < data_end) {
                assert!(
                    failed,
                    "{context}: damage at {first_change:?} in the data section went unreported"
                );
            }
        }
    }
}
