//! Runs: what each job ran with and produced — `runs` (code version,
//! input digests, outputs, metrics), `run_series` (loss curves and other
//! per-step values), `run_logs`, `sweep_points` — and `model_evaluations`.
//!
//! A worker's writes are *fenced*: each opens a transaction whose first
//! statement touches the job row under the caller's lease token, so a worker
//! that lost its lease writes nothing ([`StoreError::LeaseLost`]). Series,
//! logs and sweep points have natural keys, so a retried step overwrites or
//! skips instead of duplicating.

use sqlx::{Sqlite, Transaction};

use crate::jobs::parse_json;
use crate::{Store, StoreError, now_ms};

/// The run of one job.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub job_id: String,
    pub code_version: String,
    pub inputs: serde_json::Value,
    pub outputs: serde_json::Value,
    pub metrics: serde_json::Value,
    pub updated_at_ms: i64,
}

/// One point of a series.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeriesPoint {
    pub series: String,
    pub step: i64,
    pub value: f64,
}

/// One log line of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunLogLine {
    pub seq: i64,
    pub at_ms: i64,
    pub level: String,
    pub message: String,
}

/// One setting of a sweep and its metrics.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepPoint {
    pub idx: u32,
    pub params: serde_json::Value,
    pub metrics: serde_json::Value,
    pub created_at_ms: i64,
}

/// One numeric metric in two runs (`path` is a JSON pointer into metrics).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricDelta {
    pub path: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    /// `b − a` when both exist.
    pub delta: Option<f64>,
}

/// Every numeric leaf of two metrics documents, by JSON pointer, sorted.
/// Arrays of objects with a `method` key (metrics.json rows) are keyed by
/// the method, so rows compare by method rather than by position.
pub fn compare_metrics(a: &serde_json::Value, b: &serde_json::Value) -> Vec<MetricDelta> {
    let (mut fa, mut fb) = (std::collections::BTreeMap::new(), std::collections::BTreeMap::new());
    flatten("", a, &mut fa);
    flatten("", b, &mut fb);
    let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    keys.into_iter()
        .map(|k| {
            let (x, y) = (fa.get(k).copied(), fb.get(k).copied());
            MetricDelta { path: k.clone(), a: x, b: y, delta: x.zip(y).map(|(x, y)| y - x) }
        })
        .collect()
}

fn flatten(prefix: &str, v: &serde_json::Value, out: &mut std::collections::BTreeMap<String, f64>) {
    use serde_json::Value as V;
    match v {
        V::Number(n) => {
            if let Some(x) = n.as_f64() {
                out.insert(prefix.to_owned(), x);
            }
        }
        V::Object(map) => {
            for (k, v) in map {
                flatten(&format!("{prefix}/{}", k.replace('~', "~0").replace('/', "~1")), v, out);
            }
        }
        V::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let key = v.get("method").and_then(V::as_str).map_or_else(|| i.to_string(), str::to_owned);
                flatten(&format!("{prefix}/{key}"), v, out);
            }
        }
        V::Null | V::Bool(_) | V::String(_) => {}
    }
}

fn merge(into: &mut serde_json::Value, from: &serde_json::Value) {
    match (into.as_object_mut(), from.as_object()) {
        (Some(a), Some(b)) => {
            for (k, v) in b {
                a.insert(k.clone(), v.clone());
            }
        }
        _ => *into = from.clone(),
    }
}

/// Everything a finished step records, written in one fenced transaction
/// by [`Store::complete_step`], so a step is recorded exactly once: a crash
/// before the commit leaves no trace of it (the retry runs it again), a
/// crash after leaves all of it and the checkpoint that skips it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepRecord {
    /// The job's new checkpoint.
    pub checkpoint: serde_json::Value,
    /// Merged into the run's outputs and metrics (top-level keys).
    pub outputs: serde_json::Value,
    pub metrics: serde_json::Value,
    pub series: Vec<SeriesPoint>,
    /// `(level, message)`.
    pub logs: Vec<(String, String)>,
    /// A sweep setting's result: `(idx, params, metrics)`.
    pub sweep_point: Option<(u32, serde_json::Value, serde_json::Value)>,
}

