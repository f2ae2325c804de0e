//! # uavcast-sim
//!
//! A physically grounded, seeded, deterministic simulator of the uavcast
//! sensor rig watching a quadrotor: what `uavcast sim` writes. One seed
//! gives the same bytes on every machine and thread count.
//!
//! * **World**: a ground plane, buildings and vehicles as boxes, trees as
//!   trunk + porous crown (`scene`, `materials`), seen by
//!   every sensor through one grid-accelerated ray caster (`grid`); sun,
//!   sky and clouds (`sky`).
//! * **Drone**: Mavic 2 / Mavic 3 / Phantom 4 / M300 part models with their
//!   published sizes and limits (`airframes`, `drone`), flying minimum-jerk
//!   segments between waypoints 8–80 m away with hovers and sharp turns
//!   (`planner`, `trajectory`).
//! * **Sensors**, each on its own clock relative to the camera clock, the
//!   reference (offset 20–200 ms either way, drift 5–50 ppm; `clocks`):
//!   a Livox Avia (rosette, 70.4° × 77.2°) and a Mid-360 (360° × 59°), both
//!   10 Hz, every shot cast at its own instant (`scan_pattern`, `lidar`); a
//!   15 Hz mmWave radar (`radar`); a 30 fps 1280 × 720 ~200° fisheye
//!   rendered through the true Mei model with motion blur, an anti-aliased
//!   drone, glare and sensor noise, or by night with LEDs
//!   (`camera_render`, `drone_render`, `image_pipeline`); a 20 Hz total
//!   station for ground truth. Where they sit: `mounts`; two more rigs of
//!   other optics and other poses, coarser ([`RigLayout::Compact`], 1024 ×
//!   768) and finer ([`RigLayout::Fine`], 1920 × 1200), are for measuring
//!   the pipeline on rigs it was not tuned on.
//! * **Outputs** (`simulate`, `writer`): the MCAP log (ROS 2 `cdr`, or
//!   ROS 1 with the Mid-360 as `livox_ros_driver/CustomMsg`), rig.yaml (the
//!   camera extrinsic off by 1–2° on purpose), camchain.yaml (true
//!   intrinsics) and a [`SimTruth`] (`truth.json`).
//!
//! The library opens no files: [`simulate()`] writes the log into any
//! `Write + Seek` and returns the rest as values.
//!
//! ```no_run
//! use uavcast_sim::{DroneType, SimConfig, simulate};
//!
//! let config = SimConfig::cli(7, 2.0, DroneType::Mavic2, false, false);
//! let mut log = std::io::Cursor::new(Vec::new());
//! let out = simulate(&config, &mut log)?;
//! assert!(out.rig_yaml.contains("/livox/avia"));
//! let truth_json = out.truth.to_json()?;
//! # let _ = truth_json;
//! # Ok::<(), uavcast_sim::SimError>(())
//! ```
//!
//! ## Modules
//!
//! `config`, `error`, `rng`, `raycast`, `grid`, `scene`, `materials`,
//! `sky`, `airframes`, `drone`, `planner`, `trajectory`, `world`,
//! `mounts`, `clocks`, `scan_pattern`, `lidar`, `radar`, `camera_render`,
//! `drone_render`, `image_pipeline`, `setup`, `simulate`, `writer`,
//! `truth`, `preview` (the flight's geometry alone, for choosing seeds); each says what it owns in its header.
//!
//! Conventions: rig frame x forward, y left, z up (origin at the mounting
//! plate, 1.6 m above the ground); camera frame x right, y down, z along
//! the optical axis; `a_from_b * point_in_b = point_in_a`; metres, seconds,
//! nanoseconds; pixel centres at integer coordinates.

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
mod preview;
mod psf;
mod radar;
mod raycast;
mod rng;
mod scan_pattern;
mod scene;
mod setup;
mod simulate;
mod sky;
mod trajectory;
mod truth;
mod world;
mod writer;

pub use clocks::{LOG_START_NS, SensorClock};
pub use config::{DroneType, LidarMessageFormat, LogEncoding, RigLayout, SimConfig};
pub use drone::DroneDimensions;
pub use error::SimError;
pub use preview::{FlightPoint, flight_preview};
pub use simulate::{SimOutputs, SimStats, simulate, simulate_with_progress};
pub use truth::{CameraTruth, FrameTruth, ScanTruth, SensorTruth, SimTruth};
