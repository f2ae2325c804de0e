//! Interoperability with the official MCAP Python libraries
//! (`mcap`, `mcap-ros1-support`, `mcap-ros2-support`).
//!
//! * Files written by those libraries (tests/data/*_python.mcap, made by
//!   tests/interop/write_fixtures.py) decode here to the values the script wrote.
//! * Files written here decode with the official readers
//!   (tests/interop/read_with_official.py) to the values written. This part
//!   needs `python3` with those packages; without them it prints a loud skip
//!   notice, unless `UAVCAST_REQUIRE_INTEROP=1`, when it fails instead.

mod common;

use std::path::Path;
use std::process::Command;

use serde_json::Value;
use uavcast_log::{Compression, Encoding, LogReader, LogWriter, RosMessage, list_channels};

const T0_NS: i64 = 1_700_000_000_000_000_000;
const LOG0_NS: u64 = 1_700_000_000_000_000_000;

/// Checks a file written by write_fixtures.py against its formulas.
fn check_python_fixture(bytes: &[u8], encoding: Encoding) {
    let list = list_channels(std::io::Cursor::new(bytes)).unwrap();
    assert!(list.from_summary);
    for topic in ["/lidar/points", "/cam0/image/compressed", "/leica/position"] {
        let channel = list.find(topic).unwrap();
        assert_eq!(channel.message_count, Some(3), "{topic}");
        assert_eq!(channel.message_encoding, encoding.message_encoding());
        assert_eq!(channel.schema_encoding, encoding.schema_encoding());
    }
    let messages: Vec<_> = LogReader::new(bytes).collect::<Result<_, _>>().unwrap();
    assert_eq!(messages.len(), 9);
    for (n, raw) in messages.iter().enumerate() {
        let i = (n / 3) as i64;
        assert_eq!(
            raw.log_time_ns,
            LOG0_NS + i as u64 * 100_000_000 + (n % 3) as u64
        );
        let message = raw.decode().unwrap();
        let seq = if encoding == Encoding::Ros1 {
            i as u32
        } else {
            0
        };
        assert_eq!(message.header().seq, seq);
        match message {
            RosMessage::PointCloud2(cloud) => {
                assert_eq!(&*raw.topic, "/lidar/points");
                assert_eq!(
                    cloud.header.stamp_ns,
                    T0_NS + i * 1_000_000_000 + 500_000_000
                );
                assert_eq!(cloud.header.frame_id, "lidar");
                assert!(cloud.has_intensity && cloud.has_time);
                let ks: Vec<usize> = (0..8).filter(|&k| k != 3).collect();
                assert_eq!(cloud.points.len(), ks.len(), "the NaN point is skipped");
                for (p, k) in cloud.points.iter().zip(ks) {
                    let k32 = k as f32;
                    assert_eq!((p.x, p.y, p.z), (i as f32 + 0.5 * k32, -k32, 0.25 * k32));
                    assert_eq!(p.intensity, 10.0 * k32);
                    assert_eq!(p.time_offset_ns, 1000 * k as i64);
                }
            }
            RosMessage::CompressedImage(image) => {
                assert_eq!(&*raw.topic, "/cam0/image/compressed");
                assert_eq!(image.header.stamp_ns, T0_NS + i * 1_000_000_000);
                assert_eq!(
                    (image.header.frame_id.as_str(), image.format.as_str()),
                    ("cam0", "jpeg")
                );
                assert_eq!(image.data, (i as u8..i as u8 + 20).collect::<Vec<u8>>());
            }
            RosMessage::PointStamped(point) => {
                assert_eq!(&*raw.topic, "/leica/position");
                assert_eq!(
                    point.header.stamp_ns,
                    T0_NS + i * 1_000_000_000 + 250_000_000 + i
                );
                assert_eq!(point.header.frame_id, "leica");
                assert_eq!(
                    (point.point.x, point.point.y, point.point.z),
                    (1.5 * i as f64, -2.0, 3.25 + i as f64)
                );
            }
            other @ (RosMessage::LivoxCustomMsg(_)
            | RosMessage::Image(_)
            | RosMessage::CameraInfo(_)
            | RosMessage::PoseStamped(_)) => panic!("unexpected {:?}", other.kind()),
        }
    }
}

#[test]
fn reads_a_ros2_file_written_by_mcap_ros2_support() {
    check_python_fixture(include_bytes!("data/ros2_python.mcap"), Encoding::Ros2Cdr);
}

#[test]
fn reads_a_ros1_file_written_by_mcap_ros1_support() {
    check_python_fixture(include_bytes!("data/ros1_python.mcap"), Encoding::Ros1);
}

fn official_readers_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap, mcap_ros1, mcap_ros2"])
        .output()
        .is_ok_and(|out| out.status.success());
    if !ok {
        let notice = "SKIPPED: official-reader interop needs python3 with `pip install mcap mcap-ros1-support mcap-ros2-support`";
        assert!(
            std::env::var("UAVCAST_REQUIRE_INTEROP").as_deref() != Ok("1"),
            "{notice}"
        );
        // Straight to the stderr handle: libtest captures `eprintln!`, and a
        // skipped acceptance check must be seen.
        let bar = "!".repeat(notice.len());
        let _ = std::io::Write::write_all(
            &mut std::io::stderr(),
            format!("\n{bar}\n{notice}\n{bar}\n").as_bytes(),
        );
    }
    ok
}

fn f(value: &Value) -> f64 {
    value
        .as_f64()
        .unwrap_or_else(|| panic!("not a number: {value}"))
}

