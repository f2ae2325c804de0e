//! uavcast-label (being written)
pub mod cluster;
pub mod error;
pub mod kinematics;
pub mod static_map;
pub mod tknn;
pub mod tracks;
