//! Prometheus metrics, all prefixed `uavcast_`, rendered by `GET /metrics`.
//!
//! | metric | kind | labels |
//! |---|---|---|
//! | `uavcast_requests_total` | counter | `transport` (rest, grpc), `route`, `status` |
//! | `uavcast_request_duration_seconds` | histogram | `transport`, `route` |
//! | `uavcast_frames_total` | counter | `result` (`ok` or the error code) |
//! | `uavcast_frame_duration_seconds` | histogram | — (admission to estimate) |
//! | `uavcast_stage_duration_seconds` | histogram | `stage` (decode, estimate) |
//! | `uavcast_open_streams` | gauge | — |
//! | `uavcast_model_info` | gauge (1 for the served version) | `version` |
//!
//! The recorder is process-global (the `metrics` facade has one): the first
//! server started in a process installs it; later ones share it. If the
//! embedding binary installed another recorder first, `/metrics` reports
//! nothing from here and says so in the log.

use std::sync::OnceLock;
use std::time::Duration;

use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};

static HANDLE: OnceLock<Option<PrometheusHandle>> = OnceLock::new();

const LATENCY_BUCKETS_S: &[f64] =
    &[0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0];

/// Installs the recorder once per process.
pub fn init() {
    HANDLE.get_or_init(|| {
        let builder = PrometheusBuilder::new()
            .set_buckets_for_metric(Matcher::Suffix("_seconds".into()), LATENCY_BUCKETS_S)
            .map(PrometheusBuilder::install_recorder);
        match builder {
            Ok(Ok(handle)) => {
                describe();
                Some(handle)
            }
            Ok(Err(e)) | Err(e) => {
                tracing::warn!(error = %e, "metrics recorder not installed; /metrics stays empty");
                None
            }
        }
    });
}

fn describe() {
    metrics::describe_counter!("uavcast_requests_total", "Requests answered, by transport, route and status.");
    metrics::describe_histogram!("uavcast_request_duration_seconds", "Request latency by transport and route.");
    metrics::describe_counter!("uavcast_frames_total", "Frames submitted, by result (ok or error code).");
    metrics::describe_histogram!("uavcast_frame_duration_seconds", "Frame latency from admission to estimate.");
    metrics::describe_histogram!("uavcast_stage_duration_seconds", "Per-stage frame latency (decode, estimate).");
    metrics::describe_gauge!("uavcast_open_streams", "Streams open now.");
    metrics::describe_gauge!("uavcast_model_info", "1 for the model version being served.");
}

/// The Prometheus text exposition.
pub fn render() -> String {
    match HANDLE.get() {
        Some(Some(handle)) => {
            handle.run_upkeep();
            handle.render()
        }
        Some(None) | None => String::new(),
    }
}

pub fn request(transport: &'static str, route: String, status: String, elapsed: Duration) {
    metrics::histogram!("uavcast_request_duration_seconds", "transport" => transport, "route" => route.clone())
        .record(elapsed.as_secs_f64());
    metrics::counter!("uavcast_requests_total", "transport" => transport, "route" => route, "status" => status)
        .increment(1);
}

pub fn frame_done(result: Result<(), &'static str>, elapsed: Duration) {
    let label = result.err().unwrap_or("ok");
    metrics::counter!("uavcast_frames_total", "result" => label).increment(1);
    if label == "ok" {
        metrics::histogram!("uavcast_frame_duration_seconds").record(elapsed.as_secs_f64());
    }
}

pub fn stage(stage: &'static str, elapsed: Duration) {
    metrics::histogram!("uavcast_stage_duration_seconds", "stage" => stage).record(elapsed.as_secs_f64());
}

pub fn open_streams(n: usize) {
    metrics::gauge!("uavcast_open_streams").set(n as f64);
}

pub fn model_swapped(old: Option<&str>, new: &str) {
    if let Some(old) = old {
        metrics::gauge!("uavcast_model_info", "version" => old.to_owned()).set(0.0);
    }
    metrics::gauge!("uavcast_model_info", "version" => new.to_owned()).set(1.0);
}
