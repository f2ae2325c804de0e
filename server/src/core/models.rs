//! The served model: a lock-free swappable handle on the loaded
//! [`EstimatorFactory`], and the `do_*` operations on registered models.
//!
//! Promotion loads the new model first (off the runtime), then marks it
//! active in the database, then swaps the handle. A model promoted by
//! another process (the worker writes the database only) is picked up by
//! [`ModelRegistry::sync_with_store`], which the maintenance task calls
//! every `model_sync_interval_ms`. Frames in flight finish
//! with the model they started with; every later frame of every open stream
//! uses the new one. Promotions are serialised so two concurrent ones cannot
//! leave the database and the handle disagreeing.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use arc_swap::ArcSwapOption;
use uavcast_store::{ModelRecord, Store};

use super::ForecastService;
use super::types::ModelView;
use crate::error::ServiceError;
use crate::estimator::{EstimatorFactory, ModelLoadError, ModelLoader};
use crate::telemetry;

/// The model currently serving.
pub(crate) struct LoadedModel {
    pub version: String,
    pub factory: Arc<dyn EstimatorFactory>,
}

pub(crate) struct ModelRegistry {
    loader: Arc<dyn ModelLoader>,
    current: ArcSwapOption<LoadedModel>,
    /// Why nothing is loaded (shown by `/readyz` and `model_unavailable`).
    unavailable: Mutex<String>,
    promote_lock: tokio::sync::Mutex<()>,
    /// The promoted version whose directory last failed to load during a
    /// sync (not retried until the promotion changes).
    sync_failed: Mutex<Option<String>>,
}

impl ModelRegistry {
    pub fn new(loader: Arc<dyn ModelLoader>) -> Self {
        Self {
            loader,
            current: ArcSwapOption::empty(),
            unavailable: Mutex::new("no model loaded yet".to_owned()),
            promote_lock: tokio::sync::Mutex::new(()),
            sync_failed: Mutex::new(None),
        }
    }

    pub fn current(&self) -> Option<Arc<LoadedModel>> {
        self.current.load_full()
    }

    pub fn unavailable_reason(&self) -> String {
        self.unavailable.lock().map_or_else(|e| e.into_inner().clone(), |r| r.clone())
    }

    fn set_unavailable(&self, reason: String) {
        match self.unavailable.lock() {
            Ok(mut r) => *r = reason,
            Err(e) => *e.into_inner() = reason,
        }
    }

    /// Loads a model directory on a blocking thread.
    async fn load(&self, dir: PathBuf) -> Result<Arc<dyn EstimatorFactory>, ModelLoadError> {
        let loader = Arc::clone(&self.loader);
        let shown = dir.clone();
        tokio::task::spawn_blocking(move || loader.load(&dir)).await.unwrap_or_else(|join| {
            Err(ModelLoadError::Invalid { path: shown, problem: format!("the model loader panicked: {join}") })
        })
    }

    fn swap(&self, factory: Arc<dyn EstimatorFactory>) {
        let version = factory.model_version();
        let old = self.current.swap(Some(Arc::new(LoadedModel { version: version.clone(), factory })));
        telemetry::model_swapped(old.as_ref().map(|m| m.version.as_str()), &version);
        tracing::info!(model_version = %version, "serving model");
    }

    /// At start: the promoted model if there is one, else `default_dir`.
    /// A failure to load leaves the service unready (logged), not dead.
    pub async fn load_initial(&self, store: &Store, default_dir: &Path) -> Result<(), ServiceError> {
        let (dir, what) = match store.active_model().await? {
            Some(active) => (PathBuf::from(&active.model_dir), format!("promoted model `{}`", active.version)),
            None => (default_dir.to_path_buf(), "default model".to_owned()),
        };
        match self.load(dir.clone()).await {
            Ok(factory) => self.swap(factory),
            Err(e) => {
                tracing::warn!(model_dir = %dir.display(), error = %e, "{what} not loaded; the service is not ready");
                self.set_unavailable(format!("{what} did not load: {e}"));
            }
        }
        Ok(())
    }
}

