//! `pub async fn` helpers behind the `uavcast jobs …` commands (the CLI
//! opens the store with [`crate::open_store`] and prints what these return;
//! the server's REST/gRPC routes do the same operations on the same tables).

use serde::Serialize;
use uavcast_store::{
    JobFilter, JobKind, JobParams, JobRecord, MetricDelta, NewJob, RunLogLine, RunRecord, SeriesPoint, Store, SweepPoint,
    compare_metrics,
};

use crate::WorkerError;

/// Attempts a job gets unless told otherwise.
pub const DEFAULT_MAX_ATTEMPTS: u32 = 3;

/// Enqueues a `kind` job on `upload_id` with `params` (checked first).
pub async fn submit_job(store: &Store, kind: JobKind, upload_id: &str, params: serde_json::Value, max_attempts: Option<u32>) -> Result<JobRecord, WorkerError> {
    JobParams::parse(kind, &params).map_err(WorkerError::Invalid)?;
    if store.get_upload(upload_id).await?.is_none() {
        return Err(WorkerError::NotFound(format!("upload `{upload_id}`")));
    }
    let params = if params.is_null() { serde_json::json!({}) } else { params };
    let job = NewJob { kind, params, upload_id: Some(upload_id.to_owned()), max_attempts: max_attempts.unwrap_or(DEFAULT_MAX_ATTEMPTS).clamp(1, 20) };
    Ok(store.insert_job(&job).await?)
}

/// Jobs matching `filter`, newest first (`uavcast jobs list`).
pub async fn list_jobs(store: &Store, filter: &JobFilter) -> Result<Vec<JobRecord>, WorkerError> {
    Ok(store.list_jobs(filter).await?)
}

/// One job with its progress (`uavcast jobs show`).
pub async fn job_status(store: &Store, job_id: &str) -> Result<JobRecord, WorkerError> {
    store.get_job(job_id).await?.ok_or_else(|| WorkerError::NotFound(format!("job `{job_id}`")))
}

/// Requests cancellation (`uavcast jobs cancel`).
pub async fn cancel_job(store: &Store, job_id: &str) -> Result<JobRecord, WorkerError> {
    store.request_cancel(job_id).await?.ok_or_else(|| WorkerError::NotFound(format!("job `{job_id}`")))
}

/// Everything recorded about a job's run.
#[derive(Clone, Debug, Serialize)]
pub struct RunReport {
    pub job_id: String,
    pub code_version: Option<String>,
    pub inputs: serde_json::Value,
    pub outputs: serde_json::Value,
    pub metrics: serde_json::Value,
    pub series: Vec<SeriesPoint>,
    pub logs: Vec<RunLogLine>,
    pub sweep: Vec<SweepPoint>,
}

/// The run of a job (`uavcast jobs run`), with its last `log_lines` lines.
pub async fn run_report(store: &Store, job_id: &str, log_lines: u32) -> Result<RunReport, WorkerError> {
    job_status(store, job_id).await?;
    let run: Option<RunRecord> = store.get_run(job_id).await?;
    let (code_version, inputs, outputs, metrics) = match run {
        Some(r) => (Some(r.code_version), r.inputs, r.outputs, r.metrics),
        None => (None, serde_json::json!({}), serde_json::json!({}), serde_json::json!({})),
    };
    Ok(RunReport {
        job_id: job_id.to_owned(),
        code_version,
        inputs,
        outputs,
        metrics,
        series: store.run_series(job_id).await?,
        logs: store.run_logs(job_id, log_lines).await?,
        sweep: store.sweep_points(job_id).await?,
    })
}

/// Every numeric metric of two runs side by side (`uavcast jobs compare A B`).
pub async fn compare_runs(store: &Store, a: &str, b: &str) -> Result<Vec<MetricDelta>, WorkerError> {
    let ra = run_report(store, a, 1).await?;
    let rb = run_report(store, b, 1).await?;
    Ok(compare_metrics(&ra.metrics, &rb.metrics))
}
