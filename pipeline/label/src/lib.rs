//! # uavcast-label
//!
//! The label-free pseudo-labeller behind `uavcast label`: from a raw rig log
//! (LiDARs, radar, fisheye camera, each on its own clock) to one label per
//! camera frame — the drone's pixel and its 3-D state X3 = [p, v, a] in the
//! rig frame — without any manual annotation and without ever reading the
//! log's ground-truth topic. The method is the paper's sections III-C and
//! III-D:
//!
//! * [`static_map`], [`cluster`]: static structure removed per sensor, the
//!   moving remainder clustered;
//! * [`tknn`]: Temporal-KNN motion vectors between clusters of frames
//!   `t`, `t+Δt`, `t+Δt+1` with gradient filtering (Algorithm 1);
//! * [`clock`]: each range sensor's clock offset against a reference sensor,
//!   by aligning its clusters with the reference's tracks;
//! * [`tracks`], [`kinematics`]: tracks and X3 over time by a
//!   constant-acceleration Kalman filter and RTS smoother, with gaps bridged
//!   only while the covariance allows;
//! * [`cues`]: ORB motion states and event-camera motion near the projected
//!   track (uavcast-vision);
//! * [`align`]: the cross-modal alignment loss `1 − cos + λ‖X2 − X2_ORB‖²`
//!   (Algorithm 2) minimised over the camera's rotation error and clock
//!   offset;
//! * `bearings`: the aligned camera's cues as bearing measurements in the
//!   tracks where the range sensors alone are coarse (a radar-only stretch);
//! * [`labels`], [`csv`]: labels and `labels.csv`.
//!
//! The library opens no files: [`label_log`] takes any `Read + Seek` (a
//! file, or `Cursor<&[u8]>` over bytes) and parsed rig and camera.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let rig = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string("rig.yaml")?)?;
//! let camera = uavcast_geometry::camchain::parse(&std::fs::read_to_string("camchain.yaml")?)?.camera;
//! let log = std::io::BufReader::new(std::fs::File::open("log.mcap")?);
//! let out = uavcast_label::label_log(log, &rig, &camera, &uavcast_label::LabelConfig::default(), &mut |_| {})?;
//! uavcast_label::write_labels_csv(&out.rows, std::fs::File::create("labels.csv")?)?;
//! # Ok(()) }
//! ```

pub mod align;
mod bearings;
pub mod blob;
pub mod clock;
pub mod cluster;
pub mod config;
pub mod csv;
pub mod cues;
pub mod drone;
pub mod edges;
pub mod handover;
mod error;
pub mod ingest;
pub mod kinematics;
pub mod labels;
pub mod luma;
mod output;
mod par;
mod pipeline;
pub mod rotation;
pub mod static_map;
pub mod tknn;
pub mod tracks;

pub use config::LabelConfig;
pub use csv::{CSV_HEADER, write_labels_csv};
pub use error::LabelError;
pub use output::{
    Diagnostics, ImageEvidence, LabelOutput, LabelRow, LabelSummary, Progress, RejectCounts, RotationCorrection,
    SensorClockEstimate, Stage, StageSeconds, TrackInfo,
};
pub use pipeline::label_log;

/// [`label_log`] over a log held in memory.
pub fn label_log_bytes(
    log: &[u8],
    rig: &uavcast_geometry::Rig,
    camera: &uavcast_geometry::MeiCamera,
    config: &LabelConfig,
    progress: &mut dyn FnMut(Progress),
) -> Result<LabelOutput, LabelError> {
    label_log(std::io::Cursor::new(log), rig, camera, config, progress)
}
