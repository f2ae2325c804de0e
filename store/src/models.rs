//! The `models` table: registered model versions and the single active one.
//!
//! The worker registers a model after training and evaluation; the server
//! promotes one, which the estimator then serves. Promotion is one
//! transaction, and a partial unique index keeps at most one row active.

use crate::{Store, StoreError, now_ms};

/// A model to register.
#[derive(Clone, Debug, PartialEq)]
pub struct NewModel {
    /// The model version (as its `manifest.json` states it).
    pub version: String,
    /// Directory holding `model.onnx` and `manifest.json`.
    pub model_dir: String,
    /// Its evaluation metrics (`metrics.json`), `{}` when not evaluated.
    pub metrics: serde_json::Value,
}

/// A registered model.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelRecord {
    pub version: String,
    pub model_dir: String,
    pub metrics: serde_json::Value,
    pub created_at_ms: i64,
    pub promoted_at_ms: Option<i64>,
    pub is_active: bool,
}

#[derive(sqlx::FromRow)]
struct ModelRow {
    version: String,
    model_dir: String,
    metrics_json: String,
    created_at_ms: i64,
    promoted_at_ms: Option<i64>,
    is_active: bool,
}

impl TryFrom<ModelRow> for ModelRecord {
    type Error = StoreError;
    fn try_from(row: ModelRow) -> Result<Self, StoreError> {
        let metrics = serde_json::from_str(&row.metrics_json).map_err(|e| StoreError::Corrupt {
            what: "models.metrics_json",
            key: row.version.clone(),
            problem: e.to_string(),
        })?;
        Ok(Self {
            version: row.version,
            model_dir: row.model_dir,
            metrics,
            created_at_ms: row.created_at_ms,
            promoted_at_ms: row.promoted_at_ms,
            is_active: row.is_active,
        })
    }
}

impl Store {
    /// Registers a model; [`StoreError::Conflict`] when the version exists.
    pub async fn register_model(&self, model: &NewModel) -> Result<ModelRecord, StoreError> {
        let created_at_ms = now_ms();
        sqlx::query("INSERT INTO models (version, model_dir, metrics_json, created_at_ms) VALUES (?, ?, ?, ?)")
            .bind(&model.version)
            .bind(&model.model_dir)
            .bind(model.metrics.to_string())
            .bind(created_at_ms)
            .execute(self.pool())
            .await
            .map_err(|e| StoreError::conflict_or(e, "model", &model.version))?;
        Ok(ModelRecord {
            version: model.version.clone(),
            model_dir: model.model_dir.clone(),
            metrics: model.metrics.clone(),
            created_at_ms,
            promoted_at_ms: None,
            is_active: false,
        })
    }

    /// Every model, newest first.
    pub async fn list_models(&self) -> Result<Vec<ModelRecord>, StoreError> {
        let rows: Vec<ModelRow> = sqlx::query_as(
            "SELECT version, model_dir, metrics_json, created_at_ms, promoted_at_ms, is_active \
             FROM models ORDER BY created_at_ms DESC, version DESC",
        )
        .fetch_all(self.pool())
        .await?;
        rows.into_iter().map(ModelRecord::try_from).collect()
    }

    /// One model by version.
    pub async fn get_model(&self, version: &str) -> Result<Option<ModelRecord>, StoreError> {
        let row: Option<ModelRow> = sqlx::query_as(
            "SELECT version, model_dir, metrics_json, created_at_ms, promoted_at_ms, is_active \
             FROM models WHERE version = ?",
        )
        .bind(version)
        .fetch_optional(self.pool())
        .await?;
        row.map(ModelRecord::try_from).transpose()
    }

    /// The active model, if one was promoted.
    pub async fn active_model(&self) -> Result<Option<ModelRecord>, StoreError> {
        let row: Option<ModelRow> = sqlx::query_as(
            "SELECT version, model_dir, metrics_json, created_at_ms, promoted_at_ms, is_active \
             FROM models WHERE is_active = 1",
        )
        .fetch_optional(self.pool())
        .await?;
        row.map(ModelRecord::try_from).transpose()
    }

    /// Makes `version` the single active model, in one transaction; `None`
    /// when no such model is registered (nothing changes then).
    pub async fn promote_model(&self, version: &str) -> Result<Option<ModelRecord>, StoreError> {
        let mut tx = self.pool().begin().await?;
        let exists: Option<(String,)> =
            sqlx::query_as("SELECT version FROM models WHERE version = ?").bind(version).fetch_optional(&mut *tx).await?;
        if exists.is_none() {
            return Ok(None);
        }
        sqlx::query("UPDATE models SET is_active = 0 WHERE is_active = 1").execute(&mut *tx).await?;
        sqlx::query("UPDATE models SET is_active = 1, promoted_at_ms = ? WHERE version = ?")
            .bind(now_ms())
            .bind(version)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        self.get_model(version).await
    }
}
