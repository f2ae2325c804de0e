//! Running one claimed job: resolve its inputs, run its plan of steps
//! (skipping steps its checkpoint says are done), heartbeat and store
//! progress meanwhile, and end the attempt.
//!
//! Plans: `label` = [label]; `train` = [label, train]; `evaluate` =
//! [evaluate]; `pipeline` = [label, train, evaluate, register]; `sweep` =
//! [label] once per grid setting (each setting is its own checkpoint: a
//! sweep point recorded with a unique (job, idx) key).
//!
//! Ending an attempt: success → `succeeded`; cancel → `cancelled`;
//! a permanent error (bad parameters, missing or invalid inputs) → `failed`
//! with the reason; any other error → back to the
//! queue after `backoff_ms(attempt)` while attempts remain, else `failed`;
//! lease lost → nothing (the job belongs to another worker now); worker
//! shutdown → back to the queue at once.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use uavcast_store::{
    ArtifactStore, Claim, JobKind, JobParams, JobProgress, JobRecord, LabelOverrides, Outcome, StepRecord, Store,
    StoreError,
};

use crate::config::{WorkerConfig, code_version};
use crate::promote;
use crate::steps::{CancelFlag, StepContext, StepError, StepInputs, StepOutput, StepRunner, Steps};

/// Why a running job stops early.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Stop {
    Cancel,
    LeaseLost,
    Shutdown,
}

/// How an attempt went wrong.
#[derive(Debug)]
pub(crate) enum JobError {
    Stopped,
    Permanent(String),
    Transient(String),
}

impl From<StoreError> for JobError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::LeaseLost(_) => Self::Stopped,
            other @ (StoreError::Open { .. }
            | StoreError::Migrate(_)
            | StoreError::Conflict { .. }
            | StoreError::Corrupt { .. }
            | StoreError::InvalidArtifactKey(_)
            | StoreError::ArtifactMissing(_)
            | StoreError::Artifact { .. }
            | StoreError::Database(_)) => Self::Transient(other.to_string()),
        }
    }
}

/// Shared by every job of a worker.
pub(crate) struct Shared {
    pub store: Store,
    pub artifacts: Arc<dyn ArtifactStore>,
    pub steps: Steps,
    pub config: WorkerConfig,
    pub shutdown: CancelFlag,
}

/// One attempt of one job.
pub(crate) struct Attempt {
    pub shared: Arc<Shared>,
    pub job: JobRecord,
    pub token: String,
    pub cancel: CancelFlag,
    pub stop: Arc<Mutex<Option<Stop>>>,
    pub progress: Arc<Mutex<(JobProgress, bool)>>,
}

impl Attempt {
    fn stop_with(&self, why: Stop) {
        let mut s = self.stop.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        s.get_or_insert(why);
        self.cancel.set();
    }

