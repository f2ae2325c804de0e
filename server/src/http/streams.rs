//! `/v1/streams`: open a stream for a camera, post its frames, read stream
//! state, close it. Role `client`.
//!
//! A frame is the request body, raw: `Content-Type: image/jpeg` or
//! `image/png` (or `?format=jpeg|png`), or `application/octet-stream` with
//! `?format=rgb8|bgr8|mono8&width=W&height=H`. To send a real event frame
//! beside it, use `multipart/form-data` with parts `image` and `events`
//! (`width·height` signed bytes, one per pixel) and give `width`/`height`.
//! Stamps must strictly increase: a repeated stamp is 409
//! `duplicate_timestamp`, an older one 409 `out_of_order_timestamp`; the
//! stream stays usable after any rejected frame.

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::{JsonRejection, QueryRejection};
use axum::extract::{FromRequest, Multipart, Path, Query, Request, State};
use axum::http::{HeaderMap, StatusCode, header};
use serde::Deserialize;
use utoipa::{IntoParams, ToSchema};

use super::ApiError;
use super::auth::ClientKey;
use super::cameras::json_error;
use crate::core::ForecastService;
use crate::core::decode::FrameInput;
use crate::core::types::{Estimate, PixelFormat, StreamInfo};
use crate::error::ServiceError;
use crate::estimator::EventFrameInput;

/// Open a stream for this camera.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateStreamRequest {
    pub camera_id: String,
}

/// Open a stream.
#[utoipa::path(
    post, path = "/v1/streams", tag = "streams",
    request_body = CreateStreamRequest,
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 201, description = "Opened", body = StreamInfo),
        (status = 400, description = "Malformed request", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such camera (`camera_not_found`)", body = ApiError),
        (status = 413, description = "Body too large", body = ApiError),
        (status = 415, description = "Not JSON", body = ApiError),
        (status = 429, description = "Too many open streams (`too_many_streams`) or overloaded", body = ApiError),
        (status = 503, description = "Shutting down", body = ApiError),
    )
)]
pub async fn create_stream(
    _key: ClientKey,
    State(service): State<ForecastService>,
    body: Result<Json<CreateStreamRequest>, JsonRejection>,
) -> Result<(StatusCode, Json<StreamInfo>), ServiceError> {
    let Json(req) = body.map_err(json_error)?;
    Ok((StatusCode::CREATED, Json(service.do_create_stream(&req.camera_id).await?)))
}

/// List open streams.
#[utoipa::path(
    get, path = "/v1/streams", tag = "streams",
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "Open streams, oldest first", body = Vec<StreamInfo>),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn list_streams(_key: ClientKey, State(service): State<ForecastService>) -> Result<Json<Vec<StreamInfo>>, ServiceError> {
    Ok(Json(service.do_list_streams().await?))
}

