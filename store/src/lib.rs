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
//!   [`authenticate`].
//!
//! All SQL lives here and uses runtime-checked `query`/`query_as` (no
//! `DATABASE_URL` or `.sqlx` data needed to build). It is written to stay
//! portable to PostgreSQL: no SQLite-only functions, integer millisecond
//! timestamps produced in Rust.

pub mod api_keys;
pub mod cameras;
mod db;
mod error;
pub mod models;

pub use api_keys::{ApiKeyRecord, Role, authenticate, create_api_key};
pub use cameras::{NewCamera, StoredCamera};
pub use db::Store;
pub use error::StoreError;
pub use models::{ModelRecord, NewModel};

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

pub(crate) fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes.iter().fold(String::with_capacity(bytes.len() * 2), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}
