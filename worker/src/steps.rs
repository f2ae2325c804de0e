//! The [`StepRunner`] seam: one pipeline step (label, train, evaluate) as a
//! blocking function of a [`StepContext`]. The executor owns everything
//! around it — leases, retries, checkpoints, cancellation, progress
//! storage — so a step only reads its inputs, reports progress, checks
//! [`CancelFlag`] and returns a [`StepOutput`].
//!
//! * [`label::LabelStep`] — the labeller (`uavcast_label::label_log`);
//! * [`train::TrainStep`] — `uavcast_estimator::train` (as `uavcast train`);
//! * [`evaluate::EvaluateStep`] — `uavcast_estimator::evaluate` with the
//!   model in ONNX Runtime (as `uavcast eval`).
//!
//! Steps run on their own thread; when the job must stop (cancel, lost
//! lease, shutdown) the executor stops waiting at once. The label, train
//! and evaluate steps read the log through a reader that fails once the
//! cancel flag is set, so reading and labelling stop at the next read; the
//! trainer checks the same flag before every optimiser step, so training
//! stops within one step on the abandoned thread (each attempt writes into
//! its own artefact directory, so nothing is overwritten either way).

pub mod evaluate;
pub mod label;
pub mod train;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use uavcast_store::{ArtifactStore, LabelOverrides, SeriesPoint};

/// Set when the job must stop (cancel requested, lease lost, shutdown).
#[derive(Clone, Debug, Default)]
pub struct CancelFlag(Arc<AtomicBool>);

impl CancelFlag {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn set(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
    /// The flag itself, for code that polls it outside the worker (the
    /// trainer checks it before every optimiser step).
    pub fn shared(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.0)
    }
    /// `Err(StepError::Cancelled)` once set: `ctx.cancel.check()?` between units of work.
    pub fn check(&self) -> Result<(), StepError> {
        if self.is_set() { Err(StepError::Cancelled) } else { Ok(()) }
    }
}

/// Reports a step's progress: fraction done in [0, 1] and a message.
pub type ProgressFn = Arc<dyn Fn(f64, &str) + Send + Sync>;

/// The job's inputs, resolved to local files.
#[derive(Clone, Debug)]
pub struct StepInputs {
    pub upload_id: String,
    pub log_path: PathBuf,
    pub log_sha256: String,
    pub rig_yaml: String,
    pub camchain_yaml: String,
    /// The upload's channels `[{topic, schema_name, message_count}]`.
    pub channels: serde_json::Value,
}

/// What a step gets.
#[derive(Clone)]
pub struct StepContext {
    pub job_id: String,
    /// Artefact key prefix for this step's outputs, e.g. `jobs/job_…/label`.
    pub output_prefix: String,
    pub inputs: Arc<StepInputs>,
    /// Labelling overrides (label step).
    pub label: LabelOverrides,
    /// The job's parameters and earlier steps' outputs (`{"params", "steps"}`).
    pub state: serde_json::Value,
    pub artifacts: Arc<dyn ArtifactStore>,
    pub cancel: CancelFlag,
    pub progress: ProgressFn,
}

/// What a step returns: outputs (artefact keys, versions), metrics, series, log lines.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutput {
    pub outputs: serde_json::Value,
    pub metrics: serde_json::Value,
    pub series: Vec<SeriesPoint>,
    /// `(level, message)`.
    pub logs: Vec<(String, String)>,
}

/// Why a step did not finish.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// The cancel flag was set.
    #[error("cancelled")]
    Cancelled,
    /// The inputs cannot work (permanent: retrying cannot help).
    #[error("{0}")]
    InvalidInput(String),
    /// Anything else (retried with back-off while attempts remain).
    #[error("{0}")]
    Failed(String),
}

/// One pipeline step.
pub trait StepRunner: Send + Sync {
    /// `label`, `train` or `evaluate`.
    fn name(&self) -> &'static str;
    /// Runs the step (blocking; called on a blocking thread).
    fn run(&self, ctx: &StepContext) -> Result<StepOutput, StepError>;
}

/// The steps a worker runs jobs with.
#[derive(Clone)]
pub struct Steps {
    pub label: Arc<dyn StepRunner>,
    pub train: Arc<dyn StepRunner>,
    pub evaluate: Arc<dyn StepRunner>,
}

impl Steps {
    /// The real steps, with the model paths and threads of `config`.
    pub fn from_config(config: &crate::WorkerConfig) -> Self {
        Self {
            label: Arc::new(label::LabelStep),
            train: Arc::new(train::TrainStep {
                default_model_dir: config.default_model_dir.clone(),
                max_sample_bytes: config.max_sample_mib.saturating_mul(1 << 20),
            }),
            evaluate: Arc::new(evaluate::EvaluateStep { ort_library: config.ort_library(), threads: config.eval_threads.max(1) }),
        }
    }
}

impl Default for Steps {
    /// [`Steps::from_config`] of `WorkerConfig::default()`.
    fn default() -> Self {
        Self::from_config(&crate::WorkerConfig::default())
    }
}

/// How a step that called `uavcast_estimator` reports its error: bad data
/// or settings are the input's fault (the job fails for good), I/O and
/// runtime failures may pass (retried). `config_is_input`: whether a model
/// configuration, checkpoint or empty training set is the input's fault
/// (training, from the job's parameters) or not (evaluation of a stored model).
pub(crate) fn estimator_error(what: &str, e: uavcast_estimator::EstimatorError, config_is_input: bool) -> StepError {
    use uavcast_estimator::EstimatorError as E;
    use uavcast_model::ModelError as M;
    match e {
        E::Model(M::InvalidConfig(_) | M::Checkpoint(_) | M::NoSamples(_)) if config_is_input => {
            StepError::InvalidInput(format!("{what}: {e}"))
        }
        E::Io { .. } | E::Vision(_) | E::Model(_) => StepError::Failed(format!("{what}: {e}")),
        E::Log(_) | E::Image { .. } | E::Frame(_) | E::Label(_) | E::Truth(_) | E::NotEnoughData(_) | E::Config { .. } => {
            StepError::InvalidInput(format!("{what}: {e}"))
        }
    }
}
