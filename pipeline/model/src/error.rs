//! [`ModelError`]: the one error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while building, training, exporting or
/// serving the model. Messages say what was expected and what was found.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A configuration value is out of its valid range or inconsistent with another.
    #[error("invalid model configuration: {0}")]
    InvalidConfig(String),
    /// An input tensor or sample does not have the size the configuration implies.
    #[error("{what}: expected {expected} values, got {actual}")]
    InputSize {
        /// Which input.
        what: String,
        /// Number of values the configuration implies.
        expected: usize,
        /// Number of values given.
        actual: usize,
    },
    /// A training call got no usable samples.
    #[error("no training samples for {0}")]
    NoSamples(&'static str),
    /// A parameter is missing from a checkpoint or has the wrong shape.
    #[error("parameter `{name}`: {problem}")]
    Parameter {
        /// Parameter name.
        name: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A checkpoint or manifest could not be (de)serialised.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Training diverged (a loss became NaN or infinite).
    #[error("training diverged at {stage} step {step}: loss = {loss}")]
    Diverged {
        /// Training stage.
        stage: &'static str,
        /// Optimiser step (0-based).
        step: usize,
        /// The non-finite loss value.
        loss: f32,
    },
    /// The ONNX Runtime shared library could not be loaded.
    #[error(
        "could not load the ONNX Runtime library from {path}: {reason} \
         (run scripts/setup.sh, or point ORT_DYLIB_PATH at libonnxruntime.so.1.31.1)"
    )]
    OrtLibrary {
        /// The path that was tried.
        path: PathBuf,
        /// Why loading failed.
        reason: String,
    },
    /// ONNX Runtime rejected the model or failed while running it.
    #[error("ONNX Runtime: {0}")]
    Ort(String),
    /// Training was stopped through [`crate::train::Trainer::set_stop_flag`].
    #[error("training stopped on request at {stage} step {step}")]
    Stopped { stage: &'static str, step: usize },
    /// The inference thread has stopped (its handle was shut down or it panicked).
    #[error("the inference thread is not running")]
    InferenceStopped,
    /// The inference queue is full; the caller should shed load (HTTP 429).
    #[error("inference queue full ({capacity} requests waiting)")]
    Overloaded {
        /// Queue capacity.
        capacity: usize,
    },
    /// A tensor operation failed inside candle (a bug or an inconsistent shape).
    #[error("tensor operation: {0}")]
    Tensor(#[from] candle_core::Error),
}

impl From<ort::Error> for ModelError {
    fn from(e: ort::Error) -> Self {
        ModelError::Ort(e.to_string())
    }
}

/// Result alias of this crate.
pub type Result<T, E = ModelError> = std::result::Result<T, E>;
