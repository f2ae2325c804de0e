//! The `jobs` table: the job queue, its leases and progress.
//!
//! Life of a job: `queued` → (claimed) `running` → `succeeded` | `failed` |
//! `cancelled`; a failed attempt that may be retried goes back to `queued`
//! with a later `run_after_ms` (back-off).
//!
//! * **Claims** are one `UPDATE … RETURNING` that sets a fresh random lease
//!   token, so two workers never hold the same job (on PostgreSQL the inner
//!   `SELECT` gains `FOR UPDATE SKIP LOCKED`).
//! * **Fencing**: every later write of the worker ([`Store::heartbeat`],
//!   [`Store::set_progress`], [`Store::save_checkpoint`], [`Store::finish_job`],
//!   and the fenced writes of [`crate::runs`]) names that token; once the
//!   lease expired and another worker re-claimed the job, the old worker's
//!   writes change nothing and it learns that it lost the lease.
//! * **Expiry**: [`Store::reap_expired`] puts running jobs whose lease ran
//!   out (the worker died: kill -9, power loss) back in the queue — or fails
//!   them when their attempts are used up, or cancels them when a cancel
//!   was requested.

use std::fmt;
use std::str::FromStr;

use crate::{Store, StoreError, now_ms, random_hex};

/// What a job does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobKind {
    Label,
    Train,
    Evaluate,
    Pipeline,
    Sweep,
}

/// Where a job is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

macro_rules! text_enum {
    ($ty:ident, $what:literal, $($variant:ident = $text:literal),+) => {
        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];
            /// The name as stored and as the API spells it.
            pub const fn as_str(self) -> &'static str {
                match self { $($ty::$variant => $text),+ }
            }
        }
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }
        impl FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($text => Ok($ty::$variant),)+
                    other => Err(format!(
                        concat!("unknown ", $what, " `{}`: expected one of {}"),
                        other,
                        [$($text),+].join(", ")
                    )),
                }
            }
        }
    };
}

text_enum!(JobKind, "job kind", Label = "label", Train = "train", Evaluate = "evaluate", Pipeline = "pipeline", Sweep = "sweep");
text_enum!(JobState, "job state", Queued = "queued", Running = "running", Succeeded = "succeeded", Failed = "failed", Cancelled = "cancelled");

impl JobState {
    /// True for `succeeded`, `failed` and `cancelled`.
    pub const fn is_terminal(self) -> bool {
        matches!(self, Self::Succeeded | Self::Failed | Self::Cancelled)
    }
}

/// A job to enqueue.
#[derive(Clone, Debug, PartialEq)]
pub struct NewJob {
    pub kind: JobKind,
    /// Kind-specific parameters (validated by the caller).
    pub params: serde_json::Value,
    /// The upload the job works on, if any.
    pub upload_id: Option<String>,
    /// Claims allowed before the job fails for good (≥ 1).
    pub max_attempts: u32,
}

/// Progress of a running job: stage, percent of the whole job, message.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JobProgress {
    pub stage: String,
    /// 0–100 over the whole job.
    pub percent: f64,
    pub message: String,
}

/// A job as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct JobRecord {
    pub id: String,
    pub kind: JobKind,
    pub state: JobState,
    pub params: serde_json::Value,
    pub upload_id: Option<String>,
    pub attempts: u32,
    pub max_attempts: u32,
    pub run_after_ms: i64,
    pub lease_owner: Option<String>,
    pub lease_expires_ms: Option<i64>,
    pub cancel_requested: bool,
    pub progress: JobProgress,
    /// Completed steps and their outputs (what a retry resumes from).
    pub checkpoint: serde_json::Value,
    /// Why the last attempt failed, if it did.
    pub error: Option<String>,
    pub created_at_ms: i64,
    pub started_at_ms: Option<i64>,
    pub finished_at_ms: Option<i64>,
    pub updated_at_ms: i64,
}

/// A claimed job and the lease token every later write must name.
#[derive(Clone, Debug, PartialEq)]
pub struct Claim {
    pub job: JobRecord,
    pub token: String,
}

