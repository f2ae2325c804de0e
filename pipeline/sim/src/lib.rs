//! uavcast-sim (being written)

mod config;
mod drone;
mod error;
mod grid;
mod raycast;
mod rng;
mod scene;
mod trajectory;

pub use config::{DroneType, LidarMessageFormat, LogEncoding, SimConfig};
pub use drone::DroneDimensions;
pub use error::SimError;
