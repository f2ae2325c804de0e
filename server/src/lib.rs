//! # uavcast-server
//!
//! The forecasting service: REST (axum, OpenAPI 3.1 by utoipa) and gRPC
//! (tonic, package `uavcast.v1`) on one port, over one service core.
//!
//! * [`core::ForecastService`] — every operation once, as `do_*` methods;
//! * [`estimator`] — **the seam** to the estimator: [`FrameEstimator`],
//!   [`EstimatorFactory`], [`ModelLoader`] (the binary plugs the real one in);
//! * [`http`], [`grpc`] — thin transports converting to and from the core;
//! * [`config::ServerConfig`] — the clap settings of `uavcast serve`;
//! * [`error::ServiceError`] — one error enum, mapped to HTTP and gRPC;
//! * [`telemetry`] — Prometheus metrics;
//! * [`test_support`] — a clearly-labelled test double estimator.
//!
//! ```no_run
//! # async fn run() -> Result<(), uavcast_server::ServerError> {
//! use uavcast_server::{Server, ServerConfig};
//! let server = Server::new(ServerConfig::default()).bind().await?;
//! println!("listening on {}", server.local_addr());
//! server.run(uavcast_server::shutdown_signal()).await
//! # }
//! ```

pub mod config;
pub mod core;
pub mod error;
pub mod estimator;
pub mod grpc;
pub mod http;
pub mod telemetry;
pub mod test_support;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;

use tokio::net::TcpListener;
pub use uavcast_store::{Role, Store, StoreError, create_api_key};

pub use crate::config::ServerConfig;
pub use crate::core::ForecastService;
pub use crate::error::ServiceError;
pub use crate::estimator::{
    CameraRecord, DecodedFrame, EstimateOut, EstimatorError, EstimatorFactory, EventFrameInput, FrameEstimator,
    ModelLoadError, ModelLoader, NoModelLoader, PixelBox, PositionForecast,
};

/// Why the server could not start or stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("gRPC reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
}

/// A server being set up: configuration and model loader.
pub struct Server {
    config: ServerConfig,
    loader: Arc<dyn ModelLoader>,
}

impl Server {
    /// A server with the [`NoModelLoader`] (not ready until a real loader is given).
    pub fn new(config: ServerConfig) -> Self {
        Self { config, loader: Arc::new(NoModelLoader) }
    }

    /// Sets the loader that turns model directories into estimators.
    pub fn with_model_loader(mut self, loader: Arc<dyn ModelLoader>) -> Self {
        self.loader = loader;
        self
    }

    /// Opens the database (running migrations), loads the initial model and
    /// binds the listener.
    pub async fn bind(self) -> Result<BoundServer, ServerError> {
        telemetry::init();
        let db = self.config.database_path();
        if let Some(parent) = db.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|source| ServerError::Io { what: format!("creating {}", parent.display()), source })?;
        }
        let store = Store::open(&db).await?;
        let service = ForecastService::new(self.config.clone(), store, self.loader).await?;
        let app = http::router(service.clone())
            .merge(grpc::router(service.clone())?)
            .layer(tower_http::trace::TraceLayer::new_for_http());
        let listener = TcpListener::bind(self.config.bind)
            .await
            .map_err(|source| ServerError::Io { what: format!("binding {}", self.config.bind), source })?;
        Ok(BoundServer { listener, service, app })
    }
}

/// A server with its port bound, ready to [`run`](Self::run).
pub struct BoundServer {
    listener: TcpListener,
    service: ForecastService,
    app: axum::Router,
}

impl BoundServer {
    /// The bound address (the real port when configured with port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.listener.local_addr().unwrap_or_else(|_| SocketAddr::from(([127, 0, 0, 1], 0)))
    }

    pub fn service(&self) -> &ForecastService {
        &self.service
    }

    pub fn store(&self) -> &Store {
        self.service.store()
    }

    /// Serves until `shutdown` resolves, then shuts down gracefully: no new
    /// connections or frames; requests and frames in flight finish; `Track`
    /// and `Subscribe` calls end with the frame in hand.
    pub async fn run(self, shutdown: impl Future<Output = ()> + Send + 'static) -> Result<(), ServerError> {
        let Self { listener, service, app } = self;
        let maintenance = service.spawn_maintenance();
        let addr = listener.local_addr().ok();
        tracing::info!(?addr, "uavcast server listening (REST and gRPC)");
        let core = service.clone();
        // Small HTTP/2 frames (gRPC answers) must not wait for Nagle's algorithm.
        let listener = axum::serve::ListenerExt::tap_io(listener, |tcp| {
            if let Err(e) = tcp.set_nodelay(true) {
                tracing::debug!(error = %e, "TCP_NODELAY not set");
            }
        });
        let result = axum::serve(listener, app)
            .with_graceful_shutdown(async move {
                shutdown.await;
                tracing::info!("shutting down: finishing requests and frames in flight");
                core.begin_shutdown();
            })
            .await;
        service.begin_shutdown();
        let _ = maintenance.await;
        service.store().close().await;
        result.map_err(|source| ServerError::Io { what: "serving".into(), source })
    }
}

/// Runs the service with `config` until `shutdown` resolves (the
/// [`NoModelLoader`]: use [`Server::with_model_loader`] to serve a model).
pub async fn serve(config: ServerConfig, shutdown: impl Future<Output = ()> + Send + 'static) -> Result<(), ServerError> {
    Server::new(config).bind().await?.run(shutdown).await
}

/// Resolves on Ctrl-C (SIGINT) or, on Unix, SIGTERM (what `docker stop`
/// sends): the usual `shutdown` argument of [`serve`].
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::warn!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut term) => {
                term.recv().await;
            }
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {}
        () = term => {}
    }
}