/// Filters of [`Store::list_jobs`]; `None` matches everything.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JobFilter {
    pub kind: Option<JobKind>,
    pub state: Option<JobState>,
    /// Only jobs created at or after this time (ms since the epoch).
    pub since_ms: Option<i64>,
    /// Only jobs on this upload.
    pub upload_id: Option<String>,
    /// Most rows returned (newest first); 0 means 100.
    pub limit: u32,
}

/// How an attempt ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Succeeded,
    /// Failed for good, with the reason.
    Failed(String),
    Cancelled,
}

/// What [`Store::reap_expired`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reaped {
    pub requeued: u32,
    pub failed: u32,
    pub cancelled: u32,
}

pub(crate) const JOB_COLUMNS: &str = "id, kind, state, params_json, upload_id, attempts, max_attempts, run_after_ms, \
     lease_owner, lease_expires_ms, cancel_requested, stage, percent, message, checkpoint_json, error, \
     created_at_ms, started_at_ms, finished_at_ms, updated_at_ms";

#[derive(sqlx::FromRow)]
struct JobRow {
    id: String,
    kind: String,
    state: String,
    params_json: String,
    upload_id: Option<String>,
    attempts: i64,
    max_attempts: i64,
    run_after_ms: i64,
    lease_owner: Option<String>,
    lease_expires_ms: Option<i64>,
    cancel_requested: bool,
    stage: String,
    percent: f64,
    message: String,
    checkpoint_json: String,
    error: Option<String>,
    created_at_ms: i64,
    started_at_ms: Option<i64>,
    finished_at_ms: Option<i64>,
    updated_at_ms: i64,
}

pub(crate) fn parse_json(what: &'static str, key: &str, text: &str) -> Result<serde_json::Value, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt { what, key: key.to_owned(), problem: e.to_string() })
}

impl TryFrom<JobRow> for JobRecord {
    type Error = StoreError;
    fn try_from(r: JobRow) -> Result<Self, StoreError> {
        let corrupt = |what, problem: String| StoreError::Corrupt { what, key: r.id.clone(), problem };
        Ok(Self {
            kind: r.kind.parse().map_err(|e| corrupt("jobs.kind", e))?,
            state: r.state.parse().map_err(|e| corrupt("jobs.state", e))?,
            params: parse_json("jobs.params_json", &r.id, &r.params_json)?,
            checkpoint: parse_json("jobs.checkpoint_json", &r.id, &r.checkpoint_json)?,
            attempts: u32::try_from(r.attempts).unwrap_or(0),
            max_attempts: u32::try_from(r.max_attempts).unwrap_or(1),
            progress: JobProgress { stage: r.stage, percent: r.percent, message: r.message },
            id: r.id,
            upload_id: r.upload_id,
            run_after_ms: r.run_after_ms,
            lease_owner: r.lease_owner,
            lease_expires_ms: r.lease_expires_ms,
            cancel_requested: r.cancel_requested,
            error: r.error,
            created_at_ms: r.created_at_ms,
            started_at_ms: r.started_at_ms,
            finished_at_ms: r.finished_at_ms,
            updated_at_ms: r.updated_at_ms,
        })
    }
}

impl Store {
    /// Enqueues a job (claimable at once).
    pub async fn insert_job(&self, job: &NewJob) -> Result<JobRecord, StoreError> {
        let id = format!("job_{}", random_hex(8));
        let now = now_ms();
        sqlx::query(
            "INSERT INTO jobs (id, kind, state, params_json, upload_id, max_attempts, run_after_ms, created_at_ms, updated_at_ms) \
             VALUES (?, ?, 'queued', ?, ?, ?, ?, ?, ?)",
        )
        .bind(&id)
        .bind(job.kind.as_str())
        .bind(job.params.to_string())
        .bind(&job.upload_id)
        .bind(i64::from(job.max_attempts.max(1)))
        .bind(now)
        .bind(now)
        .bind(now)
        .execute(self.pool())
        .await?;
        self.get_job(&id).await?.ok_or_else(|| StoreError::Corrupt { what: "jobs", key: id, problem: "vanished after insert".into() })
    }

    pub async fn get_job(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let row: Option<JobRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?")))
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        row.map(JobRecord::try_from).transpose()
    }

