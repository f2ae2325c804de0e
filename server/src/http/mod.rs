//! The REST transport: axum handlers that convert HTTP to calls of the
//! service core and back, documented with utoipa (OpenAPI 3.1).
//!
//! * `/v1/cameras`, `/v1/streams`, `/v1/models` — see [`cameras`], [`streams`], [`models`];
//! * `/healthz`, `/readyz`, `/metrics`, `/openapi.json`, `/docs` — [`health`]; no key needed.
//!
//! Every other route needs an API key (`Authorization: Bearer <key>` or
//! `X-Api-Key: <key>`): 401 without a valid one, 403 when its role is not
//! enough. Errors are `{"code", "message"}` bodies ([`ErrorBody`]). Requests
//! pass a concurrency limit (429 `overloaded` beyond it, never an unbounded
//! queue), a body size limit (413) and a timeout (408).

pub mod auth;
pub mod cameras;
pub mod health;
pub mod jobs;
pub mod models;
pub mod streams;

use std::sync::Arc;
use std::time::Instant;

use axum::extract::{MatchedPath, Request, State};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use tokio::sync::Semaphore;
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;
use utoipa_swagger_ui::SwaggerUi;

use crate::core::ForecastService;
use crate::error::{ErrorBody, ServiceError};
use crate::telemetry;

#[derive(OpenApi)]
#[openapi(
    info(
        title = "uavcast",
        description = "Forecasts where a drone will be in 3-D, 1–5 s ahead, from a fisheye video stream. \
            Register a camera, open a stream, post its frames in stamp order, read back estimates. \
            Errors are `{\"code\", \"message\"}` with a stable code. gRPC (package `uavcast.v1`) is served on the same port.",
        license(name = "Apache-2.0")
    ),
    modifiers(&SecuritySchemes),
    tags(
        (name = "cameras", description = "Registered cameras and their calibration (role client)"),
        (name = "streams", description = "Open streams and their frames (role client)"),
        (name = "models", description = "Registered models and promotion (role admin)"),
        (name = "jobs", description = "Log uploads, jobs, runs and their metrics (role admin)"),
        (name = "health", description = "Liveness, readiness, metrics (no key)")
    )
)]
struct ApiDoc;

struct SecuritySchemes;

impl Modify for SecuritySchemes {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).bearer_format("uavcast API key").build()),
        );
        components.add_security_scheme("api_key", SecurityScheme::ApiKey(ApiKey::Header(ApiKeyValue::new("x-api-key"))));
    }
}

fn api_router() -> OpenApiRouter<ForecastService> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(cameras::list_cameras, cameras::register_camera))
        .routes(routes!(cameras::get_camera, cameras::delete_camera))
        .routes(routes!(streams::list_streams, streams::create_stream))
        .routes(routes!(streams::get_stream, streams::close_stream))
        .routes(routes!(streams::submit_frame))
        .routes(routes!(models::list_models))
        .routes(routes!(models::get_model))
        .routes(routes!(models::promote_model))
        .routes(routes!(jobs::list_jobs, jobs::submit_job))
        .routes(routes!(jobs::get_job))
        .routes(routes!(jobs::cancel_job))
        .routes(routes!(jobs::list_runs))
        .routes(routes!(jobs::compare_runs))
        .routes(routes!(jobs::get_run))
        .routes(routes!(jobs::list_uploads))
        .routes(routes!(jobs::get_upload))
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
        .routes(routes!(health::metrics))
}

/// The upload route: outside the request timeout (large logs take long),
/// with its own body limit (the log streams to disk).
fn upload_router() -> OpenApiRouter<ForecastService> {
    OpenApiRouter::new().routes(routes!(jobs::create_upload))
}

/// The OpenAPI document the server serves at `/openapi.json` (and that is
/// committed as `openapi/openapi.json`).
pub fn openapi() -> utoipa::openapi::OpenApi {
    api_router().merge(upload_router()).split_for_parts().1
}