impl Store {
    /// A transaction that holds the job's lease (`LeaseLost` otherwise).
    async fn fenced(&self, job_id: &str, token: &str) -> Result<Transaction<'static, Sqlite>, StoreError> {
        let mut tx = self.pool().begin().await?;
        let done = sqlx::query("UPDATE jobs SET updated_at_ms = ? WHERE id = ? AND lease_token = ? AND state = 'running'")
            .bind(now_ms())
            .bind(job_id)
            .bind(token)
            .execute(&mut *tx)
            .await?;
        if done.rows_affected() != 1 {
            return Err(StoreError::LeaseLost(job_id.to_owned()));
        }
        Ok(tx)
    }

    /// Records a finished step (see [`StepRecord`]); `LeaseLost` when the
    /// lease is gone (nothing is written then).
    pub async fn complete_step(&self, job_id: &str, token: &str, record: &StepRecord) -> Result<(), StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        sqlx::query("UPDATE jobs SET checkpoint_json = ? WHERE id = ?")
            .bind(record.checkpoint.to_string())
            .bind(job_id)
            .execute(&mut *tx)
            .await?;
        merge_tx(&mut tx, job_id, &record.outputs, &record.metrics).await?;
        series_tx(&mut tx, job_id, &record.series).await?;
        logs_tx(&mut tx, job_id, &record.logs).await?;
        if let Some((idx, params, metrics)) = &record.sweep_point {
            sweep_tx(&mut tx, job_id, *idx, params, metrics).await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Creates the job's run (or updates its code version and inputs on a
    /// retry).
    pub async fn start_run(&self, job_id: &str, token: &str, code_version: &str, inputs: &serde_json::Value) -> Result<(), StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        sqlx::query(
            "INSERT INTO runs (job_id, code_version, inputs_json, updated_at_ms) VALUES (?, ?, ?, ?) \
             ON CONFLICT (job_id) DO UPDATE SET code_version = excluded.code_version, \
               inputs_json = excluded.inputs_json, updated_at_ms = excluded.updated_at_ms",
        )
        .bind(job_id)
        .bind(code_version)
        .bind(inputs.to_string())
        .bind(now_ms())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Merges `outputs` and `metrics` (top-level keys) into the run's.
    pub async fn merge_run(&self, job_id: &str, token: &str, outputs: &serde_json::Value, metrics: &serde_json::Value) -> Result<(), StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        merge_tx(&mut tx, job_id, outputs, metrics).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Stores series points (a point with the same series and step is replaced).
    pub async fn add_series(&self, job_id: &str, token: &str, points: &[SeriesPoint]) -> Result<(), StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        series_tx(&mut tx, job_id, points).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Appends log lines to the run.
    pub async fn append_logs(&self, job_id: &str, token: &str, lines: &[(String, String)]) -> Result<(), StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        logs_tx(&mut tx, job_id, lines).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Records a sweep setting's result; `false` when it was already
    /// recorded (the first record stands).
    pub async fn record_sweep_point(&self, job_id: &str, token: &str, idx: u32, params: &serde_json::Value, metrics: &serde_json::Value) -> Result<bool, StoreError> {
        let mut tx = self.fenced(job_id, token).await?;
        let new = sweep_tx(&mut tx, job_id, idx, params, metrics).await?;
        tx.commit().await?;
        Ok(new)
    }

    pub async fn get_run(&self, job_id: &str) -> Result<Option<RunRecord>, StoreError> {
        let row: Option<(String, String, String, String, i64)> = sqlx::query_as(
            "SELECT code_version, inputs_json, outputs_json, metrics_json, updated_at_ms FROM runs WHERE job_id = ?",
        )
        .bind(job_id)
        .fetch_optional(self.pool())
        .await?;
        row.map(|(code_version, i, o, m, updated_at_ms)| {
            Ok(RunRecord {
                job_id: job_id.to_owned(),
                code_version,
                inputs: parse_json("runs.inputs_json", job_id, &i)?,
                outputs: parse_json("runs.outputs_json", job_id, &o)?,
                metrics: parse_json("runs.metrics_json", job_id, &m)?,
                updated_at_ms,
            })
        })
        .transpose()
    }

    /// The runs of the jobs matching `filter` (newest first), each with its
    /// job; `None` for a job that has not started a run yet.
    pub async fn list_runs(&self, filter: &crate::JobFilter) -> Result<Vec<(crate::JobRecord, Option<RunRecord>)>, StoreError> {
        let jobs = self.list_jobs(filter).await?;
        let mut out = Vec::with_capacity(jobs.len());
        for job in jobs {
            let run = self.get_run(&job.id).await?;
            out.push((job, run));
        }
        Ok(out)
    }

    pub async fn run_series(&self, job_id: &str) -> Result<Vec<SeriesPoint>, StoreError> {
        let rows: Vec<(String, i64, f64)> =
            sqlx::query_as("SELECT series, step, value FROM run_series WHERE job_id = ? ORDER BY series, step")
                .bind(job_id)
                .fetch_all(self.pool())
                .await?;
        Ok(rows.into_iter().map(|(series, step, value)| SeriesPoint { series, step, value }).collect())
    }

    /// The last `limit` log lines of a run, oldest first.
    pub async fn run_logs(&self, job_id: &str, limit: u32) -> Result<Vec<RunLogLine>, StoreError> {
        let mut rows: Vec<(i64, i64, String, String)> = sqlx::query_as(
            "SELECT seq, at_ms, level, message FROM run_logs WHERE job_id = ? ORDER BY seq DESC LIMIT ?",
        )
        .bind(job_id)
        .bind(i64::from(limit.max(1)))
        .fetch_all(self.pool())
        .await?;
        rows.reverse();
        Ok(rows.into_iter().map(|(seq, at_ms, level, message)| RunLogLine { seq, at_ms, level, message }).collect())
    }

    pub async fn sweep_points(&self, job_id: &str) -> Result<Vec<SweepPoint>, StoreError> {
        let rows: Vec<(i64, String, String, i64)> = sqlx::query_as(
            "SELECT idx, params_json, metrics_json, created_at_ms FROM sweep_points WHERE job_id = ? ORDER BY idx",
        )
        .bind(job_id)
        .fetch_all(self.pool())
        .await?;
        rows.into_iter()
            .map(|(idx, p, m, created_at_ms)| {
                Ok(SweepPoint {
                    idx: u32::try_from(idx).unwrap_or(0),
                    params: parse_json("sweep_points.params_json", job_id, &p)?,
                    metrics: parse_json("sweep_points.metrics_json", job_id, &m)?,
                    created_at_ms,
                })
            })
            .collect()
    }

    /// Records (or replaces) a model's metrics on the evaluation logs `eval_key`.
    pub async fn record_model_evaluation(&self, version: &str, eval_key: &str, metrics: &serde_json::Value, job_id: Option<&str>) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO model_evaluations (version, eval_key, metrics_json, job_id, created_at_ms) VALUES (?, ?, ?, ?, ?) \
             ON CONFLICT (version, eval_key) DO UPDATE SET metrics_json = excluded.metrics_json, \
               job_id = excluded.job_id, created_at_ms = excluded.created_at_ms",
        )
        .bind(version)
        .bind(eval_key)
        .bind(metrics.to_string())
        .bind(job_id)
        .bind(now_ms())
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// A model's metrics on the evaluation logs `eval_key`, if evaluated there.
    pub async fn model_evaluation(&self, version: &str, eval_key: &str) -> Result<Option<serde_json::Value>, StoreError> {
        let row: Option<(String,)> =
            sqlx::query_as("SELECT metrics_json FROM model_evaluations WHERE version = ? AND eval_key = ?")
                .bind(version)
                .bind(eval_key)
                .fetch_optional(self.pool())
                .await?;
        row.map(|(m,)| parse_json("model_evaluations.metrics_json", version, &m)).transpose()
    }
}