    fn stopped(&self) -> Option<Stop> {
        *self.stop.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn set_progress(&self, stage: &str, percent: f64, message: &str) {
        let mut p = self.progress.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        *p = (JobProgress { stage: stage.to_owned(), percent, message: message.to_owned() }, true);
    }

    /// Heartbeats and progress writes until `done` is set.
    async fn keep_alive(self: Arc<Self>, done: CancelFlag) {
        let cfg = &self.shared.config;
        let mut tick = tokio::time::interval(cfg.heartbeat().min(Duration::from_millis(250)));
        let mut last_beat = Instant::now();
        while !done.is_set() {
            tick.tick().await;
            if self.shared.shutdown.is_set() {
                self.stop_with(Stop::Shutdown);
            }
            let pending = {
                let mut p = self.progress.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                std::mem::take(&mut p.1).then(|| p.0.clone())
            };
            if let Some(p) = pending
                && let Err(e) = self.shared.store.set_progress(&self.job.id, &self.token, &p).await
            {
                tracing::warn!(job_id = %self.job.id, error = %e, "progress not stored");
            }
            if last_beat.elapsed() >= cfg.heartbeat() {
                last_beat = Instant::now();
                let lease_ms = i64::try_from(cfg.lease_ms).unwrap_or(i64::MAX);
                match self.shared.store.heartbeat(&self.job.id, &self.token, lease_ms).await {
                    Ok(None) => {
                        tracing::warn!(job_id = %self.job.id, "lease lost; stopping the job");
                        self.stop_with(Stop::LeaseLost);
                        break;
                    }
                    Ok(Some(true)) => self.stop_with(Stop::Cancel),
                    Ok(Some(false)) => {}
                    Err(e) => tracing::warn!(job_id = %self.job.id, error = %e, "heartbeat failed; retrying"),
                }
            }
        }
    }
}

/// Runs a claimed job to the end of this attempt.
pub(crate) async fn run_claim(shared: Arc<Shared>, claim: Claim) {
    let Claim { job, token } = claim;
    let id = job.id.clone();
    let attempt = Arc::new(Attempt {
        shared: Arc::clone(&shared),
        job,
        token,
        cancel: CancelFlag::new(),
        stop: Arc::default(),
        progress: Arc::default(),
    });
    let done = CancelFlag::new();
    let beat = tokio::spawn(Arc::clone(&attempt).keep_alive(done.clone()));
    tracing::info!(job_id = %id, kind = %attempt.job.kind, attempt = attempt.job.attempts, "job started");
    let result = execute(&attempt).await;
    done.set();
    let _ = beat.await;
    // Last progress write before the final state.
    let last = attempt.progress.lock().map(|p| p.0.clone()).unwrap_or_default();
    let _ = shared.store.set_progress(&id, &attempt.token, &last).await;
    let (store, token, job) = (&shared.store, &attempt.token, &attempt.job);
    let result = match (result, attempt.stopped()) {
        (_, Some(Stop::LeaseLost)) | (Err(JobError::Stopped), None) => {
            tracing::warn!(job_id = %id, "lease lost: another worker owns the job now");
            return;
        }
        (Ok(()), _) => store.finish_job(&id, token, &Outcome::Succeeded).await,
        (Err(_), Some(Stop::Cancel)) => store.finish_job(&id, token, &Outcome::Cancelled).await,
        (Err(_), Some(Stop::Shutdown)) => store.retry_later(&id, token, "the worker shut down; the job resumes from its last checkpoint", 0).await,
        (Err(JobError::Permanent(reason)), None) => store.finish_job(&id, token, &Outcome::Failed(reason)).await,
        (Err(JobError::Transient(reason)), None) if job.attempts < job.max_attempts => {
            let after = now_ms() + shared.config.backoff_ms(job.attempts);
            tracing::warn!(job_id = %id, error = %reason, "attempt failed; retrying later");
            store.retry_later(&id, token, &reason, after).await
        }
        (Err(JobError::Transient(reason)), None) => {
            let reason = format!("{reason} (after {} attempts)", job.attempts);
            store.finish_job(&id, token, &Outcome::Failed(reason)).await
        }
    };
    match result {
        Ok(true) => tracing::info!(job_id = %id, "job attempt ended"),
        Ok(false) => tracing::warn!(job_id = %id, "the job's lease was lost before its end was recorded"),
        Err(e) => tracing::error!(job_id = %id, error = %e, "the end of the job could not be recorded (its lease will expire and it will retry)"),
    }
}

fn now_ms() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}

