//! # uavcast-worker
//!
//! The background job worker of uavcast (`uavcast worker`): it claims jobs
//! from the queue in the shared database and runs them with the pipeline
//! crates — `label` (uavcast-label), `train` and `evaluate`
//! (uavcast-estimator, see [`steps`]), `pipeline` (label → train → evaluate
//! → register) and `sweep` (labelling over a τ/λ/K grid).
//!
//! * [`config::WorkerConfig`] — the clap settings (`UAVCAST_*`), with `Default`;
//! * [`run_worker`] — the loop, until `shutdown` resolves; [`Worker`] to plug
//!   other [`steps::StepRunner`]s in;
//! * [`steps`] — the step seam and the label, train and evaluate steps;
//! * `executor` — one attempt of one job: inputs, plan, checkpoints, end;
//! * [`promote`] — the `register` step and the promotion rule;
//! * [`ops`] — `pub async fn` helpers for the `uavcast jobs …` commands.
//!
//! **Leases.** A claim takes a lease of `lease_ms` with a fresh token
//! (`uavcast_store::jobs`); the worker heartbeats every `heartbeat_ms`. A
//! worker killed with -9 stops heartbeating; after the lease expires any
//! worker's reaper puts the job back in the queue and a worker resumes it
//! from its checkpoint (steps and sweep settings already recorded are
//! skipped). A stale worker is fenced: its writes name the old token and
//! change nothing. **Cancellation** is delivered by the heartbeat and
//! checked between steps and inside steps (the label step's log reader
//! fails once cancelled).

pub mod config;
mod executor;
pub mod ops;
pub mod promote;
pub mod steps;

use std::future::Future;
use std::sync::Arc;

pub use config::{WorkerConfig, code_version};
/// The store crate, for callers of [`ops`] (the CLI).
pub use uavcast_store as store;
pub use steps::{CancelFlag, StepContext, StepError, StepInputs, StepOutput, StepRunner, Steps};
use tokio::sync::Semaphore;
use uavcast_store::{ArtifactStore, LocalArtifacts, Store, StoreError};

use crate::executor::Shared;

/// Why the worker could not start or stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A job, upload or run that does not exist.
    #[error("no such {0}")]
    NotFound(String),
    /// A request the helpers refuse (the message names the field).
    #[error("{0}")]
    Invalid(String),
}

/// Opens (and migrates) the database the configuration names.
pub async fn open_store(config: &WorkerConfig) -> Result<Store, WorkerError> {
    let db = config.database_path();
    if let Some(parent) = db.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|source| WorkerError::Io { what: format!("creating {}", parent.display()), source })?;
    }
    Ok(Store::open(&db).await?)
}

/// A worker: configuration, database, artefacts and steps.
pub struct Worker {
    config: WorkerConfig,
    store: Store,
    artifacts: Arc<dyn ArtifactStore>,
    steps: Steps,
}

impl Worker {
    /// A worker over `store` with local artefacts under `<data-dir>/artifacts`
    /// and the default [`Steps`].
    pub fn new(config: WorkerConfig, store: Store) -> Self {
        let artifacts = Arc::new(LocalArtifacts::new(config.artifacts_dir()));
        let steps = Steps::from_config(&config);
        Self { config, store, artifacts, steps }
    }

    pub fn with_steps(mut self, steps: Steps) -> Self {
        self.steps = steps;
        self
    }

    pub fn with_artifacts(mut self, artifacts: Arc<dyn ArtifactStore>) -> Self {
        self.artifacts = artifacts;
        self
    }

    /// Claims and runs jobs until `shutdown` resolves (or `max_jobs` ran).
    /// On shutdown, running jobs stop at their next check and go back to the
    /// queue, resuming from their checkpoint.
    pub async fn run(self, shutdown: impl Future<Output = ()> + Send) -> Result<(), WorkerError> {
        let worker_id = self.config.worker_id();
        let shared = Arc::new(Shared {
            store: self.store,
            artifacts: self.artifacts,
            steps: self.steps,
            config: self.config,
            shutdown: CancelFlag::new(),
        });
        let cfg = &shared.config;
        let slots = Arc::new(Semaphore::new(cfg.concurrency.max(1)));
        let lease_ms = i64::try_from(cfg.lease_ms).unwrap_or(i64::MAX);
        let mut tasks = tokio::task::JoinSet::new();
        let mut started = 0u64;
        tracing::info!(%worker_id, "worker started");
        tokio::pin!(shutdown);
        loop {
            while tasks.try_join_next().is_some() {}
            if cfg.max_jobs > 0 && started >= cfg.max_jobs {
                break;
            }
            match shared.store.reap_expired(|attempts| cfg.backoff_ms(attempts)).await {
                Ok(r) if r != uavcast_store::Reaped::default() => tracing::info!(?r, "expired leases handled"),
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "reaping expired leases failed"),
            }
            let mut claimed = false;
            if let Ok(permit) = Arc::clone(&slots).try_acquire_owned() {
                match shared.store.claim_job(&worker_id, lease_ms).await {
                    Ok(Some(claim)) => {
                        claimed = true;
                        started += 1;
                        let shared = Arc::clone(&shared);
                        tasks.spawn(async move {
                            executor::run_claim(shared, claim).await;
                            drop(permit);
                        });
                    }
                    Ok(None) => {}
                    Err(e) => tracing::warn!(error = %e, "claiming a job failed"),
                }
            }
            if claimed {
                continue;
            }
            tokio::select! {
                () = &mut shutdown => break,
                () = tokio::time::sleep(cfg.poll()) => {}
            }
        }
        if cfg.max_jobs == 0 || started < cfg.max_jobs {
            shared.shutdown.set();
        }
        while tasks.join_next().await.is_some() {}
        tracing::info!(%worker_id, "worker stopped");
        Ok(())
    }
}

/// Opens the database of `config` and runs a worker with the default steps
/// until `shutdown` resolves.
pub async fn run_worker(config: WorkerConfig, shutdown: impl Future<Output = ()> + Send) -> Result<(), WorkerError> {
    let store = open_store(&config).await?;
    Worker::new(config, store).run(shutdown).await
}
