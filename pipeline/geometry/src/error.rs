//! The crate's error type.

/// Everything that can go wrong parsing or validating geometry inputs.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// The YAML text could not be parsed at all.
    #[error("{what}: invalid YAML: {source}")]
    Yaml {
        what: &'static str,
        #[source]
        source: serde_yaml::Error,
    },
    /// A field is present but its value is unusable.
    #[error("{field}: {problem}")]
    InvalidField { field: String, problem: String },
    /// A required entry is missing.
    #[error("{0}: missing")]
    Missing(String),
}

impl GeometryError {
    pub(crate) fn invalid(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self::InvalidField { field: field.into(), problem: problem.into() }
    }
}