async fn resolve_inputs(shared: &Shared, job: &JobRecord) -> Result<StepInputs, JobError> {
    let upload_id = job.upload_id.clone().ok_or_else(|| JobError::Permanent("the job names no upload".into()))?;
    let upload = shared
        .store
        .get_upload(&upload_id)
        .await?
        .ok_or_else(|| JobError::Permanent(format!("upload `{upload_id}` does not exist")))?;
    let artifacts = Arc::clone(&shared.artifacts);
    let up = upload.clone();
    let read = tokio::task::spawn_blocking(move || -> Result<_, StoreError> {
        let log_path = artifacts.local_path(&up.log_key)?;
        let rig = artifacts.get_bytes(&up.rig_key)?;
        let camchain = artifacts.get_bytes(&up.camchain_key)?;
        Ok((log_path, rig, camchain))
    })
    .await
    .map_err(|e| JobError::Transient(format!("reading inputs: {e}")))?;
    let (log_path, rig, camchain) = read.map_err(|e| match e {
        StoreError::ArtifactMissing(key) => JobError::Permanent(format!(
            "input artefact `{key}` of upload `{upload_id}` is missing (deleted from the data directory?)"
        )),
        other @ (StoreError::Open { .. }
        | StoreError::Migrate(_)
        | StoreError::Conflict { .. }
        | StoreError::Corrupt { .. }
        | StoreError::LeaseLost(_)
        | StoreError::InvalidArtifactKey(_)
        | StoreError::Artifact { .. }
        | StoreError::Database(_)) => JobError::Transient(other.to_string()),
    })?;
    let text = |b: Vec<u8>, what: &str| String::from_utf8(b).map_err(|_| JobError::Permanent(format!("{what} is not UTF-8")));
    Ok(StepInputs {
        upload_id,
        log_path,
        log_sha256: upload.log_sha256,
        rig_yaml: text(rig, "rig.yaml")?,
        camchain_yaml: text(camchain, "camchain.yaml")?,
        channels: upload.channels,
    })
}

