//! The values of the upload, job and run operations, as both transports send
//! them (REST JSON with these schemas; gRPC carries the same fields).

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use uavcast_store::{JobRecord, UploadRecord};

/// A validated upload.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UploadView {
    /// `upl_` + 16 hex digits.
    pub id: String,
    pub name: String,
    pub log_sha256: String,
    pub log_bytes: u64,
    pub rig_sha256: String,
    pub camchain_sha256: String,
    /// The log's channels: `[{topic, schema_name, message_count}]`.
    #[schema(value_type = Vec<Object>)]
    pub channels: serde_json::Value,
    pub created_at_ms: i64,
}

impl From<UploadRecord> for UploadView {
    fn from(r: UploadRecord) -> Self {
        Self {
            id: r.id,
            name: r.name,
            log_sha256: r.log_sha256,
            log_bytes: r.log_bytes,
            rig_sha256: r.rig_sha256,
            camchain_sha256: r.camchain_sha256,
            channels: r.channels,
            created_at_ms: r.created_at_ms,
        }
    }
}

/// A job to enqueue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SubmitJob {
    /// `label`, `train`, `evaluate`, `pipeline` or `sweep`.
    pub kind: String,
    pub upload_id: String,
    /// Kind-specific parameters: `{"label": {"tau_mps", "lambda", "k", "align", "temporal_knn"},
    /// "sweep": {"tau_mps": [..], "lambda": [..], "k": [..]}, "until_ns", "from_ns", "from_scratch", "model_version",
    /// "training": {"model": "default"|"tiny"|"tiny-transformer", "steps", "batch_size", "seed"}}`.
    #[serde(default)]
    #[schema(value_type = Object)]
    pub params: serde_json::Value,
    /// Attempts before the job fails for good (default 3, at most 20).
    #[serde(default)]
    pub max_attempts: Option<u32>,
}

/// A job and its progress.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct JobView {
    pub id: String,
    pub kind: String,
    /// `queued`, `running`, `succeeded`, `failed` or `cancelled`.
    pub state: String,
    #[schema(value_type = Object)]
    pub params: serde_json::Value,
    pub upload_id: Option<String>,
    pub attempts: u32,
    pub max_attempts: u32,
    /// Current stage (e.g. `label`, `sweep-3`).
    pub stage: String,
    /// 0–100 over the whole job.
    pub percent: f64,
    pub message: String,
    pub cancel_requested: bool,
    /// Worker holding the lease while running.
    pub lease_owner: Option<String>,
    /// Why the job (or its last attempt) failed.
    pub error: Option<String>,
    pub created_at_ms: i64,
    pub started_at_ms: Option<i64>,
    pub finished_at_ms: Option<i64>,
    pub updated_at_ms: i64,
}

impl From<JobRecord> for JobView {
    fn from(j: JobRecord) -> Self {
        Self {
            id: j.id,
            kind: j.kind.as_str().to_owned(),
            state: j.state.as_str().to_owned(),
            params: j.params,
            upload_id: j.upload_id,
            attempts: j.attempts,
            max_attempts: j.max_attempts,
            stage: j.progress.stage,
            percent: j.progress.percent,
            message: j.progress.message,
            cancel_requested: j.cancel_requested,
            lease_owner: j.lease_owner,
            error: j.error,
            created_at_ms: j.created_at_ms,
            started_at_ms: j.started_at_ms,
            finished_at_ms: j.finished_at_ms,
            updated_at_ms: j.updated_at_ms,
        }
    }
}

/// Everything recorded about a job's run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RunView {
    pub job: JobView,
    /// Crate version + git hash (`unknown` when not built from git).
    pub code_version: Option<String>,
    /// Input digests.
    #[schema(value_type = Object)]
    pub inputs: serde_json::Value,
    /// Artefact keys, model version, per step.
    #[schema(value_type = Object)]
    pub outputs: serde_json::Value,
    /// Metrics per step (`evaluate` holds metrics.json).
    #[schema(value_type = Object)]
    pub metrics: serde_json::Value,
    /// Series points `{series, step, value}` (loss curves, sweep values).
    #[schema(value_type = Vec<Object>)]
    pub series: serde_json::Value,
    /// Last log lines `{seq, at_ms, level, message}`.
    #[schema(value_type = Vec<Object>)]
    pub logs: serde_json::Value,
    /// Sweep settings and their metrics `{idx, params, metrics, created_at_ms}`.
    #[schema(value_type = Vec<Object>)]
    pub sweep: serde_json::Value,
}

/// Filters of the job and run lists; `None` or empty matches everything.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct RunFilter {
    /// `label`, `train`, `evaluate`, `pipeline`, `sweep`.
    pub kind: Option<String>,
    /// `queued`, `running`, `succeeded`, `failed`, `cancelled`.
    pub state: Option<String>,
    /// Only jobs on this upload.
    pub upload_id: Option<String>,
    /// Created at or after (ms since the epoch).
    pub since_ms: Option<i64>,
    /// Runs only: the model a step trained, evaluated or registered (`sha256:…`).
    pub model_version: Option<String>,
    /// Most rows (default 100, at most 1000).
    pub limit: Option<u32>,
}

/// A run in a list: its job, code version, inputs, outputs and metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RunSummary {
    pub job: JobView,
    pub code_version: Option<String>,
    #[schema(value_type = Object)]
    pub inputs: serde_json::Value,
    #[schema(value_type = Object)]
    pub outputs: serde_json::Value,
    #[schema(value_type = Object)]
    pub metrics: serde_json::Value,
}

/// One metric of two runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MetricDeltaView {
    /// JSON pointer into the runs' metrics; metrics.json rows are keyed by method.
    pub path: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    /// `b − a`.
    pub delta: Option<f64>,
}

/// Two runs' metrics compared.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RunComparison {
    pub a: String,
    pub b: String,
    pub metrics: Vec<MetricDeltaView>,
}
