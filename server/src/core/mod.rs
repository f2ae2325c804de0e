//! The service core, [`ForecastService`]: everything the service does, once,
//! as `do_*` methods both transports call (REST in `http`, gRPC in `grpc`
//! only convert requests and responses around them).
//!
//! * [`cameras`] — register (validated calibration), list, get, delete;
//! * [`streams`] — open streams, their estimator state, expiry, subscriptions;
//! * [`frames`] — one frame through admission, decoding and the estimator;
//! * [`decode`] — JPEG/PNG/raw pixels into a [`DecodedFrame`](crate::estimator::DecodedFrame);
//! * [`models`] — the served model (swapped atomically on promotion);
//! * [`types`] — the values returned to the transports;
//! * [`uploads`], [`jobs`], [`job_types`] — the job service: log uploads
//!   (streamed, hashed, validated), jobs, runs (issue 6).

pub mod cameras;
pub mod decode;
pub mod frames;
pub mod job_types;
pub mod jobs;
pub mod models;
pub mod streams;
pub mod types;
pub mod uploads;

use std::sync::Arc;

use tokio::sync::{Semaphore, watch};
use uavcast_store::{ApiKeyRecord, Role, Store};

use crate::config::ServerConfig;
use crate::error::ServiceError;
use crate::estimator::ModelLoader;
use models::ModelRegistry;
use streams::StreamRegistry;

/// The service core; cheap to clone (one shared state).
#[derive(Clone)]
pub struct ForecastService {
    inner: Arc<Inner>,
}

struct Inner {
    config: ServerConfig,
    store: Store,
    models: ModelRegistry,
    streams: StreamRegistry,
    /// Frames admitted at once (try-acquired: a full semaphore is a 429).
    admission: Arc<Semaphore>,
    /// Frames decoded/estimated in parallel (awaited).
    workers: Arc<Semaphore>,
    shutdown: watch::Sender<bool>,
}

/// What `/readyz` reports.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Readiness {
    /// True when a model is loaded and the database answers.
    pub ready: bool,
    /// Version of the served model, null when none is loaded.
    pub model_version: Option<String>,
    /// Why no model is loaded, when none is.
    pub model_error: Option<String>,
    pub database_ok: bool,
    /// Why the database check failed, when it did.
    pub database_error: Option<String>,
}

impl ForecastService {
    /// Builds the core over an opened store and loads the initial model: the
    /// promoted one, else `config.model_dir`. A model that does not load
    /// leaves the service running but not ready.
    pub async fn new(config: ServerConfig, store: Store, loader: Arc<dyn ModelLoader>) -> Result<Self, ServiceError> {
        let models = ModelRegistry::new(loader);
        models.load_initial(&store, &config.model_dir).await?;
        let streams = StreamRegistry::new(config.max_open_streams, config.subscriber_buffer);
        let (shutdown, _) = watch::channel(false);
        Ok(Self {
            inner: Arc::new(Inner {
                admission: Arc::new(Semaphore::new(config.max_inflight_frames.max(1))),
                workers: Arc::new(Semaphore::new(config.estimator_threads())),
                config,
                store,
                models,
                streams,
                shutdown,
            }),
        })
    }

    pub fn config(&self) -> &ServerConfig {
        &self.inner.config
    }

    pub fn store(&self) -> &Store {
        &self.inner.store
    }

    pub(crate) fn models(&self) -> &ModelRegistry {
        &self.inner.models
    }

    pub(crate) fn streams(&self) -> &StreamRegistry {
        &self.inner.streams
    }

    /// Checks an API key (as presented, without `Bearer `) against the role
    /// an operation needs.
    pub async fn do_authenticate(&self, key: Option<&str>, required: Role) -> Result<ApiKeyRecord, ServiceError> {
        let key = key.ok_or(ServiceError::Unauthenticated(
            "missing API key: send `Authorization: Bearer <key>` or `X-Api-Key: <key>`",
        ))?;
        let record = uavcast_store::authenticate(&self.inner.store, key)
            .await?
            .ok_or(ServiceError::Unauthenticated("invalid or revoked API key"))?;
        if !record.role.allows(required) {
            return Err(ServiceError::PermissionDenied { required, actual: record.role });
        }
        Ok(record)
    }

    /// Readiness: a model is loaded and the database answers.
    pub async fn do_readiness(&self) -> Readiness {
        let (model_version, model_error) = match self.inner.models.current() {
            Some(model) => (Some(model.version.clone()), None),
            None => (None, Some(self.inner.models.unavailable_reason())),
        };
        let (database_ok, database_error) = match self.inner.store.ping().await {
            Ok(()) => (true, None),
            Err(e) => (false, Some(e.to_string())),
        };
        Readiness { ready: model_version.is_some() && database_ok, model_version, model_error, database_ok, database_error }
    }

    /// Starts the graceful shutdown: no new frames are admitted, `Track`
    /// and `Subscribe` calls end after the frame in hand.
    pub fn begin_shutdown(&self) {
        self.inner.shutdown.send_replace(true);
    }

    /// Resolves once [`Self::begin_shutdown`] was called.
    pub fn shutdown_signal(&self) -> impl std::future::Future<Output = ()> + Send + 'static {
        let mut rx = self.inner.shutdown.subscribe();
        async move {
            let _ = rx.wait_for(|down| *down).await;
        }
    }

    pub fn is_shutting_down(&self) -> bool {
        *self.inner.shutdown.borrow()
    }

    /// Closes streams idle for longer than the configured timeout, every few
    /// seconds, until shutdown.
    pub fn spawn_maintenance(&self) -> tokio::task::JoinHandle<()> {
        let this = self.clone();
        let idle = self.inner.config.stream_idle_timeout();
        let period = (idle / 4).clamp(std::time::Duration::from_millis(100), std::time::Duration::from_secs(5));
        let sync_period = self.inner.config.model_sync_interval();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(period);
            // With the check off, the timer still exists but is never polled.
            let mut sync_tick = tokio::time::interval(sync_period.unwrap_or(std::time::Duration::from_secs(3600)));
            sync_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            let stop = this.shutdown_signal();
            tokio::pin!(stop);
            loop {
                tokio::select! {
                    _ = tick.tick() => {
                        let expired = this.inner.streams.expire_idle(idle);
                        if expired > 0 {
                            tracing::info!(expired, "closed idle streams");
                        }
                    }
                    _ = sync_tick.tick(), if sync_period.is_some() => {
                        if let Err(e) = this.models().sync_with_store(this.store()).await {
                            tracing::warn!(error = %e, "checking the database for a promoted model failed");
                        }
                    }
                    () = &mut stop => break,
                }
            }
        })
    }
}