/// The job's plan, after the inputs.
async fn execute(a: &Arc<Attempt>) -> Result<(), JobError> {
    let job = &a.job;
    let params = JobParams::parse(job.kind, &job.params).map_err(JobError::Permanent)?;
    a.set_progress("starting", 0.0, "resolving inputs");
    let inputs = Arc::new(resolve_inputs(&a.shared, job).await?);
    let run_inputs = json!({"upload_id": inputs.upload_id, "log_sha256": inputs.log_sha256,
        "rig_sha256": sha256_hex(inputs.rig_yaml.as_bytes()), "camchain_sha256": sha256_hex(inputs.camchain_yaml.as_bytes())});
    a.shared.store.start_run(&job.id, &a.token, &code_version(), &run_inputs).await?;
    let mut checkpoint = job.checkpoint.clone();
    if !checkpoint.is_object() {
        checkpoint = json!({});
    }
    if checkpoint.get("steps").is_some() {
        a.set_progress("resuming", job.progress.percent, "resuming from the last checkpoint");
    }
    let steps = a.shared.steps.clone();
    let store = &a.shared.store;
    // Training starts from the promoted model's weights unless from scratch.
    let init = match (job.kind, params.from_scratch) {
        (JobKind::Train | JobKind::Pipeline, false) => match store.active_model().await? {
            Some(m) => json!({"init_model_dir": m.model_dir}),
            None => json!({}),
        },
        _ => json!({}),
    };
    let none = json!({});
    match job.kind {
        JobKind::Label => run_step(a, &steps.label, "label", &params.label, &inputs, &mut checkpoint, &none, (0, 1)).await,
        JobKind::Train => {
            run_step(a, &steps.label, "label", &params.label, &inputs, &mut checkpoint, &none, (0, 2)).await?;
            run_step(a, &steps.train, "train", &params.label, &inputs, &mut checkpoint, &init, (1, 2)).await
        }
        JobKind::Evaluate => {
            let version = params.model_version.clone().unwrap_or_default();
            let model = store
                .get_model(&version)
                .await?
                .ok_or_else(|| JobError::Permanent(format!("model `{version}` is not registered")))?;
            let extra = json!({"model_dir": model.model_dir, "model_version": model.version});
            run_step(a, &steps.evaluate, "evaluate", &params.label, &inputs, &mut checkpoint, &extra, (0, 1)).await?;
            if let Some(metrics) = checkpoint.pointer("/steps/evaluate/metrics") {
                let key = promote::eval_key(&inputs.log_sha256, params.from_ns);
                store.record_model_evaluation(&model.version, &key, metrics, Some(&job.id)).await?;
            }
            Ok(())
        }
        JobKind::Pipeline => {
            run_step(a, &steps.label, "label", &params.label, &inputs, &mut checkpoint, &none, (0, 4)).await?;
            run_step(a, &steps.train, "train", &params.label, &inputs, &mut checkpoint, &init, (1, 4)).await?;
            run_step(a, &steps.evaluate, "evaluate", &params.label, &inputs, &mut checkpoint, &none, (2, 4)).await?;
            promote::register(a, &params, &inputs, &mut checkpoint).await
        }
        JobKind::Sweep => sweep(a, &params, &inputs, &mut checkpoint).await,
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    uavcast_store::hex(&sha2::Sha256::digest(bytes))
}

/// Runs one step on its own thread with progress mapped into `(index,
/// count)` of the job; returns `Stopped` as soon as the job must stop.
pub(crate) async fn call_step(
    a: &Arc<Attempt>,
    runner: &Arc<dyn StepRunner>,
    key: &str,
    label: &LabelOverrides,
    inputs: &Arc<StepInputs>,
    state: Value,
    (index, count): (usize, usize),
) -> Result<StepOutput, JobError> {
    if a.cancel.is_set() {
        return Err(JobError::Stopped);
    }
    let name = runner.name();
    let progress_owner = Arc::clone(a);
    let stage = key.to_owned();
    let ctx = StepContext {
        job_id: a.job.id.clone(),
        // Per attempt: an abandoned attempt's thread cannot overwrite a later attempt's files.
        output_prefix: format!("jobs/{}/{key}/attempt-{}", a.job.id, a.job.attempts),
        inputs: Arc::clone(inputs),
        label: label.clone(),
        state,
        artifacts: Arc::clone(&a.shared.artifacts),
        cancel: a.cancel.clone(),
        progress: Arc::new(move |frac: f64, msg: &str| {
            let pct = 100.0 * (index as f64 + frac.clamp(0.0, 1.0)) / count.max(1) as f64;
            progress_owner.set_progress(&stage, pct, msg);
        }),
    };
    a.set_progress(key, 100.0 * index as f64 / count.max(1) as f64, &format!("{name} started"));
    let runner = Arc::clone(runner);
    let (tx, mut rx) = tokio::sync::oneshot::channel();
    // A plain thread, not the blocking pool: a step abandoned on cancel must
    // not hold up the runtime's (and so the process's) shutdown.
    std::thread::Builder::new()
        .name(format!("step-{name}"))
        .spawn(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| runner.run(&ctx)));
            let _ = tx.send(out);
        })
        .map_err(|e| JobError::Transient(format!("starting step `{name}`: {e}")))?;
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let out = loop {
        tokio::select! {
            out = &mut rx => break out.map_err(|_| JobError::Transient(format!("step `{name}` ended without a result")))?,
            _ = tick.tick() => {
                if a.cancel.is_set() {
                    tracing::info!(job_id = %a.job.id, step = key, "job stopping; the step's thread is abandoned (its result will be discarded)");
                    return Err(JobError::Stopped);
                }
            }
        }
    };
    let out = out.map_err(|panic| {
        let what = panic.downcast_ref::<String>().cloned().or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()));
        JobError::Transient(format!("step `{name}` panicked: {}", what.unwrap_or_default()))
    })?;
    match out {
        Ok(out) => Ok(out),
        Err(StepError::Cancelled) => Err(JobError::Stopped),
        Err(e @ StepError::InvalidInput(_)) => Err(JobError::Permanent(format!("step `{key}`: {e}"))),
        Err(e @ StepError::Failed(_)) => Err(JobError::Transient(format!("step `{key}`: {e}"))),
    }
}

