//! MCAP scan throughput on a synthetic rig log.
//!
//! ```text
//! cargo bench -p uavcast-log --bench scan -- [--mb 100] [--compression zstd|lz4|none] [--ros1]
//! ```
//!
//! Writes a log of about `--mb` megabytes to a temporary file — 10 Hz
//! PointCloud2 (24k points: x, y, z, intensity, t), 10 Hz Livox CustomMsg
//! (10k points), 30 Hz CompressedImage (100 kB), 50 Hz PointStamped — then
//! times, from the file (warm page cache), a raw scan (every message
//! framed and copied out), a scan plus decode to `RosMessage`, and a scan
//! filtered to the ground-truth topic. It prints MB/s of file and the peak
//! resident memory of each scan (Linux `VmHWM`, reset between scans), which
//! shows that memory does not grow with the file.

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::time::Instant;

use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_log::{
    CompressedImage, Compression, Encoding, Header, LivoxCustomMsg, LivoxPoint, LogError,
    LogReader, LogWriter, Point, PointCloud, PointStamped, RosMessage,
};

struct Args {
    megabytes: u64,
    compression: Compression,
    encoding: Encoding,
}

fn parse_args() -> Args {
    let mut args = Args {
        megabytes: 100,
        compression: Compression::Zstd,
        encoding: Encoding::Ros2Cdr,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        match arg.as_str() {
            "--mb" => args.megabytes = it.next().and_then(|v| v.parse().ok()).expect("--mb N"),
            "--compression" => {
                args.compression = match it.next().as_deref() {
                    Some("zstd") => Compression::Zstd,
                    Some("lz4") => Compression::Lz4,
                    Some("none") => Compression::None,
                    other => panic!("--compression zstd|lz4|none, not {other:?}"),
                }
            }
            "--ros1" => args.encoding = Encoding::Ros1,
            _ => {} // `cargo bench` passes `--bench`
        }
    }
    args
}

fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        seq: 0,
        stamp_ns,
        frame_id: frame_id.to_owned(),
    }
}