impl ModelRegistry {
    /// Swaps to the database's active model when it is not the one serving
    /// (promoted by another process). Returns the version swapped to. A model
    /// that fails to load is logged once and the current one keeps serving.
    pub async fn sync_with_store(&self, store: &Store) -> Result<Option<String>, ServiceError> {
        let _one_at_a_time = self.promote_lock.lock().await;
        let Some(active) = store.active_model().await? else { return Ok(None) };
        let serving = self.current().map(|m| m.version.clone());
        if serving.as_deref() == Some(active.version.as_str()) {
            return Ok(None);
        }
        let already_failed = {
            let failed = self.sync_failed.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            failed.as_deref() == Some(active.version.as_str())
        };
        if already_failed {
            return Ok(None);
        }
        let dir = PathBuf::from(&active.model_dir);
        let outcome = match self.load(dir.clone()).await {
            Ok(factory) if factory.model_version() == active.version => Ok(factory),
            Ok(factory) => Err(format!(
                "the directory {} holds model version `{}`, registered as `{}`",
                dir.display(),
                factory.model_version(),
                active.version
            )),
            Err(e) => Err(e.to_string()),
        };
        match outcome {
            Ok(factory) => {
                self.swap(factory);
                Ok(Some(active.version))
            }
            Err(problem) => {
                tracing::warn!(model_version = %active.version, %problem, "promoted model not loaded; the current model keeps serving");
                *self.sync_failed.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(active.version);
                Ok(None)
            }
        }
    }
}

fn view(record: ModelRecord, serving: Option<&str>) -> ModelView {
    ModelView {
        serving: serving == Some(record.version.as_str()),
        version: record.version,
        model_dir: record.model_dir,
        metrics: record.metrics,
        created_at_ms: record.created_at_ms,
        promoted_at_ms: record.promoted_at_ms,
        active: record.is_active,
    }
}

fn check_version(version: &str) -> Result<(), ServiceError> {
    if version.is_empty() || version.len() > 128 {
        return Err(ServiceError::InvalidRequest(format!(
            "version: expected 1–128 characters, got {}",
            version.len()
        )));
    }
    Ok(())
}

impl ForecastService {
    /// Version of the model serving now, if any.
    pub fn current_model_version(&self) -> Option<String> {
        self.models().current().map(|m| m.version.clone())
    }

    pub async fn do_list_models(&self) -> Result<Vec<ModelView>, ServiceError> {
        let serving = self.current_model_version();
        Ok(self.store().list_models().await?.into_iter().map(|m| view(m, serving.as_deref())).collect())
    }

    pub async fn do_get_model(&self, version: &str) -> Result<ModelView, ServiceError> {
        check_version(version)?;
        let record = self.store().get_model(version).await?.ok_or_else(|| ServiceError::ModelNotFound(version.into()))?;
        Ok(view(record, self.current_model_version().as_deref()))
    }

    /// Loads `version`'s directory, marks it active and swaps it in.
    pub async fn do_promote_model(&self, version: &str) -> Result<ModelView, ServiceError> {
        check_version(version)?;
        let registry = self.models();
        let _one_at_a_time = registry.promote_lock.lock().await;
        let record = self.store().get_model(version).await?.ok_or_else(|| ServiceError::ModelNotFound(version.into()))?;
        let dir = PathBuf::from(&record.model_dir);
        let factory = registry
            .load(dir.clone())
            .await
            .map_err(|source| ServiceError::ModelLoadFailed { version: version.into(), source })?;
        let loaded = factory.model_version();
        if loaded != version {
            return Err(ServiceError::ModelLoadFailed {
                version: version.into(),
                source: ModelLoadError::Invalid {
                    path: dir,
                    problem: format!("the directory holds model version `{loaded}`, registered as `{version}`"),
                },
            });
        }
        let promoted =
            self.store().promote_model(version).await?.ok_or_else(|| ServiceError::ModelNotFound(version.into()))?;
        registry.swap(factory);
        Ok(view(promoted, Some(version)))
    }
}
