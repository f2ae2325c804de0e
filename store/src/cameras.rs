//! The `cameras` table: one row per registered camera.
//!
//! The store keeps what the server validated: a canonical Kalibr camchain
//! text and the 4×4 row-major `T_rig_sensor`; it does not interpret them.

use crate::{Store, StoreError, now_ms, random_hex};

/// A 4×4 row-major matrix, `p_rig = T_rig_sensor · p_sensor`.
pub type RowMajor4 = [[f64; 4]; 4];

/// A camera to register.
#[derive(Clone, Debug, PartialEq)]
pub struct NewCamera {
    pub name: String,
    /// One-camera Kalibr camchain YAML (already validated by the caller).
    pub camchain_yaml: String,
    pub t_rig_sensor: RowMajor4,
}

/// A registered camera.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredCamera {
    /// `cam_` + 16 hex digits, assigned on insertion.
    pub id: String,
    pub name: String,
    pub camchain_yaml: String,
    pub t_rig_sensor: RowMajor4,
    pub created_at_ms: i64,
}

#[derive(sqlx::FromRow)]
struct CameraRow {
    id: String,
    name: String,
    camchain_yaml: String,
    t_rig_sensor: String,
    created_at_ms: i64,
}

impl TryFrom<CameraRow> for StoredCamera {
    type Error = StoreError;
    fn try_from(row: CameraRow) -> Result<Self, StoreError> {
        let t_rig_sensor = serde_json::from_str(&row.t_rig_sensor).map_err(|e| StoreError::Corrupt {
            what: "cameras.t_rig_sensor",
            key: row.id.clone(),
            problem: e.to_string(),
        })?;
        Ok(Self {
            id: row.id,
            name: row.name,
            camchain_yaml: row.camchain_yaml,
            t_rig_sensor,
            created_at_ms: row.created_at_ms,
        })
    }
}


impl Store {
    /// Registers a camera; [`StoreError::Conflict`] when the name is taken.
    pub async fn insert_camera(&self, camera: &NewCamera) -> Result<StoredCamera, StoreError> {
        let record = StoredCamera {
            id: format!("cam_{}", random_hex(8)),
            name: camera.name.clone(),
            camchain_yaml: camera.camchain_yaml.clone(),
            t_rig_sensor: camera.t_rig_sensor,
            created_at_ms: now_ms(),
        };
        let matrix = serde_json::to_string(&record.t_rig_sensor).map_err(|e| StoreError::Corrupt {
            what: "cameras.t_rig_sensor",
            key: record.id.clone(),
            problem: e.to_string(),
        })?;
        sqlx::query(
            "INSERT INTO cameras (id, name, camchain_yaml, t_rig_sensor, created_at_ms) VALUES (?, ?, ?, ?, ?)",
        )
        .bind(&record.id)
        .bind(&record.name)
        .bind(&record.camchain_yaml)
        .bind(matrix)
        .bind(record.created_at_ms)
        .execute(self.pool())
        .await
        .map_err(|e| StoreError::conflict_or(e, "camera", &record.name))?;
        Ok(record)
    }

    /// Every camera, oldest first.
    pub async fn list_cameras(&self) -> Result<Vec<StoredCamera>, StoreError> {
        let rows: Vec<CameraRow> = sqlx::query_as(
            "SELECT id, name, camchain_yaml, t_rig_sensor, created_at_ms FROM cameras ORDER BY created_at_ms, id",
        )
        .fetch_all(self.pool())
        .await?;
        rows.into_iter().map(StoredCamera::try_from).collect()
    }

    /// One camera by id.
    pub async fn get_camera(&self, id: &str) -> Result<Option<StoredCamera>, StoreError> {
        let row: Option<CameraRow> = sqlx::query_as(
            "SELECT id, name, camchain_yaml, t_rig_sensor, created_at_ms FROM cameras WHERE id = ?",
        )
        .bind(id)
        .fetch_optional(self.pool())
        .await?;
        row.map(StoredCamera::try_from).transpose()
    }

    /// Deletes a camera; `false` when there was none with that id.
    pub async fn delete_camera(&self, id: &str) -> Result<bool, StoreError> {
        let done = sqlx::query("DELETE FROM cameras WHERE id = ?").bind(id).execute(self.pool()).await?;
        Ok(done.rows_affected() > 0)
    }
}
