//! `/v1/models`: registered models with their metrics, and promotion (which
//! swaps the served model without a restart; open streams continue on it).
//! Role `admin`.

use axum::Json;
use axum::extract::{Path, State};

use super::ApiError;
use super::auth::AdminKey;
use crate::core::ForecastService;
use crate::core::types::ModelView;
use crate::error::ServiceError;

/// List registered models.
#[utoipa::path(
    get, path = "/v1/models", tag = "models",
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "Models, newest first", body = Vec<ModelView>),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn list_models(_key: AdminKey, State(service): State<ForecastService>) -> Result<Json<Vec<ModelView>>, ServiceError> {
    Ok(Json(service.do_list_models().await?))
}

/// Get a model and its metrics.
#[utoipa::path(
    get, path = "/v1/models/{version}", tag = "models",
    params(("version" = String, Path, description = "Model version")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "The model", body = ModelView),
        (status = 400, description = "Malformed version", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "No such model (`model_not_found`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn get_model(
    _key: AdminKey,
    State(service): State<ForecastService>,
    Path(version): Path<String>,
) -> Result<Json<ModelView>, ServiceError> {
    Ok(Json(service.do_get_model(&version).await?))
}

/// Promote a model: load it and serve it from the next frame of every stream.
#[utoipa::path(
    post, path = "/v1/models/{version}/promote", tag = "models",
    params(("version" = String, Path, description = "Model version")),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 200, description = "Promoted and serving", body = ModelView),
        (status = 400, description = "Malformed version", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "No such model (`model_not_found`)", body = ApiError),
        (status = 409, description = "The model does not load (`model_load_failed`)", body = ApiError),
        (status = 429, description = "Overloaded", body = ApiError),
    )
)]
pub async fn promote_model(
    _key: AdminKey,
    State(service): State<ForecastService>,
    Path(version): Path<String>,
) -> Result<Json<ModelView>, ServiceError> {
    Ok(Json(service.do_promote_model(&version).await?))
}
