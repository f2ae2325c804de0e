//! `/v1/cameras`: register (Kalibr camchain text or fields, plus
//! `T_rig_sensor`), list, get, delete. Role `client`.

use axum::Json;
use axum::extract::rejection::JsonRejection;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use serde::Deserialize;
use utoipa::ToSchema;

use super::ApiError;
use super::auth::ClientKey;
use crate::core::ForecastService;
use crate::core::cameras::CameraSpec;
use crate::core::types::{CalibrationFields, CameraView};
use crate::error::ServiceError;

/// A camera to register: give exactly one of `camchain_yaml` and `calibration`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "name": "front",
    "camchain_yaml": "cam0:\n  camera_model: omni\n  intrinsics: [1.1, 400.0, 400.0, 640.0, 360.0]\n  distortion_model: radtan\n  distortion_coeffs: [-0.2, 0.05, 0.0, 0.0]\n  resolution: [1280, 720]\n",
    "T_rig_sensor": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
}))]
pub struct RegisterCameraRequest {
    /// Unique name, 1–64 characters of `[A-Za-z0-9._-]`.
    pub name: String,
    /// A Kalibr camchain.yaml file's text (`omni` + `radtan`; its first camera is used).
    #[serde(default)]
    pub camchain_yaml: Option<String>,
    /// The same intrinsics as fields.
    #[serde(default)]
    pub calibration: Option<CalibrationFields>,
    /// 4×4 row-major rigid transform, `p_rig = T_rig_sensor · p_sensor`.
    #[serde(rename = "T_rig_sensor")]
    #[schema(schema_with = crate::core::types::matrix4_schema)]
    pub t_rig_sensor: Vec<Vec<f64>>,
}

/// Maps a JSON body rejection to the service's error.
pub(crate) fn json_error(rejection: JsonRejection) -> ServiceError {
    match rejection.status() {
        StatusCode::PAYLOAD_TOO_LARGE => ServiceError::PayloadTooLarge(rejection.body_text()),
        StatusCode::UNSUPPORTED_MEDIA_TYPE => {
            ServiceError::UnsupportedFormat("request body: expected `Content-Type: application/json`".into())
        }
        _ => ServiceError::InvalidRequest(rejection.body_text()),
    }
}

/// Register a camera.
#[utoipa::path(
    post, path = "/v1/cameras", tag = "cameras",
    request_body = RegisterCameraRequest,
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 201, description = "Registered", body = CameraView),
        (status = 400, description = "Malformed request (`invalid_request`)", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 409, description = "Name taken (`camera_exists`)", body = ApiError),
        (status = 413, description = "Body too large", body = ApiError),
        (status = 415, description = "Not JSON", body = ApiError),
        (status = 422, description = "Invalid calibration; the message names the field (`invalid_calibration`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn register_camera(
    _key: ClientKey,
    State(service): State<ForecastService>,
    body: Result<Json<RegisterCameraRequest>, JsonRejection>,
) -> Result<(StatusCode, Json<CameraView>), ServiceError> {
    let Json(req) = body.map_err(json_error)?;
    let spec = CameraSpec::from_parts(req.name, req.camchain_yaml, req.calibration, req.t_rig_sensor)?;
    Ok((StatusCode::CREATED, Json(service.do_register_camera(spec).await?)))
}

/// List cameras.
#[utoipa::path(
    get, path = "/v1/cameras", tag = "cameras",
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "All cameras, oldest first", body = Vec<CameraView>),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn list_cameras(_key: ClientKey, State(service): State<ForecastService>) -> Result<Json<Vec<CameraView>>, ServiceError> {
    Ok(Json(service.do_list_cameras().await?))
}

/// Get a camera.
#[utoipa::path(
    get, path = "/v1/cameras/{camera_id}", tag = "cameras",
    params(("camera_id" = String, Path, description = "Camera id (`cam_…`)")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "The camera", body = CameraView),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such camera (`camera_not_found`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn get_camera(
    _key: ClientKey,
    State(service): State<ForecastService>,
    Path(camera_id): Path<String>,
) -> Result<Json<CameraView>, ServiceError> {
    Ok(Json(service.do_get_camera(&camera_id).await?))
}

/// Delete a camera (streams already open on it continue).
#[utoipa::path(
    delete, path = "/v1/cameras/{camera_id}", tag = "cameras",
    params(("camera_id" = String, Path, description = "Camera id (`cam_…`)")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 204, description = "Deleted"),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Role not allowed", body = ApiError),
        (status = 404, description = "No such camera (`camera_not_found`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn delete_camera(
    _key: ClientKey,
    State(service): State<ForecastService>,
    Path(camera_id): Path<String>,
) -> Result<StatusCode, ServiceError> {
    service.do_delete_camera(&camera_id).await?;
    Ok(StatusCode::NO_CONTENT)
}
