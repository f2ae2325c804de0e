//! # uavcast-geometry
//!
//! Camera and rig geometry for uavcast, pure and allocation-light:
//!
//! * [`MeiCamera`] — the unified (Mei / omnidirectional) camera model with
//!   radial-tangential distortion, exactly as Kalibr's `omni` + `radtan` and
//!   OpenCV's `cv::omnidir` define it: projection π with a validity test, the
//!   analytic 2×3 Jacobian J, lifting a pixel back to a unit ray (Newton
//!   undistortion that converges over the whole field of view), and the
//!   image-space motion state X2 = [u, J·V, J·α + J̇·V] from the 3-D state X3.
//! * [`camchain`] — Kalibr `camchain.yaml` parsing and writing.
//! * [`rig`] — `rig.yaml`: sensor topics and `T_rig_sensor` poses.
//! * [`RigCamera`] / [`PixelRay`] — a pixel's viewing ray in the rig frame
//!   and its per-pixel derivatives (the model's stage-3 geometry input).
//!
//! Conventions: camera frame x right, y down, z along the optical axis;
//! `rig_from_camera * point_in_camera = point_in_rig`; metres, seconds.

pub mod camchain;
mod camera;
mod error;
mod jet;
mod lift;
mod ray;
pub mod rig;
mod state;

pub use camera::MeiCamera;
pub use error::GeometryError;
pub use jet::Jet2;
pub use ray::{PixelRay, RigCamera};
pub use rig::{CameraMount, Rig, SensorMount};
pub use state::{ImageState, MotionState};
