//! Jobs and runs (role admin): submit (parameters validated by
//! `uavcast_store::JobParams`), list with filters (kind, state, since),
//! progress, cancel, a run's record, and two runs compared. The worker
//! (`uavcast-worker`) executes the jobs from the same tables.

use uavcast_store::{JobFilter, JobKind, JobParams, JobState, NewJob, compare_metrics};

use super::ForecastService;
use super::job_types::{JobView, MetricDeltaView, RunComparison, RunView, SubmitJob};
use crate::error::ServiceError;

/// Attempts a job gets unless the request says otherwise.
pub const DEFAULT_MAX_ATTEMPTS: u32 = 3;

fn invalid(m: impl Into<String>) -> ServiceError {
    ServiceError::InvalidRequest(m.into())
}

impl ForecastService {
    pub async fn do_submit_job(&self, req: SubmitJob) -> Result<JobView, ServiceError> {
        let kind: JobKind = req.kind.parse().map_err(|e: String| invalid(format!("kind: {e}")))?;
        JobParams::parse(kind, &req.params).map_err(invalid)?;
        if self.store().get_upload(&req.upload_id).await?.is_none() {
            return Err(ServiceError::UploadNotFound(req.upload_id));
        }
        let params = if req.params.is_null() { serde_json::json!({}) } else { req.params };
        let max_attempts = req.max_attempts.unwrap_or(DEFAULT_MAX_ATTEMPTS);
        if !(1..=20).contains(&max_attempts) {
            return Err(invalid(format!("max_attempts: expected 1–20, got {max_attempts}")));
        }
        let job = NewJob { kind, params, upload_id: Some(req.upload_id), max_attempts };
        Ok(self.store().insert_job(&job).await?.into())
    }

    /// `kind`, `state`: names or empty; `since_ms`: created at or after.
    pub async fn do_list_jobs(&self, kind: Option<&str>, state: Option<&str>, since_ms: Option<i64>, limit: Option<u32>) -> Result<Vec<JobView>, ServiceError> {
        let kind = kind.filter(|k| !k.is_empty()).map(str::parse::<JobKind>).transpose().map_err(|e| invalid(format!("kind: {e}")))?;
        let state = state.filter(|s| !s.is_empty()).map(str::parse::<JobState>).transpose().map_err(|e| invalid(format!("state: {e}")))?;
        let filter = JobFilter { kind, state, since_ms, limit: limit.unwrap_or(100) };
        Ok(self.store().list_jobs(&filter).await?.into_iter().map(JobView::from).collect())
    }

    pub async fn do_get_job(&self, id: &str) -> Result<JobView, ServiceError> {
        self.store().get_job(id).await?.map(JobView::from).ok_or_else(|| ServiceError::JobNotFound(id.to_owned()))
    }

    /// Cancels a queued job at once; flags a running one (its worker stops it promptly).
    pub async fn do_cancel_job(&self, id: &str) -> Result<JobView, ServiceError> {
        self.store().request_cancel(id).await?.map(JobView::from).ok_or_else(|| ServiceError::JobNotFound(id.to_owned()))
    }

    pub async fn do_get_run(&self, id: &str) -> Result<RunView, ServiceError> {
        let job = self.do_get_job(id).await?;
        let store = self.store();
        let run = store.get_run(id).await?;
        let empty = || serde_json::json!({});
        let to_json = |v: Result<serde_json::Value, serde_json::Error>| v.map_err(|e| ServiceError::Internal(e.to_string()));
        Ok(RunView {
            job,
            code_version: run.as_ref().map(|r| r.code_version.clone()),
            inputs: run.as_ref().map_or_else(empty, |r| r.inputs.clone()),
            outputs: run.as_ref().map_or_else(empty, |r| r.outputs.clone()),
            metrics: run.as_ref().map_or_else(empty, |r| r.metrics.clone()),
            series: to_json(serde_json::to_value(store.run_series(id).await?))?,
            logs: to_json(serde_json::to_value(store.run_logs(id, 200).await?))?,
            sweep: to_json(serde_json::to_value(store.sweep_points(id).await?))?,
        })
    }

    pub async fn do_compare_runs(&self, a: &str, b: &str) -> Result<RunComparison, ServiceError> {
        let (ra, rb) = (self.do_get_run(a).await?, self.do_get_run(b).await?);
        let metrics = compare_metrics(&ra.metrics, &rb.metrics)
            .into_iter()
            .map(|d| MetricDeltaView { path: d.path, a: d.a, b: d.b, delta: d.delta })
            .collect();
        Ok(RunComparison { a: a.to_owned(), b: b.to_owned(), metrics })
    }
}