/// The OpenAPI document as committed: pretty JSON with a final newline.
pub fn openapi_json() -> String {
    let mut text = openapi().to_pretty_json().unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    text.push('\n');
    text
}

impl IntoResponse for ServiceError {
    fn into_response(self) -> Response {
        if self.is_internal() {
            tracing::error!(error = %self, code = self.code(), "request failed");
        }
        (self.http_status(), Json(self.body())).into_response()
    }
}

async fn not_found(request: Request) -> ServiceError {
    ServiceError::NoSuchRoute(format!("{} {}", request.method(), request.uri().path()))
}

/// A known path with an unsupported method: the `{"code", "message"}` body
/// (axum adds the `Allow` header).
async fn method_not_allowed(request: Request) -> ServiceError {
    ServiceError::MethodNotAllowed(format!("{} {}", request.method(), request.uri().path()))
}

/// `Query<T>` whose rejection is the service's `invalid_request` error with
/// its JSON body, not axum's plain-text one.
pub struct ApiQuery<T>(pub T);

impl<T: serde::de::DeserializeOwned, S: Send + Sync> axum::extract::FromRequestParts<S> for ApiQuery<T> {
    type Rejection = ServiceError;

    async fn from_request_parts(parts: &mut axum::http::request::Parts, state: &S) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|axum::extract::Query(q)| Self(q))
            .map_err(|e| ServiceError::InvalidRequest(e.body_text()))
    }
}

/// Records `uavcast_requests_total` and `uavcast_request_duration_seconds`.
async fn record_metrics(request: Request, next: Next) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_owned(), |p| p.as_str().to_owned());
    let route = format!("{} {route}", request.method());
    let started = Instant::now();
    let response = next.run(request).await;
    telemetry::request("rest", route, response.status().as_u16().to_string(), started.elapsed());
    response
}

/// Concurrency limit that answers 429 instead of queueing.
async fn limit_concurrency(State(limit): State<Arc<Semaphore>>, request: Request, next: Next) -> Response {
    match limit.try_acquire_owned() {
        Ok(_permit) => next.run(request).await,
        Err(_) => ServiceError::Overloaded("too many concurrent requests".into()).into_response(),
    }
}

/// Answers `408 request_timeout` with the error body when the request
/// (body read included) takes longer than `limit`.
async fn limit_duration(State(limit): State<std::time::Duration>, request: Request, next: Next) -> Response {
    match tokio::time::timeout(limit, next.run(request)).await {
        Ok(response) => response,
        Err(_) => ServiceError::RequestTimeout(format!("not answered within {} s (`--request-timeout-s`)", limit.as_secs())).into_response(),
    }
}

/// The REST router with its limits, docs and health routes.
pub fn router(service: ForecastService) -> Router {
    let config = service.config().clone();
    let doc = openapi();
    let (api, _) = api_router().split_for_parts();
    let (uploads, _) = upload_router().split_for_parts();
    let upload_limit = usize::try_from(config.max_upload_bytes).unwrap_or(usize::MAX).saturating_add(4 * 1024 * 1024);
    let uploads = uploads.layer(axum::extract::DefaultBodyLimit::max(upload_limit));
    let limit = Arc::new(Semaphore::new(config.max_concurrent_requests.max(1)));
    api.layer(axum::extract::DefaultBodyLimit::max(config.max_body_bytes))
        .layer(axum::middleware::from_fn_with_state(config.request_timeout(), limit_duration))
        .merge(uploads)
        .method_not_allowed_fallback(method_not_allowed)
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(limit, limit_concurrency))
        .layer(axum::middleware::from_fn(record_metrics))
        .with_state(service)
        .merge(SwaggerUi::new("/docs").url("/openapi.json", doc))
}

/// An error body, for the OpenAPI responses.
pub(crate) type ApiError = ErrorBody;
