//! The `uploads` table: validated log uploads (the MCAP log, rig.yaml and
//! camchain.yaml as artefact keys, with their SHA-256 digests and the
//! log's channels).

use crate::jobs::parse_json;
use crate::{Store, StoreError, now_ms};

/// An upload to record (its artefacts are already stored).
#[derive(Clone, Debug, PartialEq)]
pub struct NewUpload {
    /// `upl_` + 16 hex digits, chosen by the caller before storing the artefacts.
    pub id: String,
    pub name: String,
    pub log_key: String,
    pub log_sha256: String,
    pub log_bytes: u64,
    pub rig_key: String,
    pub rig_sha256: String,
    pub camchain_key: String,
    pub camchain_sha256: String,
    /// `[{topic, schema_name, message_count}]`.
    pub channels: serde_json::Value,
}

/// A recorded upload.
#[derive(Clone, Debug, PartialEq)]
pub struct UploadRecord {
    pub id: String,
    pub name: String,
    pub log_key: String,
    pub log_sha256: String,
    pub log_bytes: u64,
    pub rig_key: String,
    pub rig_sha256: String,
    pub camchain_key: String,
    pub camchain_sha256: String,
    pub channels: serde_json::Value,
    pub created_at_ms: i64,
}

#[derive(sqlx::FromRow)]
struct UploadRow {
    id: String,
    name: String,
    log_key: String,
    log_sha256: String,
    log_bytes: i64,
    rig_key: String,
    rig_sha256: String,
    camchain_key: String,
    camchain_sha256: String,
    channels_json: String,
    created_at_ms: i64,
}

impl TryFrom<UploadRow> for UploadRecord {
    type Error = StoreError;
    fn try_from(r: UploadRow) -> Result<Self, StoreError> {
        Ok(Self {
            channels: parse_json("uploads.channels_json", &r.id, &r.channels_json)?,
            log_bytes: u64::try_from(r.log_bytes).unwrap_or(0),
            id: r.id,
            name: r.name,
            log_key: r.log_key,
            log_sha256: r.log_sha256,
            rig_key: r.rig_key,
            rig_sha256: r.rig_sha256,
            camchain_key: r.camchain_key,
            camchain_sha256: r.camchain_sha256,
            created_at_ms: r.created_at_ms,
        })
    }
}

const COLUMNS: &str = "id, name, log_key, log_sha256, log_bytes, rig_key, rig_sha256, camchain_key, camchain_sha256, \
     channels_json, created_at_ms";

/// A new upload id, `upl_` + 16 hex digits.
pub fn new_upload_id() -> String {
    format!("upl_{}", crate::random_hex(8))
}

impl Store {
    pub async fn insert_upload(&self, upload: &NewUpload) -> Result<UploadRecord, StoreError> {
        let created_at_ms = now_ms();
        sqlx::query(sqlx::AssertSqlSafe(format!("INSERT INTO uploads ({COLUMNS}) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)")))
            .bind(&upload.id)
            .bind(&upload.name)
            .bind(&upload.log_key)
            .bind(&upload.log_sha256)
            .bind(i64::try_from(upload.log_bytes).unwrap_or(i64::MAX))
            .bind(&upload.rig_key)
            .bind(&upload.rig_sha256)
            .bind(&upload.camchain_key)
            .bind(&upload.camchain_sha256)
            .bind(upload.channels.to_string())
            .bind(created_at_ms)
            .execute(self.pool())
            .await
            .map_err(|e| StoreError::conflict_or(e, "upload", &upload.id))?;
        Ok(UploadRecord {
            id: upload.id.clone(),
            name: upload.name.clone(),
            log_key: upload.log_key.clone(),
            log_sha256: upload.log_sha256.clone(),
            log_bytes: upload.log_bytes,
            rig_key: upload.rig_key.clone(),
            rig_sha256: upload.rig_sha256.clone(),
            camchain_key: upload.camchain_key.clone(),
            camchain_sha256: upload.camchain_sha256.clone(),
            channels: upload.channels.clone(),
            created_at_ms,
        })
    }

    pub async fn get_upload(&self, id: &str) -> Result<Option<UploadRecord>, StoreError> {
        let row: Option<UploadRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!("SELECT {COLUMNS} FROM uploads WHERE id = ?")))
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        row.map(UploadRecord::try_from).transpose()
    }

    /// Every upload, newest first.
    pub async fn list_uploads(&self) -> Result<Vec<UploadRecord>, StoreError> {
        let rows: Vec<UploadRow> =
            sqlx::query_as(sqlx::AssertSqlSafe(format!("SELECT {COLUMNS} FROM uploads ORDER BY created_at_ms DESC, id DESC LIMIT 1000")))
                .fetch_all(self.pool())
                .await?;
        rows.into_iter().map(UploadRecord::try_from).collect()
    }
}
