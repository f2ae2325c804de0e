//! Load generator: streams synthetic JPEG frames on N concurrent streams at a
//! fixed rate and prints throughput and latency percentiles.
//!
//! ```sh
//! # against an in-process server running the BrightestBlob *test double*:
//! cargo run --release -p uavcast-server --example loadgen -- --streams 4 --fps 15 --seconds 10
//! # against a running server (any estimator):
//! cargo run --release -p uavcast-server --example loadgen -- --url http://127.0.0.1:8080 --api-key $KEY
//! ```
//!
//! Latency is client-side, from sending a frame to receiving its estimate;
//! `server` is the estimate's own `processing_ms` (decode + estimate).
//! Each stream sends its next frame when the previous answer arrived and
//! its tick came, so an overloaded server shows as a lower achieved rate.

use std::io::Cursor;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use serde_json::{Value, json};
use tokio_stream::StreamExt;
use uavcast_proto::v1 as pb;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Transport {
    Rest,
    Grpc,
}

#[derive(Parser, Debug)]
struct Args {
    /// Concurrent streams.
    #[arg(long, default_value_t = 1)]
    streams: usize,
    /// Frames per second per stream.
    #[arg(long, default_value_t = 15.0)]
    fps: f64,
    /// Duration of the run.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Frame size (the camera is registered with it).
    #[arg(long, default_value_t = 1280)]
    width: u32,
    #[arg(long, default_value_t = 720)]
    height: u32,
    #[arg(long, value_enum, default_value = "rest")]
    transport: Transport,
    /// A running server; without it an in-process server with the
    /// BrightestBlob test double is started.
    #[arg(long)]
    url: Option<String>,
    /// API key (role client) for `--url`.
    #[arg(long, env = "UAVCAST_API_KEY")]
    api_key: Option<String>,
}

fn frames(w: u32, h: u32, n: u32) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            let mut img = image::GrayImage::from_pixel(w, h, image::Luma([20]));
            let (cx, cy) = (w / 4 + i * w / (2 * n), h / 2);
            for y in cy - 4..cy + 4 {
                for x in cx - 4..cx + 4 {
                    img.put_pixel(x, y, image::Luma([240]));
                }
            }
            let mut out = Vec::new();
            let rgb = image::DynamicImage::ImageLuma8(img).to_rgb8();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut Cursor::new(&mut out), 85)
                .encode_image(&rgb)
                .expect("encode");
            out
        })
        .collect()
}

struct Run {
    latencies: Vec<Duration>,
    server_ms: Vec<f64>,
    errors: usize,
}

async fn rest_stream(http: reqwest::Client, base: String, key: String, stream: String, frames: Arc<Vec<Vec<u8>>>, args: Arc<Args>) -> Run {
    let mut run = Run { latencies: Vec::new(), server_ms: Vec::new(), errors: 0 };
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / args.fps));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let end = Instant::now() + Duration::from_secs_f64(args.seconds);
    let mut i = 0usize;
    while Instant::now() < end {
        tick.tick().await;
        i += 1;
        let t0 = Instant::now();
        let res = http
            .post(format!("{base}/v1/streams/{stream}/frames?timestamp_ns={}", i as i64 * 1_000_000))
            .bearer_auth(&key)
            .header("content-type", "image/jpeg")
            .body(frames[i % frames.len()].clone())
            .send()
            .await;
        match res {
            Ok(r) if r.status().is_success() => {
                let body: Value = r.json().await.unwrap_or(Value::Null);
                run.latencies.push(t0.elapsed());
                run.server_ms.push(body["processing_ms"].as_f64().unwrap_or(f64::NAN));
            }
            Ok(_) | Err(_) => run.errors += 1,
        }
    }
    run
}

