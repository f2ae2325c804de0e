//! The one error type of the crate.

use thiserror::Error;

/// Everything that can stop a labelling run.
#[derive(Debug, Error)]
pub enum LabelError {
    /// A [`crate::LabelConfig`] field is out of its meaningful range.
    #[error("label config: `{field}` {problem}")]
    Config { field: &'static str, problem: String },

    /// The log could not be read or a message of a rig topic could not be decoded.
    #[error("reading the log: {0}")]
    Log(String),

    /// A camera image could not be decoded.
    #[error("decoding camera frame stamped {timestamp_ns} ns: {problem}")]
    Image { timestamp_ns: i64, problem: String },

    /// A topic that rig.yaml names is absent from the log or of an unexpected type.
    #[error("topic `{topic}`: {problem}")]
    Topic { topic: String, problem: String },

    /// The log holds too little of something to label at all.
    #[error("not enough data: {0}")]
    NotEnoughData(String),

    /// Writing the CSV failed.
    #[error("writing labels.csv: {0}")]
    Io(#[from] std::io::Error),
}

impl LabelError {
    pub(crate) fn config(field: &'static str, problem: impl Into<String>) -> Self {
        Self::Config { field, problem: problem.into() }
    }
}
