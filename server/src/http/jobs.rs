//! `/v1/uploads`, `/v1/jobs`, `/v1/runs` (role admin): log uploads
//! (multipart parts `rig`, `camchain`, `log`, the log streamed to disk),
//! jobs with progress and cancellation, runs and their comparison.

use axum::Json;
use axum::extract::multipart::MultipartRejection;
use axum::extract::{Multipart, Path, State};
use axum::http::StatusCode;
use serde::Deserialize;
use utoipa::IntoParams;

use super::{ApiError, ApiQuery};
use super::auth::AdminKey;
use crate::core::ForecastService;
use crate::core::job_types::{JobView, RunComparison, RunFilter, RunSummary, RunView, SubmitJob, UploadView};
use crate::core::uploads::UploadMeta;
use crate::error::ServiceError;

/// Largest rig.yaml / camchain.yaml part, bytes.
const MAX_TEXT_PART: usize = 1024 * 1024;

fn bad_multipart(e: impl std::fmt::Display) -> ServiceError {
    ServiceError::InvalidRequest(format!("multipart body: {e}"))
}

/// Upload a log with its rig.yaml and camchain.yaml (multipart/form-data,
/// parts `rig`, `camchain`, `log`); validated before it is accepted.
#[utoipa::path(
    post, path = "/v1/uploads", tag = "jobs",
    request_body(content_type = "multipart/form-data", description = "Parts `rig` (rig.yaml), `camchain` (camchain.yaml), `log` (the MCAP file)"),
    security(("bearer" = []), ("api_key" = [])),
    responses(
        (status = 201, description = "Accepted", body = UploadView),
        (status = 400, description = "Malformed multipart body", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 413, description = "Larger than the upload limit (`payload_too_large`)", body = ApiError),
        (status = 422, description = "Rejected: `invalid_log`, `invalid_rig`, `invalid_camchain`, `missing_topics`, `wrong_schema`, `missing_upload_part`", body = ApiError),
    )
)]
pub async fn create_upload(_key: AdminKey, State(service): State<ForecastService>, multipart: Result<Multipart, MultipartRejection>) -> Result<(StatusCode, Json<UploadView>), ServiceError> {
    let mut multipart = multipart.map_err(|e| bad_multipart(e.body_text()))?;
    let mut sink = service.do_begin_upload()?;
    let mut meta = UploadMeta::default();
    while let Some(mut field) = multipart.next_field().await.map_err(bad_multipart)? {
        match field.name().unwrap_or_default() {
            "log" => {
                meta.name = field.file_name().unwrap_or_default().to_owned();
                while let Some(chunk) = field.chunk().await.map_err(bad_multipart)? {
                    let s = &mut sink;
                    s.write(&chunk)?;
                }
            }
            name @ ("rig" | "camchain") => {
                let name = name.to_owned();
                let mut text = Vec::new();
                while let Some(chunk) = field.chunk().await.map_err(bad_multipart)? {
                    text.extend_from_slice(&chunk);
                    if text.len() > MAX_TEXT_PART {
                        return Err(ServiceError::PayloadTooLarge(format!("part `{name}` exceeds {MAX_TEXT_PART} bytes")));
                    }
                }
                let text = String::from_utf8(text).map_err(|_| ServiceError::InvalidRequest(format!("part `{name}` is not UTF-8")))?;
                if name == "rig" { meta.rig_yaml = Some(text) } else { meta.camchain_yaml = Some(text) }
            }
            other => return Err(ServiceError::InvalidRequest(format!("unknown part `{other}`: expected rig, camchain, log"))),
        }
    }
    Ok((StatusCode::CREATED, Json(service.do_finish_upload(sink, meta).await?)))
}

/// List uploads.
#[utoipa::path(get, path = "/v1/uploads", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    responses((status = 200, description = "Uploads, newest first", body = Vec<UploadView>),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError)))]
pub async fn list_uploads(_key: AdminKey, State(service): State<ForecastService>) -> Result<Json<Vec<UploadView>>, ServiceError> {
    Ok(Json(service.do_list_uploads().await?))
}