type Tx = Transaction<'static, Sqlite>;

async fn merge_tx(tx: &mut Tx, job_id: &str, outputs: &serde_json::Value, metrics: &serde_json::Value) -> Result<(), StoreError> {
    let (o, m): (String, String) = sqlx::query_as("SELECT outputs_json, metrics_json FROM runs WHERE job_id = ?")
        .bind(job_id)
        .fetch_optional(&mut **tx)
        .await?
        .unwrap_or_else(|| ("{}".into(), "{}".into()));
    let (mut o, mut m) = (parse_json("runs.outputs_json", job_id, &o)?, parse_json("runs.metrics_json", job_id, &m)?);
    merge(&mut o, outputs);
    merge(&mut m, metrics);
    sqlx::query("UPDATE runs SET outputs_json = ?, metrics_json = ?, updated_at_ms = ? WHERE job_id = ?")
        .bind(o.to_string())
        .bind(m.to_string())
        .bind(now_ms())
        .bind(job_id)
        .execute(&mut **tx)
        .await?;
    Ok(())
}

async fn series_tx(tx: &mut Tx, job_id: &str, points: &[SeriesPoint]) -> Result<(), StoreError> {
    for p in points {
        sqlx::query(
            "INSERT INTO run_series (job_id, series, step, value) VALUES (?, ?, ?, ?) \
             ON CONFLICT (job_id, series, step) DO UPDATE SET value = excluded.value",
        )
        .bind(job_id)
        .bind(&p.series)
        .bind(p.step)
        .bind(p.value)
        .execute(&mut **tx)
        .await?;
    }
    Ok(())
}

async fn logs_tx(tx: &mut Tx, job_id: &str, lines: &[(String, String)]) -> Result<(), StoreError> {
    if lines.is_empty() {
        return Ok(());
    }
    let (mut seq,): (i64,) = sqlx::query_as("SELECT COALESCE(MAX(seq), 0) FROM run_logs WHERE job_id = ?")
        .bind(job_id)
        .fetch_one(&mut **tx)
        .await?;
    for (level, message) in lines {
        seq += 1;
        sqlx::query("INSERT INTO run_logs (job_id, seq, at_ms, level, message) VALUES (?, ?, ?, ?, ?)")
            .bind(job_id)
            .bind(seq)
            .bind(now_ms())
            .bind(level)
            .bind(message)
            .execute(&mut **tx)
            .await?;
    }
    Ok(())
}

async fn sweep_tx(tx: &mut Tx, job_id: &str, idx: u32, params: &serde_json::Value, metrics: &serde_json::Value) -> Result<bool, StoreError> {
    let done = sqlx::query(
        "INSERT INTO sweep_points (job_id, idx, params_json, metrics_json, created_at_ms) VALUES (?, ?, ?, ?, ?) \
         ON CONFLICT (job_id, idx) DO NOTHING",
    )
    .bind(job_id)
    .bind(i64::from(idx))
    .bind(params.to_string())
    .bind(metrics.to_string())
    .bind(now_ms())
    .execute(&mut **tx)
    .await?;
    Ok(done.rows_affected() == 1)
}