/// Runs a step unless the checkpoint has it, then records it with its
/// checkpoint; `extra` adds keys to the step's state (model directories).
#[allow(clippy::too_many_arguments)]
async fn run_step(
    a: &Arc<Attempt>,
    runner: &Arc<dyn StepRunner>,
    key: &str,
    label: &LabelOverrides,
    inputs: &Arc<StepInputs>,
    checkpoint: &mut Value,
    extra: &Value,
    at: (usize, usize),
) -> Result<(), JobError> {
    if checkpoint.pointer(&format!("/steps/{key}")).is_some() {
        tracing::info!(job_id = %a.job.id, step = key, "step done in an earlier attempt; skipped");
        return Ok(());
    }
    let mut state = json!({"params": a.job.params, "steps": checkpoint.get("steps").cloned().unwrap_or(json!({}))});
    if let (Some(into), Some(from)) = (state.as_object_mut(), extra.as_object()) {
        into.extend(from.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    let out = call_step(a, runner, key, label, inputs, state, at).await?;
    checkpoint["steps"][key] = out.outputs.clone();
    let record = StepRecord {
        checkpoint: checkpoint.clone(),
        outputs: json!({ key: out.outputs }),
        metrics: json!({ key: out.metrics }),
        series: out.series,
        logs: out.logs,
        sweep_point: None,
    };
    a.shared.store.complete_step(&a.job.id, &a.token, &record).await?;
    Ok(())
}

/// A sweep: the label step once per setting; each recorded once.
async fn sweep(a: &Arc<Attempt>, params: &JobParams, inputs: &Arc<StepInputs>, checkpoint: &mut Value) -> Result<(), JobError> {
    let settings = params.sweep.clone().unwrap_or_default().settings();
    let done: std::collections::BTreeSet<u32> =
        a.shared.store.sweep_points(&a.job.id).await?.into_iter().map(|p| p.idx).collect();
    let n = settings.len();
    for (i, setting) in settings.iter().enumerate() {
        let idx = u32::try_from(i).unwrap_or(u32::MAX);
        if done.contains(&idx) {
            continue;
        }
        let label = params.label.with(setting);
        let state = json!({"params": a.job.params, "setting": setting});
        let out = call_step(a, &a.shared.steps.label, &format!("sweep-{i}"), &label, inputs, state, (i, n)).await?;
        let setting_json = serde_json::to_value(&label).unwrap_or_default();
        let mut series = Vec::new();
        for name in ["labelled", "labelled_fraction", "mean_score", "align_loss_final"] {
            if let Some(v) = out.metrics.get(name).and_then(Value::as_f64) {
                series.push(uavcast_store::SeriesPoint { series: format!("sweep.{name}"), step: i as i64, value: v });
            }
        }
        checkpoint["sweep_done"] = json!(done.len() + i + 1);
        let record = StepRecord {
            checkpoint: checkpoint.clone(),
            outputs: json!({ format!("sweep-{i}"): out.outputs }),
            metrics: json!({}),
            series,
            logs: vec![("info".into(), format!("sweep setting {i} ({setting_json}): {}", out.metrics))],
            sweep_point: Some((idx, setting_json, out.metrics)),
        };
        a.shared.store.complete_step(&a.job.id, &a.token, &record).await?;
    }
    let points = a.shared.store.sweep_points(&a.job.id).await?;
    let best = points.iter().max_by(|x, y| {
        let f = |p: &uavcast_store::SweepPoint| p.metrics.get("labelled_fraction").and_then(Value::as_f64).unwrap_or(-1.0);
        f(x).total_cmp(&f(y))
    });
    let summary = json!({"sweep": {"settings": points.len(), "best_idx": best.map(|p| p.idx), "best_params": best.map(|p| p.params.clone()),
        "rule": "best = highest labelled_fraction"}});
    a.shared.store.merge_run(&a.job.id, &a.token, &json!({}), &summary).await?;
    Ok(())
}
