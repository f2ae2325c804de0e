//! [`EstimatorError`]: the one error type of the crate.

use thiserror::Error;

/// Everything that can stop building a data set, training, estimating or
/// evaluating. Messages say what was expected and what was found.
#[derive(Debug, Error)]
pub enum EstimatorError {
    /// The log could not be read or a message could not be decoded.
    #[error("reading the log: {0}")]
    Log(#[from] uavcast_log::LogError),
    /// A camera image could not be decoded into pixels.
    #[error("camera frame stamped {timestamp_ns} ns: {problem}")]
    Image { timestamp_ns: i64, problem: String },
    /// A frame does not have the size or layout the stream expects.
    #[error("frame: {0}")]
    Frame(String),
    /// Event or ORB processing rejected its input.
    #[error("image cues: {0}")]
    Vision(#[from] uavcast_vision::VisionError),
    /// The model failed (configuration, training, export or inference).
    #[error("model: {0}")]
    Model(#[from] uavcast_model::ModelError),
    /// The pseudo-labeller failed.
    #[error("labelling: {0}")]
    Label(#[from] uavcast_label::LabelError),
    /// Ground truth is missing or unusable (evaluation only).
    #[error("ground truth: {0}")]
    Truth(String),
    /// Too little data to do what was asked.
    #[error("not enough data: {0}")]
    NotEnoughData(String),
    /// A configuration value is out of range.
    #[error("configuration: `{field}` {problem}")]
    Config { field: &'static str, problem: String },
    /// Writing output failed.
    #[error("writing {what}: {source}")]
    Io { what: &'static str, source: std::io::Error },
}

impl EstimatorError {
    pub(crate) fn config(field: &'static str, problem: impl Into<String>) -> Self {
        Self::Config { field, problem: problem.into() }
    }
}

/// Result alias of this crate.
pub type Result<T, E = EstimatorError> = std::result::Result<T, E>;
