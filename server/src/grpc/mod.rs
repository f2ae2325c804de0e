//! The gRPC transport (package `uavcast.v1`, see `proto/`): tonic services
//! that convert messages and call the service core, plus gRPC health and
//! reflection. They are mounted on the same axum router (and port) as REST,
//! routed by path `/<package.Service>/<Method>`.
//!
//! Auth: metadata `authorization: Bearer <key>` or `x-api-key: <key>`.
//! Errors: the status code is [`ServiceError::grpc_code`]; metadata
//! `uavcast-error-code` carries the stable code. Health and reflection need
//! no key. Health reports `uavcast.v1.Forecast` SERVING only while a model
//! is loaded.

mod cameras;
pub mod convert;
mod forecast;
mod jobs;
mod models;

use std::convert::Infallible;
use std::time::Duration;

use axum::response::IntoResponse;
use tonic::metadata::{MetadataMap, MetadataValue};
use tonic::server::NamedService;
use tonic::Status;
use tonic_health::ServingStatus;
use tower::{Service, ServiceExt};
use uavcast_proto::v1::cameras_server::CamerasServer;
use uavcast_proto::v1::forecast_server::ForecastServer;
use uavcast_proto::v1::jobs_server::JobsServer;
use uavcast_proto::v1::models_server::ModelsServer;
use uavcast_store::{ApiKeyRecord, Role};

use crate::core::ForecastService;
use crate::error::ServiceError;

/// The service name health reports readiness under.
pub const FORECAST_SERVICE_NAME: &str = "uavcast.v1.Forecast";

/// Converts a core error into a status with the stable code in metadata.
pub(crate) fn status(e: ServiceError) -> Status {
    if e.is_internal() {
        tracing::error!(error = %e, code = e.code(), "gRPC request failed");
    }
    let mut status = Status::new(e.grpc_code(), e.body().message);
    status.metadata_mut().insert("uavcast-error-code", MetadataValue::from_static(e.code()));
    status
}

fn presented_key(metadata: &MetadataMap) -> Option<&str> {
    if let Some(value) = metadata.get("authorization").and_then(|v| v.to_str().ok()) {
        let value = value.trim();
        return Some(value.strip_prefix("Bearer ").or_else(|| value.strip_prefix("bearer ")).unwrap_or(value).trim());
    }
    metadata.get("x-api-key").and_then(|v| v.to_str().ok()).map(str::trim)
}

pub(crate) async fn authorize(
    service: &ForecastService,
    metadata: &MetadataMap,
    role: Role,
) -> Result<ApiKeyRecord, Status> {
    service.do_authenticate(presented_key(metadata), role).await.map_err(status)
}

fn mount<S>(router: axum::Router, svc: S) -> axum::Router
where
    S: Service<axum::http::Request<tonic::body::Body>, Error = Infallible> + NamedService + Clone + Send + Sync + 'static,
    S::Response: IntoResponse,
    S::Future: Send + 'static,
{
    router.route_service(
        &format!("/{}/{{*rest}}", S::NAME),
        svc.map_request(|req: axum::http::Request<axum::body::Body>| req.map(tonic::body::Body::new)),
    )
}

/// The gRPC services as an axum router (no fallback: REST owns it).
pub fn router(service: ForecastService) -> Result<axum::Router, tonic_reflection::server::Error> {
    let max = service.config().max_body_bytes.saturating_add(64 * 1024);
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(uavcast_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let (reporter, health) = tonic_health::server::health_reporter();
    tokio::spawn(report_health(service.clone(), reporter));

    let router = axum::Router::new();
    let router = mount(
        router,
        CamerasServer::new(cameras::CamerasGrpc { service: service.clone() })
            .max_decoding_message_size(max),
    );
    let router = mount(
        router,
        ForecastServer::new(forecast::ForecastGrpc { service: service.clone() })
            .max_decoding_message_size(max),
    );
    let router = mount(
        router,
        ModelsServer::new(models::ModelsGrpc { service: service.clone() }).max_decoding_message_size(max),
    );
    let router = mount(router, JobsServer::new(jobs::JobsGrpc { service }).max_decoding_message_size(max));
    let router = mount(router, health);
    Ok(mount(router, reflection).layer(axum::middleware::from_fn(record_metrics)))
}

/// Records `uavcast_requests_total` / `_duration_seconds` per service
/// (the matched route, so unknown method names cannot grow the label set).
/// For streaming calls the duration is the time to the response headers and
/// the status is the `grpc-status` of a headers-only (error) response, else `ok`.
async fn record_metrics(request: axum::extract::Request, next: axum::middleware::Next) -> axum::response::Response {
    let route = request
        .extensions()
        .get::<axum::extract::MatchedPath>()
        .map_or_else(|| "unmatched".to_owned(), |p| p.as_str().trim_end_matches("/{*rest}").trim_start_matches('/').to_owned());
    let started = std::time::Instant::now();
    let response = next.run(request).await;
    let status = response
        .headers()
        .get("grpc-status")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<i32>().ok())
        .map_or_else(|| "ok".to_owned(), |code| format!("{:?}", tonic::Code::from(code)));
    crate::telemetry::request("grpc", route, status, started.elapsed());
    response
}

/// Keeps the health service in step with readiness until shutdown.
async fn report_health(service: ForecastService, reporter: tonic_health::server::HealthReporter) {
    reporter.set_service_status("", ServingStatus::Serving).await;
    for name in ["uavcast.v1.Cameras", "uavcast.v1.Models", "uavcast.v1.Jobs"] {
        reporter.set_service_status(name, ServingStatus::Serving).await;
    }
    let stop = service.shutdown_signal();
    tokio::pin!(stop);
    let mut tick = tokio::time::interval(Duration::from_millis(500));
    let mut last = None;
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            () = &mut stop => break,
        }
        let serving = service.current_model_version().is_some();
        if last != Some(serving) {
            let status = if serving { ServingStatus::Serving } else { ServingStatus::NotServing };
            reporter.set_service_status(FORECAST_SERVICE_NAME, status).await;
            last = Some(serving);
        }
    }
    reporter.set_service_status("", ServingStatus::NotServing).await;
    reporter.set_service_status(FORECAST_SERVICE_NAME, ServingStatus::NotServing).await;
}
