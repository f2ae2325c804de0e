//! Pixel rays in the rig frame: where a pixel looks from, the unit ray
//! through it, and how that ray turns per pixel — what stage 3 of the model
//! needs to put a detection on its viewing ray and to read its apparent size
//! as an angle.

use nalgebra::{Isometry3, Vector2, Vector3};

use crate::{MeiCamera, Rig};

/// A calibrated camera placed on the rig.
#[derive(Clone, Debug, PartialEq)]
pub struct RigCamera {
    pub camera: MeiCamera,
    /// `rig_from_camera * point_in_camera = point_in_rig`.
    pub rig_from_camera: Isometry3<f64>,
}

/// The viewing ray of one pixel, rig frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelRay {
    /// The pixel the ray was lifted at.
    pub pixel: Vector2<f64>,
    /// The camera centre, m.
    pub origin_m: Vector3<f64>,
    /// Unit ray through `pixel`.
    pub direction: Vector3<f64>,
    /// ∂direction/∂u and ∂direction/∂v, per pixel (rad/px in magnitude).
    pub d_direction_du: Vector3<f64>,
    pub d_direction_dv: Vector3<f64>,
}

/// Half-step of the central differences, pixels.
const STEP_PX: f64 = 0.5;

impl RigCamera {
    /// `camera` (the intrinsics of `rig`'s camchain) where `rig` mounts it.
    pub fn on_rig(camera: MeiCamera, rig: &Rig) -> Self {
        Self { camera, rig_from_camera: rig.camera.rig_from_camera }
    }

    /// The ray through `pixel`, with its derivatives by central differences
    /// of [`MeiCamera::lift`]; `None` where no projectable ray passes
    /// through the pixel or its ±½ px neighbours.
    pub fn pixel_ray(&self, pixel: Vector2<f64>) -> Option<PixelRay> {
        let lift = |p: Vector2<f64>| self.camera.lift(&p).map(|r| self.rig_from_camera.rotation * r.into_inner());
        let centre = lift(pixel)?;
        let du = (lift(pixel + Vector2::new(STEP_PX, 0.0))? - lift(pixel - Vector2::new(STEP_PX, 0.0))?) / (2.0 * STEP_PX);
        let dv = (lift(pixel + Vector2::new(0.0, STEP_PX))? - lift(pixel - Vector2::new(0.0, STEP_PX))?) / (2.0 * STEP_PX);
        Some(PixelRay {
            pixel,
            origin_m: self.rig_from_camera.translation.vector,
            direction: centre,
            d_direction_du: du,
            d_direction_dv: dv,
        })
    }
}

impl PixelRay {
    /// `[u, v, origin (3), direction (3), ∂/∂u (3), ∂/∂v (3)]`: the model's
    /// `pixel_ray` input row.
    pub fn to_row(&self) -> [f32; 14] {
        let mut row = [0.0f32; 14];
        row[0] = self.pixel.x as f32;
        row[1] = self.pixel.y as f32;
        for (i, v) in [self.origin_m, self.direction, self.d_direction_du, self.d_direction_dv].iter().enumerate() {
            for k in 0..3 {
                row[2 + 3 * i + k] = v[k] as f32;
            }
        }
        row
    }

    /// The ray towards a known rig-frame point seen at `pixel` (a label),
    /// keeping this ray's per-pixel derivatives: what training feeds stage 3,
    /// so that its rays agree with the 3-D labels whatever the rig file's
    /// extrinsic error.
    pub fn towards(&self, point_m: &Vector3<f64>) -> Option<PixelRay> {
        let d = point_m - self.origin_m;
        let n = d.norm();
        (n > 1e-9).then(|| PixelRay { direction: d / n, ..*self })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn rig_camera() -> RigCamera {
        let camera = MeiCamera::new(1.2, [700.0, 700.0, 640.0, 360.0], [-0.05, 0.01, 0.0002, -0.0001], [1280, 720]).unwrap();
        let rig_from_camera =
            Isometry3::from_parts(Translation3::new(0.1, -0.05, 0.2), UnitQuaternion::from_euler_angles(-1.9, 0.1, -1.5));
        RigCamera { camera, rig_from_camera }
    }

    #[test]
    fn ray_reprojects_and_derivatives_match_neighbour_pixels() {
        let rc = rig_camera();
        for px in [Vector2::new(640.0, 360.0), Vector2::new(100.0, 80.0), Vector2::new(1200.0, 650.0)] {
            let r = rc.pixel_ray(px).unwrap();
            assert!((r.direction.norm() - 1.0).abs() < 1e-9);
            // A point 30 m along the ray projects back onto the pixel.
            let p_rig = r.origin_m + 30.0 * r.direction;
            let p_cam = rc.rig_from_camera.inverse_transform_point(&p_rig.into());
            let back = rc.camera.project(&p_cam.coords).unwrap();
            assert!((back - px).norm() < 1e-6, "{back:?} vs {px:?}");
            // A 3 px step moves the ray as the derivatives say, to first
            // order: what is left is a few % of the step (second order).
            let moved = rc.pixel_ray(px + Vector2::new(3.0, -2.0)).unwrap().direction;
            let linear = r.direction + 3.0 * r.d_direction_du - 2.0 * r.d_direction_dv;
            let (residual, step) = ((moved - linear).norm(), (moved - r.direction).norm());
            assert!(residual < 0.03 * step, "residual {residual} of a {step} step");
            // The derivatives are about 1 / focal length in magnitude.
            let rad_per_px = r.d_direction_du.norm();
            assert!(rad_per_px > 0.3 / 700.0 && rad_per_px < 3.0 / 700.0, "{rad_per_px}");
        }
    }

    #[test]
    fn towards_keeps_the_origin_and_derivatives() {
        let rc = rig_camera();
        let r = rc.pixel_ray(Vector2::new(500.0, 300.0)).unwrap();
        let t = r.towards(&Vector3::new(10.0, 5.0, 3.0)).unwrap();
        assert_eq!(t.d_direction_du, r.d_direction_du);
        assert!((t.direction.norm() - 1.0).abs() < 1e-12);
        assert!(r.towards(&r.origin_m).is_none());
    }
}