/// Get a stream's state.
#[utoipa::path(
    get, path = "/v1/streams/{stream_id}", tag = "streams",
    params(("stream_id" = String, Path, description = "Stream id (`str_…`)")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "The stream", body = StreamInfo),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such open stream (`stream_not_found`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn get_stream(
    _key: ClientKey,
    State(service): State<ForecastService>,
    Path(stream_id): Path<String>,
) -> Result<Json<StreamInfo>, ServiceError> {
    Ok(Json(service.do_get_stream(&stream_id).await?))
}

/// Close a stream (its subscribers' calls end).
#[utoipa::path(
    delete, path = "/v1/streams/{stream_id}", tag = "streams",
    params(("stream_id" = String, Path, description = "Stream id (`str_…`)")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 204, description = "Closed"),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such open stream (`stream_not_found`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn close_stream(
    _key: ClientKey,
    State(service): State<ForecastService>,
    Path(stream_id): Path<String>,
) -> Result<StatusCode, ServiceError> {
    service.do_close_stream(&stream_id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// How the frame in the body is described.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct FrameQuery {
    /// The camera's stamp of the frame, ns; strictly increasing per stream.
    pub timestamp_ns: i64,
    /// Pixel format; optional for JPEG/PNG sent with their `Content-Type`.
    #[param(inline)]
    pub format: Option<PixelFormat>,
    /// Frame width, px; required for raw formats and with `events`; must equal the camera's.
    pub width: Option<u32>,
    /// Frame height, px; required for raw formats and with `events`; must equal the camera's.
    pub height: Option<u32>,
}

/// Binary frame data.
#[derive(ToSchema)]
#[schema(value_type = String, format = Binary)]
pub struct FrameBytes(pub Vec<u8>);

/// A frame with a real event frame beside it (parts `image` and `events` only).
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FrameWithEvents {
    /// The image: JPEG, PNG or raw, as `format` says.
    #[schema(value_type = String, format = Binary)]
    pub image: Vec<u8>,
    /// Net event polarity per pixel, one signed byte per pixel, row-major.
    #[schema(value_type = Option<String>, format = Binary)]
    pub events: Option<Vec<u8>>,
}

fn format_from_content_type(content_type: Option<&str>) -> Option<PixelFormat> {
    match content_type?.split(';').next()?.trim() {
        "image/jpeg" | "image/jpg" => Some(PixelFormat::Jpeg),
        "image/png" => Some(PixelFormat::Png),
        _ => None,
    }
}

fn resolve_format(query: Option<PixelFormat>, content_type: Option<&str>) -> Result<PixelFormat, ServiceError> {
    query.or_else(|| format_from_content_type(content_type)).ok_or_else(|| {
        ServiceError::UnsupportedFormat(format!(
            "frame: say `?format=jpeg|png|rgb8|bgr8|mono8` or send `Content-Type: image/jpeg|image/png` (got {})",
            content_type.unwrap_or("no Content-Type")
        ))
    })
}

fn body_error(status: StatusCode, text: String) -> ServiceError {
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        ServiceError::PayloadTooLarge(text)
    } else {
        ServiceError::InvalidRequest(text)
    }
}

async fn read_multipart(request: Request) -> Result<(Bytes, Option<String>, Option<Bytes>), ServiceError> {
    let mut multipart = Multipart::from_request(request, &()).await.map_err(|e| body_error(e.status(), e.body_text()))?;
    let (mut image, mut image_type, mut events) = (None, None, None);
    while let Some(field) = multipart.next_field().await.map_err(|e| body_error(e.status(), e.body_text()))? {
        let name = field.name().unwrap_or_default().to_owned();
        let content_type = field.content_type().map(str::to_owned);
        let data = field.bytes().await.map_err(|e| body_error(e.status(), e.body_text()))?;
        match name.as_str() {
            "image" => (image, image_type) = (Some(data), content_type),
            "events" => events = Some(data),
            other => {
                return Err(ServiceError::InvalidRequest(format!(
                    "multipart: unexpected part `{other}`; expected `image` and optionally `events`"
                )));
            }
        }
    }
    let image = image.ok_or_else(|| ServiceError::InvalidRequest("multipart: the `image` part is missing".into()))?;
    Ok((image, image_type, events))
}

/// Submit one frame and get its estimate.
#[utoipa::path(
    post, path = "/v1/streams/{stream_id}/frames", tag = "streams",
    params(("stream_id" = String, Path, description = "Stream id (`str_…`)"), FrameQuery),
    request_body(description = "The frame: encoded or raw bytes, or multipart with an event frame", content(
        (FrameBytes = "image/jpeg"),
        (FrameBytes = "image/png"),
        (FrameBytes = "application/octet-stream"),
        (FrameWithEvents = "multipart/form-data"),
    )),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "The frame's estimate", body = Estimate),
        (status = 400, description = "Malformed request (`invalid_request`)", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such open stream (`stream_not_found`)", body = ApiError),
        (status = 409, description = "Stamp not after the last accepted one (`duplicate_timestamp`, `out_of_order_timestamp`)", body = ApiError),
        (status = 413, description = "Body too large", body = ApiError),
        (status = 415, description = "Unknown format (`unsupported_format`)", body = ApiError),
        (status = 422, description = "Wrong size or undecodable (`frame_size_mismatch`, `undecodable_image`, `invalid_events`)", body = ApiError),
        (status = 429, description = "Too many frames in flight (`overloaded`)", body = ApiError),
        (status = 503, description = "No model loaded (`model_unavailable`) or shutting down", body = ApiError),
    )
)]
pub async fn submit_frame(
    _key: ClientKey,
    State(service): State<ForecastService>,
    Path(stream_id): Path<String>,
    query: Result<Query<FrameQuery>, QueryRejection>,
    headers: HeaderMap,
    request: Request,
) -> Result<Json<Estimate>, ServiceError> {
    // The body is read before the query and format are judged: answering
    // an HTTP/1 request whose body is still arriving and then closing makes
    // the client see a reset instead of the 4xx (a race the REST tests hit).
    let content_type = headers.get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok());
    let multipart = content_type.is_some_and(|t| t.starts_with("multipart/form-data"));
    let (data, part_type, events) = if multipart {
        read_multipart(request).await?
    } else {
        let data = Bytes::from_request(request, &()).await.map_err(|e| body_error(e.status(), e.body_text()))?;
        (data, None, None)
    };
    let Query(query) = query.map_err(|e| ServiceError::InvalidRequest(e.body_text()))?;
    let format = resolve_format(query.format, if multipart { part_type.as_deref() } else { content_type })?;
    let events = match (events, query.width, query.height) {
        (None, _, _) => None,
        (Some(counts), Some(width), Some(height)) => {
            Some(EventFrameInput { width, height, counts: counts.iter().map(|&b| b as i8).collect() })
        }
        (Some(_), _, _) => {
            return Err(ServiceError::InvalidRequest("width and height are required with an `events` part".into()));
        }
    };
    let frame = FrameInput { timestamp_ns: query.timestamp_ns, format, width: query.width, height: query.height, data, events };
    Ok(Json(service.do_submit_frame(&stream_id, frame).await?))
}
