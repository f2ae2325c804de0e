//! The [`StepRunner`] seam: one pipeline step (label, train, evaluate) as a
//! blocking function of a [`StepContext`]. The executor owns everything
//! around it — leases, retries, checkpoints, cancellation, progress
//! storage — so a step only reads its inputs, reports progress, checks
//! [`CancelFlag`] and returns a [`StepOutput`].
//!
//! * [`label::LabelStep`] — the real labeller (`uavcast_label::label_log`);
//! * [`Unavailable`] — `train` and `evaluate` until `uavcast-estimator`
//!   exposes its entry points: the job fails with
//!   `step not available in this build`.

pub mod label;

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
    /// The step is not part of this build (permanent).
    #[error("step not available in this build: {0}")]
    Unavailable(String),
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

/// A step this build does not have.
#[derive(Debug)]
pub struct Unavailable {
    pub name: &'static str,
    pub why: &'static str,
}

impl StepRunner for Unavailable {
    fn name(&self) -> &'static str {
        self.name
    }
    fn run(&self, _ctx: &StepContext) -> Result<StepOutput, StepError> {
        Err(StepError::Unavailable(format!("`{}`: {}", self.name, self.why)))
    }
}

/// The steps a worker runs jobs with.
#[derive(Clone)]
pub struct Steps {
    pub label: Arc<dyn StepRunner>,
    pub train: Arc<dyn StepRunner>,
    pub evaluate: Arc<dyn StepRunner>,
}

impl Default for Steps {
    /// The real label step; train and evaluate are [`Unavailable`] until
    /// `uavcast-estimator` publishes `train`/`evaluate` entry points.
    fn default() -> Self {
        Self {
            label: Arc::new(label::LabelStep),
            train: Arc::new(Unavailable {
                name: "train",
                why: "uavcast-estimator has no train() entry point yet",
            }),
            evaluate: Arc::new(Unavailable {
                name: "evaluate",
                why: "uavcast-estimator's evaluate() is not wired into the worker yet",
            }),
        }
    }
}