/// Writes the synthetic log; returns (messages, payload bytes).
fn write_log(file: &mut File, args: &Args) -> Result<(u64, u64), LogError> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut writer =
        LogWriter::with_compression(BufWriter::new(&mut *file), args.encoding, args.compression)?;
    let (mut messages, mut payload) = (0u64, 0u64);
    let target = args.megabytes * 1_000_000;
    let t0 = 1_700_000_000_000_000_000i64;
    let mut tick = 0i64; // 10 ms ticks
    while payload < target {
        let stamp = t0 + tick * 10_000_000;
        let mut out: Vec<(&str, RosMessage)> = Vec::new();
        if tick % 2 == 0 {
            out.push((
                "/leica/position",
                RosMessage::PointStamped(PointStamped {
                    header: header(stamp, "rig"),
                    point: Point3::new(rng.r#gen(), rng.r#gen(), rng.r#gen()),
                }),
            ));
        }
        if tick % 3 == 0 {
            let data: Vec<u8> = (0..100_000).map(|_| rng.r#gen()).collect();
            out.push((
                "/cam0/image/compressed",
                RosMessage::CompressedImage(CompressedImage {
                    header: header(stamp, "cam0"),
                    format: "jpeg".into(),
                    data,
                }),
            ));
        }
        if tick % 10 == 0 {
            let points = (0..24_000)
                .map(|i| Point {
                    x: rng.gen_range(-80.0..80.0),
                    y: rng.gen_range(-80.0..80.0),
                    z: rng.gen_range(-3.0..30.0),
                    intensity: rng.gen_range(0.0..255.0f32).round(),
                    time_offset_ns: i * 4_166,
                })
                .collect();
            out.push((
                "/os1/points",
                RosMessage::PointCloud2(PointCloud {
                    header: header(stamp, "os1"),
                    points,
                    has_intensity: true,
                    has_time: true,
                }),
            ));
        }
        if tick % 10 == 5 {
            let points = (0..10_000)
                .map(|i| LivoxPoint {
                    offset_time_ns: i * 10_000,
                    x: rng.gen_range(1.0..200.0),
                    y: rng.gen_range(-40.0..40.0),
                    z: rng.gen_range(-10.0..10.0),
                    reflectivity: rng.r#gen(),
                    tag: 0x10,
                    line: (i % 6) as u8,
                })
                .collect();
            out.push((
                "/livox/avia",
                RosMessage::LivoxCustomMsg(LivoxCustomMsg {
                    header: header(stamp, "avia"),
                    timebase_ns: stamp as u64,
                    lidar_id: 1,
                    rsvd: [0; 3],
                    points,
                }),
            ));
        }
        for (topic, message) in out {
            payload += uavcast_log::encode(args.encoding, &message)?.len() as u64;
            writer.write(topic, (stamp + 2_000_000) as u64, &message)?;
            messages += 1;
        }
        tick += 1;
    }
    writer
        .finish()?
        .flush()
        .map_err(|source| LogError::Io { offset: 0, source })?;
    Ok((messages, payload))
}

/// Peak resident set size in kB since the last reset (Linux only).
fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn scan(
    name: &str,
    file: &mut File,
    file_mb: f64,
    body: impl FnOnce(LogReader<&mut File>) -> Result<u64, LogError>,
) {
    file.rewind().expect("rewind");
    reset_peak_rss();
    let start = Instant::now();
    let count = body(LogReader::new(&mut *file)).expect("scan");
    let seconds = start.elapsed().as_secs_f64();
    let rss = peak_rss_kb().map_or("?".to_owned(), |kb| format!("{:.1} MB", kb as f64 / 1000.0));
    println!(
        "{name:<28} {count:>7} msgs  {seconds:>7.3} s  {:>8.1} MB/s of file  peak RSS {rss}",
        file_mb / seconds
    );
}

fn main() -> Result<(), LogError> {
    let args = parse_args();
    let mut file = tempfile::tempfile().map_err(|source| LogError::Io { offset: 0, source })?;
    let start = Instant::now();
    let (messages, payload) = write_log(&mut file, &args)?;
    let write_s = start.elapsed().as_secs_f64();
    let file_bytes = file
        .metadata()
        .map_err(|source| LogError::Io { offset: 0, source })?
        .len();
    let file_mb = file_bytes as f64 / 1e6;
    println!(
        "wrote {messages} messages, {:.1} MB payload, {file_mb:.1} MB file ({:?}, {:?}) in {write_s:.2} s ({:.1} MB/s of payload)",
        payload as f64 / 1e6,
        args.encoding,
        args.compression,
        payload as f64 / 1e6 / write_s
    );

    scan("raw scan", &mut file, file_mb, |reader| {
        let (mut count, mut bytes) = (0u64, 0u64);
        for message in reader {
            bytes += message?.data.len() as u64;
            count += 1;
        }
        std::hint::black_box(bytes);
        Ok(count)
    });
    scan("scan + decode", &mut file, file_mb, |reader| {
        let mut points = 0usize;
        let mut count = 0;
        for message in reader {
            match message?.decode()? {
                RosMessage::PointCloud2(cloud) => points += cloud.points.len(),
                RosMessage::LivoxCustomMsg(livox) => points += livox.points.len(),
                RosMessage::CompressedImage(_)
                | RosMessage::Image(_)
                | RosMessage::CameraInfo(_)
                | RosMessage::PointStamped(_)
                | RosMessage::PoseStamped(_) => {}
            }
            count += 1;
        }
        assert!(points > 0);
        Ok(count)
    });
    scan("scan, ground truth only", &mut file, file_mb, |reader| {
        let mut count = 0;
        for message in reader.with_topics(["/leica/position"]) {
            message?.decode()?;
            count += 1;
        }
        Ok(count)
    });
    Ok(())
}
