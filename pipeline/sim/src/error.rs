//! The crate's one error type, [`SimError`].

/// Everything that can go wrong configuring or running a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of its physical or supported range.
    #[error("sim config: {field}: {problem}")]
    InvalidConfig {
        field: &'static str,
        problem: String,
    },
    /// An unknown drone name (CLI `--drone`).
    #[error("unknown drone `{0}`: expected one of mavic2, mavic3, phantom4, m300")]
    UnknownDrone(String),
    /// The flight planner could not find a collision-free, dynamically
    /// feasible trajectory in the generated scene.
    #[error("flight planning failed: {0}")]
    Planning(String),
    /// The simulated camera model was rejected by `uavcast-geometry`.
    #[error("camera model: {0}")]
    Geometry(#[from] uavcast_geometry::GeometryError),
    /// JPEG encoding of a camera frame failed.
    #[error("jpeg encoding of frame {frame}: {message}")]
    Jpeg { frame: usize, message: String },
    /// Writing the MCAP log failed.
    #[error("writing the log: {0}")]
    Log(String),
    /// Serialising the ground truth failed.
    #[error("serialising truth: {0}")]
    Json(#[from] serde_json::Error),
}

impl SimError {
    pub(crate) fn config(field: &'static str, problem: impl Into<String>) -> Self {
        Self::InvalidConfig {
            field,
            problem: problem.into(),
        }
    }
}
