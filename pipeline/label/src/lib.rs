//! uavcast-label (being written)
pub mod align;
pub mod clock;
pub mod cluster;
pub mod config;
pub mod csv;
pub mod cues;
pub mod error;
pub mod ingest;
pub mod kinematics;
pub mod static_map;
pub mod tknn;
pub mod tracks;

pub use config::LabelConfig;
pub use error::LabelError;

/// Pipeline stages, for progress reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    ReadingRangeSensors,
    Tracking,
    ReadingCamera,
    Aligning,
    Labelling,
}

/// A progress report: `done` of `total` units of the stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    pub stage: Stage,
    pub done: u64,
    pub total: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LabelRow {
    pub timestamp_ns: i64,
    pub pixel: [f64; 2],
    pub position_in_rig_m: [f64; 3],
    pub velocity_in_rig_mps: [f64; 3],
    pub acceleration_in_rig_mps2: [f64; 3],
    pub score: f64,
}