    /// Jobs matching `filter`, newest first.
    pub async fn list_jobs(&self, filter: &JobFilter) -> Result<Vec<JobRecord>, StoreError> {
        let limit = if filter.limit == 0 { 100 } else { filter.limit.min(1000) };
        let rows: Vec<JobRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE (? IS NULL OR kind = ?) AND (? IS NULL OR state = ?) \
             AND (? IS NULL OR upload_id = ?) AND created_at_ms >= ? ORDER BY created_at_ms DESC, id DESC LIMIT ?"
        )))
        .bind(filter.kind.map(JobKind::as_str))
        .bind(filter.kind.map(JobKind::as_str))
        .bind(filter.state.map(JobState::as_str))
        .bind(filter.state.map(JobState::as_str))
        .bind(filter.upload_id.as_deref())
        .bind(filter.upload_id.as_deref())
        .bind(filter.since_ms.unwrap_or(i64::MIN))
        .bind(i64::from(limit))
        .fetch_all(self.pool())
        .await?;
        rows.into_iter().map(JobRecord::try_from).collect()
    }

    /// Requests cancellation: a queued job is cancelled at once, a running
    /// one is flagged (its worker stops it at the next check). `None` when
    /// no such job exists; a finished job is returned unchanged.
    pub async fn request_cancel(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let now = now_ms();
        sqlx::query(
            "UPDATE jobs SET \
               cancel_requested = CASE WHEN state IN ('queued', 'running') THEN 1 ELSE cancel_requested END, \
               finished_at_ms = CASE WHEN state = 'queued' THEN ? ELSE finished_at_ms END, \
               message = CASE WHEN state = 'queued' THEN 'cancelled before it started' ELSE message END, \
               state = CASE WHEN state = 'queued' THEN 'cancelled' ELSE state END, \
               updated_at_ms = ? \
             WHERE id = ?",
        )
        .bind(now)
        .bind(now)
        .bind(id)
        .execute(self.pool())
        .await?;
        self.get_job(id).await
    }

    /// Claims the oldest claimable queued job for `worker_id` with a lease of
    /// `lease_ms`. Exactly one concurrent caller gets a given job.
    pub async fn claim_job(&self, worker_id: &str, lease_ms: i64) -> Result<Option<Claim>, StoreError> {
        let now = now_ms();
        let token = random_hex(16);
        // PostgreSQL: `... WHERE id = (SELECT id FROM jobs WHERE ... ORDER BY ... LIMIT 1 FOR UPDATE SKIP LOCKED)`.
        let row: Option<JobRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "UPDATE jobs SET state = 'running', lease_owner = ?, lease_token = ?, lease_expires_ms = ?, \
               attempts = attempts + 1, started_at_ms = COALESCE(started_at_ms, ?), updated_at_ms = ? \
             WHERE id = (SELECT id FROM jobs WHERE state = 'queued' AND run_after_ms <= ? \
                         ORDER BY run_after_ms, created_at_ms, id LIMIT 1) \
               AND state = 'queued' \
             RETURNING {JOB_COLUMNS}"
        )))
        .bind(worker_id)
        .bind(&token)
        .bind(now + lease_ms)
        .bind(now)
        .bind(now)
        .bind(now)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.map(JobRecord::try_from).transpose()?.map(|job| Claim { job, token }))
    }

    /// Extends the lease; `Ok(None)` when the lease is lost (expired and
    /// re-claimed, or the job was finished by someone else), else whether
    /// a cancel was requested.
    pub async fn heartbeat(&self, id: &str, token: &str, lease_ms: i64) -> Result<Option<bool>, StoreError> {
        let now = now_ms();
        let row: Option<(bool,)> = sqlx::query_as(
            "UPDATE jobs SET lease_expires_ms = ?, updated_at_ms = ? \
             WHERE id = ? AND lease_token = ? AND state = 'running' RETURNING cancel_requested",
        )
        .bind(now + lease_ms)
        .bind(now)
        .bind(id)
        .bind(token)
        .fetch_optional(self.pool())
        .await?;
        Ok(row.map(|(c,)| c))
    }

    /// Records progress; `false` when the lease is lost.
    pub async fn set_progress(&self, id: &str, token: &str, progress: &JobProgress) -> Result<bool, StoreError> {
        let done = sqlx::query(
            "UPDATE jobs SET stage = ?, percent = ?, message = ?, updated_at_ms = ? \
             WHERE id = ? AND lease_token = ? AND state = 'running'",
        )
        .bind(&progress.stage)
        .bind(progress.percent.clamp(0.0, 100.0))
        .bind(&progress.message)
        .bind(now_ms())
        .bind(id)
        .bind(token)
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Replaces the checkpoint; `false` when the lease is lost.
    pub async fn save_checkpoint(&self, id: &str, token: &str, checkpoint: &serde_json::Value) -> Result<bool, StoreError> {
        let done = sqlx::query(
            "UPDATE jobs SET checkpoint_json = ?, updated_at_ms = ? WHERE id = ? AND lease_token = ? AND state = 'running'",
        )
        .bind(checkpoint.to_string())
        .bind(now_ms())
        .bind(id)
        .bind(token)
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Ends the attempt for good; `false` when the lease is lost (then
    /// nothing changes: another worker owns the job).
    pub async fn finish_job(&self, id: &str, token: &str, outcome: &Outcome) -> Result<bool, StoreError> {
        let now = now_ms();
        let (state, error, percent) = match outcome {
            Outcome::Succeeded => ("succeeded", None, Some(100.0)),
            Outcome::Failed(reason) => ("failed", Some(reason.as_str()), None),
            Outcome::Cancelled => ("cancelled", None, None),
        };
        let done = sqlx::query(
            "UPDATE jobs SET state = ?, error = COALESCE(?, error), percent = COALESCE(?, percent), \
               finished_at_ms = ?, updated_at_ms = ?, lease_owner = NULL, lease_token = NULL, lease_expires_ms = NULL \
             WHERE id = ? AND lease_token = ? AND state = 'running'",
        )
        .bind(state)
        .bind(error)
        .bind(percent)
        .bind(now)
        .bind(now)
        .bind(id)
        .bind(token)
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Puts the job back in the queue after a failed attempt, claimable from
    /// `run_after_ms`; `false` when the lease is lost.
    pub async fn retry_later(&self, id: &str, token: &str, error: &str, run_after_ms: i64) -> Result<bool, StoreError> {
        let done = sqlx::query(
            "UPDATE jobs SET state = 'queued', error = ?, run_after_ms = ?, updated_at_ms = ?, \
               lease_owner = NULL, lease_token = NULL, lease_expires_ms = NULL \
             WHERE id = ? AND lease_token = ? AND state = 'running'",
        )
        .bind(error)
        .bind(run_after_ms)
        .bind(now_ms())
        .bind(id)
        .bind(token)
        .execute(self.pool())
        .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Handles running jobs whose lease expired: cancelled if a cancel was
    /// requested, failed if their attempts are used up, else re-queued with
    /// `backoff_ms(attempts)` of delay. Each row is updated under its old
    /// token, so a concurrent reaper or a late heartbeat cannot double it.
    pub async fn reap_expired(&self, backoff_ms: impl Fn(u32) -> i64) -> Result<Reaped, StoreError> {
        let now = now_ms();
        let expired: Vec<(String, String, i64, i64, bool)> = sqlx::query_as(
            "SELECT id, lease_token, attempts, max_attempts, cancel_requested FROM jobs \
             WHERE state = 'running' AND lease_expires_ms < ? AND lease_token IS NOT NULL",
        )
        .bind(now)
        .fetch_all(self.pool())
        .await?;
        let mut reaped = Reaped::default();
        for (id, token, attempts, max_attempts, cancel) in expired {
            let attempts = u32::try_from(attempts).unwrap_or(0);
            let ok = if cancel {
                reaped.cancelled += 1;
                self.finish_job(&id, &token, &Outcome::Cancelled).await?
            } else if i64::from(attempts) >= max_attempts {
                reaped.failed += 1;
                let reason = format!("the worker's lease expired (worker presumed dead) and all {attempts} attempts are used up");
                self.finish_job(&id, &token, &Outcome::Failed(reason)).await?
            } else {
                reaped.requeued += 1;
                let reason = "the worker's lease expired (worker presumed dead); retrying from the last checkpoint";
                self.retry_later(&id, &token, reason, now + backoff_ms(attempts)).await?
            };
            if !ok {
                tracing::debug!(job_id = %id, "expired lease already handled elsewhere");
            }
        }
        Ok(reaped)
    }
}
