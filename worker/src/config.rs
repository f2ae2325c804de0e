//! [`WorkerConfig`]: every setting of `uavcast worker`, as one clap group
//! (each field also reads an `UAVCAST_…` environment variable). The data
//! directory is shared with the server: the database is
//! `<data-dir>/uavcast.sqlite3` and artefacts live under
//! `<data-dir>/artifacts`.

use std::path::PathBuf;
use std::time::Duration;

/// Settings of the job worker.
#[derive(Clone, Debug, PartialEq, Eq, clap::Args)]
pub struct WorkerConfig {
    /// Directory for the service's state (database and artefacts), shared with `uavcast serve`.
    #[arg(long, env = "UAVCAST_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,

    /// SQLite database file [default: <data-dir>/uavcast.sqlite3].
    #[arg(long, env = "UAVCAST_DATABASE")]
    pub database: Option<PathBuf>,

    /// This worker's name in leases [default: worker-<host>-<pid>].
    #[arg(long, env = "UAVCAST_WORKER_ID")]
    pub worker_id: Option<String>,

    /// Jobs run at once by this worker.
    #[arg(long, env = "UAVCAST_WORKER_CONCURRENCY", default_value_t = 1)]
    pub concurrency: usize,

    /// How often an idle worker looks for work, ms.
    #[arg(long, env = "UAVCAST_WORKER_POLL_MS", default_value_t = 500)]
    pub poll_ms: u64,

    /// Lease length, ms: a worker that stops heartbeating loses its job after this.
    #[arg(long, env = "UAVCAST_WORKER_LEASE_MS", default_value_t = 30_000)]
    pub lease_ms: u64,

    /// Heartbeat period, ms (well below the lease; it also delivers cancellations).
    #[arg(long, env = "UAVCAST_WORKER_HEARTBEAT_MS", default_value_t = 2_000)]
    pub heartbeat_ms: u64,

    /// Back-off after a failed attempt: base × 2^(attempt − 1), ms.
    #[arg(long, env = "UAVCAST_WORKER_BACKOFF_BASE_MS", default_value_t = 5_000)]
    pub backoff_base_ms: u64,

    /// Longest back-off, ms.
    #[arg(long, env = "UAVCAST_WORKER_BACKOFF_MAX_MS", default_value_t = 300_000)]
    pub backoff_max_ms: u64,

    /// Stop after this many jobs (0: run until shut down); for tests and batch use.
    #[arg(long, env = "UAVCAST_WORKER_MAX_JOBS", default_value_t = 0)]
    pub max_jobs: u64,

    /// The shipped default model: initial weights of training jobs that
    /// neither train from scratch nor find a promoted model's checkpoint.
    #[arg(long, env = "UAVCAST_MODEL_DIR", default_value = "models/default")]
    pub default_model_dir: PathBuf,

    /// ONNX Runtime library for evaluation [default: third_party/ort/libonnxruntime.so.1.31.1].
    #[arg(long, env = "ORT_DYLIB_PATH")]
    pub ort_library: Option<PathBuf>,

    /// Intra-op threads of the evaluation's ONNX Runtime session.
    #[arg(long, env = "UAVCAST_WORKER_EVAL_THREADS", default_value_t = 1)]
    pub eval_threads: usize,

    /// The most memory one training job's samples may take, MiB: beyond it
    /// the job's data set takes every k-th labelled frame (its manifest
    /// says so). Per job: lower it when running several at once.
    #[arg(long, env = "UAVCAST_WORKER_MAX_SAMPLE_MIB", default_value_t = 8192)]
    pub max_sample_mib: u64,
}

/// Where the set-up script puts ONNX Runtime.
pub const DEFAULT_ORT_LIBRARY: &str = "third_party/ort/libonnxruntime.so.1.31.1";

impl Default for WorkerConfig {
    fn default() -> Self {
        Self {
            data_dir: PathBuf::from("data"),
            database: None,
            worker_id: None,
            concurrency: 1,
            poll_ms: 500,
            lease_ms: 30_000,
            heartbeat_ms: 2_000,
            backoff_base_ms: 5_000,
            backoff_max_ms: 300_000,
            max_jobs: 0,
            default_model_dir: PathBuf::from("models/default"),
            ort_library: None,
            eval_threads: 1,
            max_sample_mib: 8192,
        }
    }
}

impl WorkerConfig {
    /// The SQLite file: `--database`, else `<data-dir>/uavcast.sqlite3`.
    pub fn database_path(&self) -> PathBuf {
        self.database.clone().unwrap_or_else(|| self.data_dir.join("uavcast.sqlite3"))
    }

    /// Where artefacts live: `<data-dir>/artifacts` (as the server has it).
    pub fn artifacts_dir(&self) -> PathBuf {
        self.data_dir.join("artifacts")
    }

    /// `--ort-library` (or `ORT_DYLIB_PATH` through clap), else
    /// `ORT_DYLIB_PATH` for a config built in code (e.g. [`Default`]), else
    /// [`DEFAULT_ORT_LIBRARY`] relative to the working directory.
    pub fn ort_library(&self) -> PathBuf {
        self.ort_library
            .clone()
            .or_else(|| std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from))
            .unwrap_or_else(|| PathBuf::from(DEFAULT_ORT_LIBRARY))
    }

    pub fn worker_id(&self) -> String {
        self.worker_id.clone().unwrap_or_else(|| {
            let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "local".into());
            format!("worker-{host}-{}", std::process::id())
        })
    }

    /// Back-off before attempt `attempts + 1`.
    pub fn backoff_ms(&self, attempts: u32) -> i64 {
        let exp = attempts.saturating_sub(1).min(20);
        let ms = self.backoff_base_ms.saturating_mul(1u64 << exp).min(self.backoff_max_ms);
        i64::try_from(ms).unwrap_or(i64::MAX)
    }

    pub fn poll(&self) -> Duration {
        Duration::from_millis(self.poll_ms.max(10))
    }

    pub fn heartbeat(&self) -> Duration {
        Duration::from_millis(self.heartbeat_ms.clamp(10, self.lease_ms.max(20) / 2))
    }
}

/// The code version recorded with every run: the crate version, plus the
/// git hash when `UAVCAST_GIT_HASH` was set at build time, else `+unknown`.
pub fn code_version() -> String {
    format!("{}+{}", env!("CARGO_PKG_VERSION"), option_env!("UAVCAST_GIT_HASH").unwrap_or("unknown"))
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        worker: WorkerConfig,
    }

    #[test]
    fn clap_defaults_equal_default_and_backoff_doubles() {
        if std::env::vars().all(|(k, _)| !k.starts_with("UAVCAST_") && k != "ORT_DYLIB_PATH") {
            assert_eq!(Cli::try_parse_from(["w"]).unwrap().worker, WorkerConfig::default());
        }
        let c = WorkerConfig { backoff_base_ms: 100, backoff_max_ms: 1000, ..WorkerConfig::default() };
        assert_eq!([1, 2, 3, 5, 40].map(|a| c.backoff_ms(a)), [100, 200, 400, 1000, 1000]);
        assert!(code_version().starts_with(env!("CARGO_PKG_VERSION")));
    }
}
