//! Jobs and runs (role admin): submit (parameters validated by
//! `uavcast_store::JobParams`), list with filters (kind, state, since),
//! progress, cancel, a run's record, and two runs compared. The worker
//! (`uavcast-worker`) executes the jobs from the same tables.

use uavcast_store::{JobFilter, JobKind, JobParams, JobState, NewJob, compare_metrics};

use super::ForecastService;
use super::job_types::{JobView, MetricDeltaView, RunComparison, RunFilter, RunSummary, RunView, SubmitJob};
use crate::error::ServiceError;

/// Attempts a job gets unless the request says otherwise.
pub const DEFAULT_MAX_ATTEMPTS: u32 = 3;

fn invalid(m: impl Into<String>) -> ServiceError {
    ServiceError::InvalidRequest(m.into())
}

fn job_filter(f: &RunFilter) -> Result<JobFilter, ServiceError> {
    let kind = f.kind.as_deref().filter(|k| !k.is_empty()).map(str::parse::<JobKind>).transpose().map_err(|e| invalid(format!("kind: {e}")))?;
    let state = f.state.as_deref().filter(|s| !s.is_empty()).map(str::parse::<JobState>).transpose().map_err(|e| invalid(format!("state: {e}")))?;
    if let Some(l) = f.limit
        && l > 1000
    {
        return Err(invalid(format!("limit: expected at most 1000, got {l}")));
    }
    let upload_id = f.upload_id.clone().filter(|u| !u.is_empty());
    Ok(JobFilter { kind, state, since_ms: f.since_ms, upload_id, limit: f.limit.unwrap_or(100) })
}

/// Whether a run's outputs name `version` as the model of one of its steps.
fn mentions_model(outputs: &serde_json::Value, version: &str) -> bool {
    outputs.as_object().is_some_and(|steps| {
        steps.values().any(|o| o.get("model_version").and_then(serde_json::Value::as_str) == Some(version))
    })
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

    /// `kind`, `state`, `upload_id`: names or empty; `since_ms`: created at or after.
    pub async fn do_list_jobs(&self, filter: &RunFilter) -> Result<Vec<JobView>, ServiceError> {
        Ok(self.store().list_jobs(&job_filter(filter)?).await?.into_iter().map(JobView::from).collect())
    }

    /// Runs with the job filters plus `model_version` (the model a run
    /// trained, evaluated or registered), newest first; without their
    /// series, logs and sweep points (see [`Self::do_get_run`]).
    pub async fn do_list_runs(&self, filter: &RunFilter) -> Result<Vec<RunSummary>, ServiceError> {
        let want = filter.model_version.as_deref().filter(|v| !v.is_empty());
        let mut jf = job_filter(filter)?;
        if want.is_some() {
            // The model filter is applied after the query: look further back.
            jf.limit = 1000;
        }
        let limit = match filter.limit {
            Some(0) | None => 100,
            Some(n) => n.min(1000),
        } as usize;
        let runs = self.store().list_runs(&jf).await?;
        Ok(runs
            .into_iter()
            .filter(|(_, run)| want.is_none_or(|v| run.as_ref().is_some_and(|r| mentions_model(&r.outputs, v))))
            .take(limit)
            .map(|(job, run)| RunSummary {
                job: job.into(),
                code_version: run.as_ref().map(|r| r.code_version.clone()),
                inputs: run.as_ref().map_or_else(|| serde_json::json!({}), |r| r.inputs.clone()),
                outputs: run.as_ref().map_or_else(|| serde_json::json!({}), |r| r.outputs.clone()),
                metrics: run.as_ref().map_or_else(|| serde_json::json!({}), |r| r.metrics.clone()),
            })
            .collect())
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