/// Get an upload.
#[utoipa::path(get, path = "/v1/uploads/{upload_id}", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(("upload_id" = String, Path, description = "Upload id")),
    responses((status = 200, description = "The upload", body = UploadView),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`upload_not_found`", body = ApiError)))]
pub async fn get_upload(_key: AdminKey, State(service): State<ForecastService>, Path(id): Path<String>) -> Result<Json<UploadView>, ServiceError> {
    Ok(Json(service.do_get_upload(&id).await?))
}

/// Submit a job.
#[utoipa::path(post, path = "/v1/jobs", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    request_body = SubmitJob,
    responses((status = 201, description = "Queued", body = JobView),
        (status = 400, description = "Bad kind or parameters (`invalid_request`, naming the field)", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`upload_not_found`", body = ApiError)))]
pub async fn submit_job(_key: AdminKey, State(service): State<ForecastService>, Json(req): Json<SubmitJob>) -> Result<(StatusCode, Json<JobView>), ServiceError> {
    Ok((StatusCode::CREATED, Json(service.do_submit_job(req).await?)))
}

/// Filters of the job list.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct JobQuery {
    /// `label`, `train`, `evaluate`, `pipeline`, `sweep`.
    pub kind: Option<String>,
    /// `queued`, `running`, `succeeded`, `failed`, `cancelled`.
    pub state: Option<String>,
    /// Only jobs on this upload.
    pub upload_id: Option<String>,
    /// Created at or after (ms since the epoch).
    pub since_ms: Option<i64>,
    /// Most rows (default 100, at most 1000).
    pub limit: Option<u32>,
}

/// List jobs with filters, newest first.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(JobQuery),
    responses((status = 200, description = "Jobs", body = Vec<JobView>),
        (status = 400, description = "Bad filter", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError)))]
pub async fn list_jobs(_key: AdminKey, State(service): State<ForecastService>, ApiQuery(q): ApiQuery<JobQuery>) -> Result<Json<Vec<JobView>>, ServiceError> {
    let filter = RunFilter { kind: q.kind, state: q.state, upload_id: q.upload_id, since_ms: q.since_ms, model_version: None, limit: q.limit };
    Ok(Json(service.do_list_jobs(&filter).await?))
}

/// List runs with filters (job kind, state, upload, time, model version), newest first.
#[utoipa::path(get, path = "/v1/runs", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(RunFilter),
    responses((status = 200, description = "Runs (without series, logs and sweep points: see `GET /v1/runs/{job_id}`)", body = Vec<RunSummary>),
        (status = 400, description = "Bad filter", body = ApiError),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError)))]
pub async fn list_runs(_key: AdminKey, State(service): State<ForecastService>, ApiQuery(q): ApiQuery<RunFilter>) -> Result<Json<Vec<RunSummary>>, ServiceError> {
    Ok(Json(service.do_list_runs(&q).await?))
}

/// Get a job and its progress.
#[utoipa::path(get, path = "/v1/jobs/{job_id}", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(("job_id" = String, Path, description = "Job id")),
    responses((status = 200, description = "The job", body = JobView),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`job_not_found`", body = ApiError)))]
pub async fn get_job(_key: AdminKey, State(service): State<ForecastService>, Path(id): Path<String>) -> Result<Json<JobView>, ServiceError> {
    Ok(Json(service.do_get_job(&id).await?))
}

/// Cancel a job (queued: at once; running: at the worker's next check).
#[utoipa::path(post, path = "/v1/jobs/{job_id}/cancel", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(("job_id" = String, Path, description = "Job id")),
    responses((status = 200, description = "The job after the request", body = JobView),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`job_not_found`", body = ApiError)))]
pub async fn cancel_job(_key: AdminKey, State(service): State<ForecastService>, Path(id): Path<String>) -> Result<Json<JobView>, ServiceError> {
    Ok(Json(service.do_cancel_job(&id).await?))
}

/// A job's run: parameters, code version, inputs, outputs, metrics, series, logs.
#[utoipa::path(get, path = "/v1/runs/{job_id}", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(("job_id" = String, Path, description = "Job id")),
    responses((status = 200, description = "The run", body = RunView),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`job_not_found`", body = ApiError)))]
pub async fn get_run(_key: AdminKey, State(service): State<ForecastService>, Path(id): Path<String>) -> Result<Json<RunView>, ServiceError> {
    Ok(Json(service.do_get_run(&id).await?))
}

/// The two runs to compare.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
pub struct CompareQuery {
    pub a: String,
    pub b: String,
}

/// Compare two runs' metrics (every numeric metric, `b − a`).
#[utoipa::path(get, path = "/v1/runs/compare", tag = "jobs", security(("bearer" = []), ("api_key" = [])),
    params(CompareQuery),
    responses((status = 200, description = "The comparison", body = RunComparison),
        (status = 401, description = "Missing or invalid API key", body = ApiError),
        (status = 403, description = "Not an admin key", body = ApiError),
        (status = 404, description = "`job_not_found`", body = ApiError)))]
pub async fn compare_runs(_key: AdminKey, State(service): State<ForecastService>, ApiQuery(q): ApiQuery<CompareQuery>) -> Result<Json<RunComparison>, ServiceError> {
    Ok(Json(service.do_compare_runs(&q.a, &q.b).await?))
}