/// serde_json's default float parsing may be one ulp off Python's shortest
/// repr; compare within that.
fn assert_close(got: &Value, want: &[f64]) {
    let got = got
        .as_array()
        .unwrap_or_else(|| panic!("not an array: {got}"));
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        let g = f(g);
        assert!((g - w).abs() <= w.abs() * 4.0 * f64::EPSILON, "{g} vs {w}");
    }
}

fn i(value: &Value) -> i64 {
    value
        .as_i64()
        .unwrap_or_else(|| panic!("not an integer: {value}"))
}

/// Compares the official reader's view of one message with what was written.
fn check_summary(got: &Value, written: &RosMessage) {
    assert_eq!(i(&got["stamp_ns"]), written.stamp_ns());
    assert_eq!(got["frame_id"], written.header().frame_id.as_str());
    match written {
        RosMessage::PointCloud2(cloud) => {
            let points = got["points"].as_array().unwrap();
            assert_eq!(points.len(), cloud.points.len());
            for (g, p) in points.iter().zip(&cloud.points) {
                assert_eq!(
                    (f(&g["x"]) as f32, f(&g["y"]) as f32, f(&g["z"]) as f32),
                    (p.x, p.y, p.z)
                );
                if cloud.has_intensity {
                    assert_eq!(f(&g["intensity"]) as f32, p.intensity);
                }
                if cloud.has_time {
                    assert_eq!(i(&g["t"]), p.time_offset_ns);
                }
            }
        }
        RosMessage::LivoxCustomMsg(livox) => {
            assert_eq!(got["timebase"].as_u64(), Some(livox.timebase_ns));
            assert_eq!(got["point_num"].as_u64(), Some(livox.points.len() as u64));
            assert_eq!(i(&got["lidar_id"]), i64::from(livox.lidar_id));
            let points = got["points"].as_array().unwrap();
            for (g, p) in points.iter().zip(&livox.points) {
                assert_eq!(i(&g[0]), i64::from(p.offset_time_ns));
                assert_eq!(
                    (f(&g[1]) as f32, f(&g[2]) as f32, f(&g[3]) as f32),
                    (p.x, p.y, p.z)
                );
                assert_eq!(
                    (i(&g[4]), i(&g[5]), i(&g[6])),
                    (p.reflectivity.into(), p.tag.into(), p.line.into())
                );
            }
        }
        RosMessage::CompressedImage(image) => {
            assert_eq!(got["format"], image.format.as_str());
            assert_eq!(got["data"], serde_json::json!(image.data));
        }
        RosMessage::Image(image) => {
            assert_eq!(
                got["size"],
                serde_json::json!([image.width, image.height, image.step])
            );
            assert_eq!(got["encoding"], image.encoding.as_str());
            assert_eq!(got["data"], serde_json::json!(image.data));
        }
        RosMessage::CameraInfo(info) => {
            assert_close(&got["k"], &info.k);
            assert_close(&got["d"], &info.d);
            assert_close(&got["p"], &info.p);
            let r = &info.roi;
            assert_eq!(
                got["roi"],
                serde_json::json!([r.x_offset, r.y_offset, r.height, r.width, r.do_rectify])
            );
        }
        RosMessage::PointStamped(point) => {
            assert_close(&got["point"], point.point.coords.as_slice());
        }
        RosMessage::PoseStamped(pose) => {
            let (p, q) = (&pose.pose.position, &pose.pose.orientation);
            assert_close(&got["pose"], &[p.x, p.y, p.z, q.i, q.j, q.k, q.w]);
        }
    }
}

#[test]
fn official_readers_decode_files_written_here() {
    if !official_readers_available() {
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_with_official.py");
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (Encoding::Ros2Cdr, Compression::Zstd),
        (Encoding::Ros1, Compression::Lz4),
        (Encoding::Ros2Cdr, Compression::None),
    ];
    for (encoding, compression) in cases {
        let path = dir
            .path()
            .join(format!("{encoding:?}-{compression:?}.mcap"));
        let mut written = Vec::new();
        let mut writer = LogWriter::with_compression(
            std::fs::File::create(&path).unwrap(),
            encoding,
            compression,
        )
        .unwrap();
        for round in 0..2u64 {
            for (n, message) in common::every_kind(round).into_iter().enumerate() {
                let topic = format!("/{}/{n}", message.kind().short_name());
                let log_time = 1_000 * round + n as u64;
                writer.write(&topic, log_time, &message).unwrap();
                written.push((topic, log_time, message));
            }
        }
        writer.finish().unwrap();

        let out = Command::new("python3")
            .arg(&script)
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{encoding:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(summary["profile"], encoding.profile());
        let channels = summary["channels"].as_array().unwrap();
        assert_eq!(channels.len(), written.len() / 2);
        for channel in channels {
            let (_, _, message) = written
                .iter()
                .find(|(t, _, _)| channel["topic"] == t.as_str())
                .unwrap();
            assert_eq!(channel["schema"], message.kind().schema_name(encoding));
            assert_eq!(channel["schema_encoding"], encoding.schema_encoding());
            assert_eq!(channel["message_encoding"], encoding.message_encoding());
            assert_eq!(channel["count"], 2);
        }
        let messages = summary["messages"].as_array().unwrap();
        assert_eq!(messages.len(), written.len(), "{encoding:?}");
        for (got, (topic, log_time, message)) in messages.iter().zip(&written) {
            assert_eq!(
                (got["topic"].as_str(), got["log_time"].as_u64()),
                (Some(topic.as_str()), Some(*log_time))
            );
            check_summary(got, message);
        }
    }
}
