//! Kinematic states: the 9-D 3-D state X3 and the 6-D image state X2.

use nalgebra::{Vector2, Vector3};

/// X3 = [position, velocity, acceleration] of a point, in one frame
/// (metres, m/s, m/s²).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct MotionState {
    pub position_m: Vector3<f64>,
    pub velocity_mps: Vector3<f64>,
    pub acceleration_mps2: Vector3<f64>,
}

/// X2 = [u, u̇, ü]: pixel position, pixel velocity (px/s) and pixel
/// acceleration (px/s²).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ImageState {
    pub pixel: Vector2<f64>,
    pub pixel_velocity: Vector2<f64>,
    pub pixel_acceleration: Vector2<f64>,
}

impl ImageState {
    /// The state as the 6-vector `[u, v, u̇, v̇, ü, v̈]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.pixel.x,
            self.pixel.y,
            self.pixel_velocity.x,
            self.pixel_velocity.y,
            self.pixel_acceleration.x,
            self.pixel_acceleration.y,
        ]
    }
}