async fn grpc_stream(channel: tonic::transport::Channel, key: String, stream: String, frames: Arc<Vec<Vec<u8>>>, args: Arc<Args>) -> Run {
    let mut run = Run { latencies: Vec::new(), server_ms: Vec::new(), errors: 0 };
    let (tx, rx) = tokio::sync::mpsc::channel::<pb::TrackRequest>(1);
    let mut request = tonic::Request::new(tokio_stream::wrappers::ReceiverStream::new(rx));
    request.metadata_mut().insert("authorization", format!("Bearer {key}").parse().expect("key"));
    let mut client = pb::forecast_client::ForecastClient::new(channel);
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / args.fps));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let end = Instant::now() + Duration::from_secs_f64(args.seconds);
    let send_first = |i: usize| pb::TrackRequest {
        stream_id: stream.clone(),
        frame: Some(pb::Frame {
            timestamp_ns: i as i64 * 1_000_000,
            format: pb::PixelFormat::Jpeg as i32,
            data: frames[i % frames.len()].clone(),
            ..Default::default()
        }),
    };
    tick.tick().await;
    let t0 = Instant::now();
    tx.send(send_first(1)).await.expect("send");
    let mut responses = client.track(request).await.expect("Track").into_inner();
    let mut sent_at = t0;
    let mut i = 1usize;
    while let Some(answer) = responses.next().await {
        match answer.map(|a| a.result) {
            Ok(Some(pb::track_response::Result::Estimate(e))) => {
                run.latencies.push(sent_at.elapsed());
                run.server_ms.push(e.processing_ms);
            }
            Ok(_) | Err(_) => run.errors += 1,
        }
        if Instant::now() >= end {
            break;
        }
        tick.tick().await;
        i += 1;
        sent_at = Instant::now();
        if tx.send(send_first(i)).await.is_err() {
            break;
        }
    }
    run
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Arc::new(Args::parse());
    let mut _server_guard = None;
    let (base, key) = match (&args.url, &args.api_key) {
        (Some(url), Some(key)) => (url.trim_end_matches('/').to_owned(), key.clone()),
        (Some(_), None) => return Err("--url needs --api-key (or UAVCAST_API_KEY)".into()),
        (None, _) => {
            let dir = tempfile::tempdir()?;
            std::fs::create_dir_all(dir.path().join("blob-test-double"))?;
            let config = uavcast_server::ServerConfig {
                bind: "127.0.0.1:0".parse()?,
                data_dir: dir.path().join("state"),
                model_dir: dir.path().join("blob-test-double"),
                ..Default::default()
            };
            let loader = Arc::new(uavcast_server::test_support::BrightestBlobLoader::default());
            let server = uavcast_server::Server::new(config).with_model_loader(loader).bind().await?;
            let base = format!("http://{}", server.local_addr());
            let key = uavcast_server::create_api_key(server.store(), uavcast_server::Role::Client).await?;
            let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
            tokio::spawn(server.run(async move {
                let _ = stopped.await;
            }));
            _server_guard = Some((dir, stop));
            eprintln!("in-process server at {base} with the BrightestBlob test double");
            (base, key)
        }
    };
    let http = reqwest::Client::new();
    let (w, h) = (args.width, args.height);
    let camera = json!({
        "name": format!("loadgen-{}", std::process::id()),
        "calibration": {"xi": 1.0, "fu": f64::from(w) / 3.2, "fv": f64::from(w) / 3.2, "pu": f64::from(w) / 2.0,
                        "pv": f64::from(h) / 2.0, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "width": w, "height": h},
        "T_rig_sensor": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    });
    let res: Value = http.post(format!("{base}/v1/cameras")).bearer_auth(&key).json(&camera).send().await?.json().await?;
    let camera_id = res["id"].as_str().ok_or_else(|| format!("camera registration failed: {res}"))?.to_owned();
    let frames = Arc::new(frames(w, h, 30));
    let mean_kb = frames.iter().map(Vec::len).sum::<usize>() as f64 / frames.len() as f64 / 1024.0;
    let channel = tonic::transport::Channel::from_shared(base.clone())?.connect().await?;

    let started = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..args.streams {
        let res: Value = http
            .post(format!("{base}/v1/streams"))
            .bearer_auth(&key)
            .json(&json!({"camera_id": camera_id}))
            .send()
            .await?
            .json()
            .await?;
        let stream = res["stream_id"].as_str().ok_or_else(|| format!("stream failed: {res}"))?.to_owned();
        let (frames, args) = (Arc::clone(&frames), Arc::clone(&args));
        tasks.push(match args.transport {
            Transport::Rest => tokio::spawn(rest_stream(http.clone(), base.clone(), key.clone(), stream, frames, args)),
            Transport::Grpc => tokio::spawn(grpc_stream(channel.clone(), key.clone(), stream, frames, args)),
        });
    }
    let (mut lat, mut server_ms, mut errors) = (Vec::new(), Vec::new(), 0);
    for task in tasks {
        let run = task.await?;
        lat.extend(run.latencies.iter().map(|d| d.as_secs_f64() * 1e3));
        server_ms.extend(run.server_ms);
        errors += run.errors;
    }
    let elapsed = started.elapsed().as_secs_f64();
    lat.sort_by(f64::total_cmp);
    server_ms.sort_by(f64::total_cmp);
    println!(
        "transport {:?}, {} stream(s) × {} fps for {:.0} s, {w}×{h} JPEG ({mean_kb:.0} KiB mean)",
        args.transport, args.streams, args.fps, args.seconds
    );
    println!(
        "frames ok {} errors {errors}, throughput {:.1} frames/s (target {:.1})",
        lat.len(),
        lat.len() as f64 / elapsed,
        args.streams as f64 * args.fps
    );
    println!(
        "latency ms: p50 {:.2} p99 {:.2} max {:.2}; server processing ms: p50 {:.2} p99 {:.2}",
        percentile(&lat, 0.5),
        percentile(&lat, 0.99),
        lat.last().copied().unwrap_or(f64::NAN),
        percentile(&server_ms, 0.5),
        percentile(&server_ms, 0.99)
    );
    Ok(())
}
