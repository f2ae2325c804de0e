//! uavcast-label (being written)
pub mod error;
pub mod kinematics;
