//! # uavcast-sim
//!
//! A physically grounded, seeded, deterministic simulator of the uavcast
//! sensor rig watching a quadrotor: what `uavcast sim` writes.
//!
//! * **World** ([`scene`](crate) internals): a ground plane, buildings and
//!   vehicles as boxes, trees as trunk + porous crown, all seen through one
//!   grid-accelerated ray caster by every sensor; sun, sky and clouds.
//! * **Drone**: Mavic 2 / Mavic 3 / Phantom 4 / M300 part models with their
//!   published sizes and speed limits, flying minimum-jerk segments between
//!   waypoints 8–80 m away, with hovers and sharp turns.
//! * **Sensors**, each on its own clock (offset up to ±200 ms, drift tens of
//!   ppm) relative to the camera clock, the reference:
//!   a Livox Avia (rosette, 70.4° × 77.2°) and a Mid-360 (360° × 59°), both
//!   10 Hz and ray-cast per shot at the shot's own time; a 15 Hz mmWave
//!   radar; a 30 fps 1280 × 720 ~200° fisheye rendered through the true Mei
//!   model (motion blur, anti-aliased tiny drone, glare, sensor noise,
//!   `night` mode with LEDs); a 20 Hz total station for ground truth.
//! * **Outputs**: the MCAP log (ROS 2 `cdr` or ROS 1), rig.yaml (camera
//!   extrinsic off by 1–2° on purpose), camchain.yaml (true intrinsics) and a
//!   [`SimTruth`].
//!
//! The library opens no files: [`simulate`] writes the log into any
//! `Write + Seek` and returns the rest as values.
//!
//! ```no_run
//! let config = uavcast_sim::SimConfig { duration_s: 2.0, ..Default::default() };
//! let mut log = std::io::Cursor::new(Vec::new());
//! let out = uavcast_sim::simulate(&config, &mut log)?;
//! assert!(out.rig_yaml.contains("/livox/avia"));
//! # Ok::<(), uavcast_sim::SimError>(())
//! ```

mod airframes;
mod camera_render;
mod clocks;
mod config;
mod drone;
mod drone_render;
mod error;
mod grid;
mod image_pipeline;
mod lidar;
mod materials;
mod mounts;
mod planner;
mod radar;
mod raycast;
mod rng;
mod scan_pattern;
mod scene;
mod simulate;
mod sky;
mod trajectory;
mod truth;
mod world;
mod writer;

pub use clocks::{LOG_START_NS, SensorClock};
pub use config::{DroneType, LidarMessageFormat, LogEncoding, SimConfig};
pub use drone::DroneDimensions;
pub use error::SimError;
pub use simulate::{SimOutputs, SimStats, simulate, simulate_with_progress};
pub use truth::{CameraTruth, FrameTruth, ScanTruth, SensorTruth, SimTruth};
