//! # uavcast-eval
//!
//! Scores per-frame estimates (current 3-D position and 1–5 s forecasts)
//! against ground truth, the way the paper's tables do, and builds the
//! contract's `metrics.json`:
//!
//! * [`truth::TruthTrack`] — ground-truth positions with interpolation;
//! * [`baselines`] — constant-velocity and constant-acceleration
//!   extrapolation from the same current estimates, and a constant-velocity
//!   Kalman filter (Stone Soup-style white-noise acceleration, q ≈ 0.15);
//! * [`metrics`] — RMSE and MAE of Dx, Dy, Dz, E0s … E5s, detection rate and
//!   σ calibration; the `metrics.json` rows.

pub mod baselines;
pub mod metrics;
pub mod truth;

pub use metrics::{ErrorTable, MethodRow, MetricsFile, score};
pub use truth::TruthTrack;

use nalgebra::Vector3;

/// Forecast horizons, seconds.
pub const HORIZONS_S: [f64; 5] = [1.0, 2.0, 3.0, 4.0, 5.0];

/// One method's output for one camera frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameEstimate {
    pub timestamp_ns: i64,
    /// `None`: not detected on this frame.
    pub position_m: Option<Vector3<f64>>,
    /// Forecasts for [`HORIZONS_S`], each with its σ in metres.
    pub forecasts: [Option<(Vector3<f64>, f64)>; 5],
}

impl FrameEstimate {
    pub fn not_detected(timestamp_ns: i64) -> Self {
        Self { timestamp_ns, position_m: None, forecasts: [None; 5] }
    }
}

/// Errors of the evaluation.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("ground truth: expected at least 2 samples in increasing time, got {0}")]
    TooLittleTruth(usize),
    #[error("ground truth: stamps must increase strictly (sample {index}: {previous_ns} then {timestamp_ns})")]
    UnorderedTruth { index: usize, previous_ns: i64, timestamp_ns: i64 },
    #[error("ground truth: non-finite position at sample {0}")]
    NonFiniteTruth(usize),
}
