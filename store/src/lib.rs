//! # uavcast-store
//!
//! The service's persistence over sqlx + SQLite: opening the database (WAL,
//! busy timeout, foreign keys), the migrations in the workspace's top-level
//! `migrations/` folder (embedded at compile time), and one repository module
//! per table:
//!
//! * [`cameras`] — registered cameras (Kalibr camchain + `T_rig_sensor`);
//! * [`models`] — registered model versions, their metrics, the active one;
//! * [`api_keys`] — hashed API keys with roles, [`create_api_key`] and
//!   [`authenticate`];
//! * [`uploads`] — validated log uploads and their digests;
//! * [`jobs`] — the job queue: atomic claims, fenced leases, heartbeats,
//!   progress, checkpoints, back-off, expiry;
//! * [`runs`] — each job's run: code version, inputs, outputs, metrics,
//!   series (loss curves), logs, sweep points; model evaluations;
//! * [`params`] — job parameters by kind, validated once for every caller;
//! * [`artifacts`] — the [`ArtifactStore`] interface and its local-disk
//!   implementation.
//!
//! All SQL lives here and uses runtime-checked `query`/`query_as` (no
//! `DATABASE_URL` or `.sqlx` data needed to build). It is written to stay
//! portable to PostgreSQL: no SQLite-only functions, integer millisecond
//! timestamps produced in Rust.

pub mod api_keys;
pub mod artifacts;
pub mod cameras;
mod db;
mod error;
pub mod jobs;
pub mod models;
pub mod params;
pub mod runs;
pub mod uploads;

pub use api_keys::{ApiKeyRecord, Role, authenticate, create_api_key};
pub use cameras::{NewCamera, StoredCamera};
pub use db::Store;
pub use error::StoreError;
pub use artifacts::{ArtifactStore, LocalArtifacts};
pub use jobs::{Claim, JobFilter, JobKind, JobProgress, JobRecord, JobState, NewJob, Outcome, Reaped};
pub use models::{ModelRecord, NewModel};
pub use params::{JobParams, LabelOverrides, SweepGrid, TrainingParams};
pub use runs::{MetricDelta, RunLogLine, RunRecord, SeriesPoint, StepRecord, SweepPoint, compare_metrics};
pub use uploads::{NewUpload, UploadRecord, new_upload_id};

/// Milliseconds since the Unix epoch, the timestamp unit of every table.
pub(crate) fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
}

/// `n` random bytes from the operating system, as lowercase hex.
pub(crate) fn random_hex(n: usize) -> String {
    use rand::RngCore;
    let mut bytes = vec![0u8; n];
    rand::rngs::OsRng.fill_bytes(&mut bytes);
    hex(&bytes)
}

/// Lowercase hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes.iter().fold(String::with_capacity(bytes.len() * 2), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}
