//! [`ServerConfig`]: every setting of `uavcast serve`, as one clap group.
//!
//! The CLI flattens it (`#[command(flatten)] server: ServerConfig`); each
//! field also reads an `UAVCAST_…` environment variable. The defaults need
//! nothing: loopback only, the database under `./data`, the shipped model
//! under `models/default`. [`Default`] gives the same values, so tests can
//! start a server with `ServerConfig { bind: "127.0.0.1:0".parse()?, .. }`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// Settings of the forecasting service.
#[derive(Clone, Debug, PartialEq, Eq, clap::Args)]
pub struct ServerConfig {
    /// Address to listen on; REST and gRPC share it (gRPC is routed by its
    /// `application/grpc` content type). Port 0 picks a free port.
    #[arg(long, env = "UAVCAST_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,

    /// Directory for the service's state (the SQLite database).
    #[arg(long, env = "UAVCAST_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,

    /// SQLite database file [default: <data-dir>/uavcast.sqlite3].
    #[arg(long, env = "UAVCAST_DATABASE")]
    pub database: Option<PathBuf>,

    /// Model directory loaded at start when no model has been promoted yet.
    #[arg(long, env = "UAVCAST_MODEL_DIR", default_value = "models/default")]
    pub model_dir: PathBuf,

    /// Most streams open at once; creating one more answers 429 too_many_streams.
    #[arg(long, env = "UAVCAST_MAX_OPEN_STREAMS", default_value_t = 64)]
    pub max_open_streams: usize,

    /// A stream with no frame for this many seconds is closed.
    #[arg(long, env = "UAVCAST_STREAM_IDLE_TIMEOUT_S", default_value_t = 120)]
    pub stream_idle_timeout_s: u64,

    /// Most frames admitted at once (decoding, queued or estimating); more
    /// answer 429 / RESOURCE_EXHAUSTED `overloaded` instead of queueing.
    #[arg(long, env = "UAVCAST_MAX_INFLIGHT_FRAMES", default_value_t = 32)]
    pub max_inflight_frames: usize,

    /// Frames decoded and estimated in parallel (blocking threads); 0 uses
    /// the number of CPUs.
    #[arg(long, env = "UAVCAST_ESTIMATOR_THREADS", default_value_t = 0)]
    pub estimator_threads: usize,

    /// Largest request body in bytes (an encoded or raw frame).
    #[arg(long, env = "UAVCAST_MAX_BODY_BYTES", default_value_t = 32 * 1024 * 1024)]
    pub max_body_bytes: usize,

    /// Largest log upload in bytes (`POST /v1/uploads`, gRPC `UploadLog`);
    /// uploads stream to disk, so this bounds disk, not memory.
    #[arg(long, env = "UAVCAST_MAX_UPLOAD_BYTES", default_value_t = 8 * 1024 * 1024 * 1024)]
    pub max_upload_bytes: u64,

    /// REST requests taking longer are answered 408.
    #[arg(long, env = "UAVCAST_REQUEST_TIMEOUT_S", default_value_t = 30)]
    pub request_timeout_s: u64,

    /// Most REST requests handled at once; more answer 429 `overloaded`.
    #[arg(long, env = "UAVCAST_MAX_CONCURRENT_REQUESTS", default_value_t = 512)]
    pub max_concurrent_requests: usize,

    /// Estimates buffered per subscriber; a slower subscriber skips ahead.
    #[arg(long, env = "UAVCAST_SUBSCRIBER_BUFFER", default_value_t = 64)]
    pub subscriber_buffer: usize,

    /// How often the database is checked for a model promoted by another
    /// process (the worker), milliseconds; 0 turns the check off.
    #[arg(long, env = "UAVCAST_MODEL_SYNC_INTERVAL_MS", default_value_t = 2000)]
    pub model_sync_interval_ms: u64,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data_dir: PathBuf::from("data"),
            database: None,
            model_dir: PathBuf::from("models/default"),
            max_open_streams: 64,
            stream_idle_timeout_s: 120,
            max_inflight_frames: 32,
            estimator_threads: 0,
            max_body_bytes: 32 * 1024 * 1024,
            max_upload_bytes: 8 * 1024 * 1024 * 1024,
            request_timeout_s: 30,
            max_concurrent_requests: 512,
            subscriber_buffer: 64,
            model_sync_interval_ms: 2000,
        }
    }
}

impl ServerConfig {
    /// The SQLite file: `--database`, else `<data-dir>/uavcast.sqlite3`.
    pub fn database_path(&self) -> PathBuf {
        self.database.clone().unwrap_or_else(|| self.data_dir.join("uavcast.sqlite3"))
    }

    /// Threads decoding and estimating frames.
    pub fn estimator_threads(&self) -> usize {
        if self.estimator_threads > 0 {
            self.estimator_threads
        } else {
            std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get)
        }
    }

    pub fn stream_idle_timeout(&self) -> Duration {
        Duration::from_secs(self.stream_idle_timeout_s.max(1))
    }

    /// Where artefacts (uploads, labels, models) live: `<data-dir>/artifacts`,
    /// as the worker has it.
    pub fn artifacts_dir(&self) -> PathBuf {
        self.data_dir.join("artifacts")
    }

    /// Period of the promoted-model check, `None` when turned off.
    pub fn model_sync_interval(&self) -> Option<Duration> {
        (self.model_sync_interval_ms > 0).then(|| Duration::from_millis(self.model_sync_interval_ms.max(50)))
    }

    pub fn request_timeout(&self) -> Duration {
        Duration::from_secs(self.request_timeout_s.max(1))
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        server: ServerConfig,
    }

    #[test]
    fn clap_defaults_equal_default() {
        let parsed = Cli::try_parse_from(["uavcast"]).unwrap().server;
        // Environment variables of the test runner could change the parse.
        if std::env::vars().all(|(k, _)| !k.starts_with("UAVCAST_")) {
            assert_eq!(parsed, ServerConfig::default());
        }
        assert_eq!(parsed.database_path(), parsed.data_dir.join("uavcast.sqlite3"));
        let custom = Cli::try_parse_from(["uavcast", "--bind", "0.0.0.0:9000", "--max-open-streams", "3"]).unwrap();
        assert_eq!(custom.server.bind.port(), 9000);
        assert_eq!(custom.server.max_open_streams, 3);
    }
}
