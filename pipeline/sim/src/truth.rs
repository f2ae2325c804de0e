//! [`SimTruth`]: everything the simulator knows and the log does not say
//! outright, for tests and evaluation (`truth.json`). Frames are the rig
//! frame; stamps are reference (camera) clock nanoseconds.

use serde::{Deserialize, Serialize};

use crate::DroneType;
use crate::clocks::SensorClock;
use crate::drone::DroneDimensions;

/// The camera's true calibration and the error put into rig.yaml.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraTruth {
    pub topic: String,
    /// TRUE `T_rig_camera`, 4×4 row-major.
    pub rig_from_camera: [[f64; 4]; 4],
    /// What rig.yaml says: `rig_from_camera · exp(axis · angle)`.
    pub rig_from_camera_reported: [[f64; 4]; 4],
    /// Angle of the rotation between the two, degrees (1–2).
    pub extrinsic_error_deg: f64,
    /// Its unit axis, camera frame.
    pub extrinsic_error_axis_in_camera: [f64; 3],
    /// `[xi, fu, fv, pu, pv]` and `[k1, k2, p1, p2]` (also in camchain.yaml).
    pub intrinsics: [f64; 5],
    pub distortion: [f64; 4],
    /// Frame period, exposure and where the stamp sits (mid-exposure).
    pub frame_rate_hz: f64,
    pub exposure_s: f64,
}

/// One LiDAR or radar clock, relative to the camera clock:
/// `sensor_ns = camera_ns + offset_ns + drift_ppm · 1e-6 · (camera_ns −
/// log_start_ns)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorTruth {
    pub name: String,
    pub topic: String,
    pub clock: SensorClock,
    pub rate_hz: f64,
    /// Message type on the topic (`PointCloud2` or `LivoxCustomMsg`).
    pub message: String,
}

/// The drone at one camera frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// The frame's stamp (mid-exposure), camera clock.
    pub timestamp_ns: i64,
    /// Body centre (the tracked point), rig frame.
    pub position_m: [f64; 3],
    pub velocity_mps: [f64; 3],
    pub acceleration_mps2: [f64; 3],
    /// Distance from the camera centre.
    pub range_m: f64,
    /// TRUE projection of the body centre (true intrinsics and extrinsics),
    /// when projectable; may lie outside the image.
    pub pixel: Option<[f64; 2]>,
    /// The body centre projects inside the image.
    pub in_image: bool,
    /// Screen box of the airframe outline (rotor rims, body, gear),
    /// `[u_min, v_min, u_max, v_max]`, px.
    pub bbox_px: Option<[f64; 4]>,
    /// Larger side of that box, px.
    pub size_px: Option<f64>,
    /// Silhouette area actually rendered, px (sum of sub-pixel coverage
    /// over the exposure; 0 when not rendered).
    pub coverage_px: f64,
    /// Fraction of the rendered silhouette not hidden by the scene (tree
    /// crowns count by their transmittance); `None` when not rendered.
    pub unoccluded_fraction: Option<f64>,
    /// In the image and at least half unoccluded.
    pub visible: bool,
}

/// One LiDAR scan or radar frame: what it held and which points came from
/// the drone (for scoring pseudo-labels).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanTruth {
    pub sensor: String,
    /// Header stamp, sensor clock.
    pub stamp_ns: i64,
    /// Scan start (radar: measurement time), camera clock.
    pub reference_start_ns: i64,
    /// Shots fired (LiDAR; 0 for the radar).
    pub shots: usize,
    pub points: usize,
    /// Returns from the drone.
    pub drone_returns: usize,
    /// Their indices among the message's points.
    pub drone_point_indices: Vec<u32>,
    /// Drone range from the sensor at mid-scan.
    pub drone_range_m: f64,
}

/// Everything true about one simulated log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    pub seed: u64,
    pub drone: DroneType,
    pub drone_dimensions: DroneDimensions,
    pub night: bool,
    pub duration_s: f64,
    /// Camera-clock stamp of t = 0.
    pub log_start_ns: i64,
    pub camera: CameraTruth,
    /// LiDARs and radar, with their clocks.
    pub sensors: Vec<SensorTruth>,
    /// Ground-truth topic: 20 Hz PointStamped, rig frame, camera clock,
    /// σ ≈ 2 mm; no message while the line of sight from the total station
    /// (at `ground_truth_station_m`) is blocked.
    pub ground_truth_topic: String,
    pub ground_truth_station_m: [f64; 3],
    /// Unit vector towards the sun, rig frame.
    pub sun_direction: [f64; 3],
    pub frames: Vec<FrameTruth>,
    /// Every LiDAR scan and radar frame, in simulation order.
    pub scans: Vec<ScanTruth>,
}

impl SimTruth {
    /// Pretty JSON (`truth.json`).
    pub fn to_json(&self) -> Result<String, crate::SimError> {
        Ok(serde_json::to_string_pretty(self)?)
    }
}
