//! The simulated rig: where each sensor sits (true `rig_from_sensor`), the
//! fisheye's true intrinsics, and the deliberately wrong camera extrinsic
//! written to rig.yaml (the true one rotated by 1–2° about a seeded axis, as
//! an imperfect hand-eye calibration would leave it). LiDAR and radar
//! extrinsics are written true.
//!
//! Rig frame: x forward, y left, z up, origin at the mounting plate. The
//! camera looks forward with its optical axis tilted 35° up, so the sky where
//! drones fly fills most of the image; the Avia is tilted 30° up; the Mid-360
//! stands upright on top; the radar faces forward, tilted 10° up. That is
//! [`RigLayout::Standard`]; [`RigLayout::Compact`] and [`RigLayout::Fine`]
//! are rigs with other optics (coarser and finer pixels) and other poses
//! (see their docs), for measuring how the pipeline does on rigs nothing
//! was tuned on.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use uavcast_geometry::{CameraMount, MeiCamera, Rig, SensorMount};

use crate::{RigLayout, SimError};

pub(crate) const CAMERA_TOPIC: &str = "/cam0/image/compressed";
pub(crate) const AVIA_TOPIC: &str = "/livox/avia";
pub(crate) const MID360_TOPIC: &str = "/livox/mid360";
pub(crate) const RADAR_TOPIC: &str = "/radar/points";
pub(crate) const LEICA_TOPIC: &str = "/leica/position";

/// True and reported poses of every sensor, and the camera intrinsics.
#[derive(Clone, Debug)]
pub(crate) struct Mounts {
    pub camera: MeiCamera,
    pub rig_from_camera: Isometry3<f64>,
    /// What rig.yaml says: `rig_from_camera · exp([axis]× angle)`.
    pub rig_from_camera_reported: Isometry3<f64>,
    pub extrinsic_error_deg: f64,
    /// Rotation axis of the error, camera frame.
    pub extrinsic_error_axis: Vector3<f64>,
    pub rig_from_avia: Isometry3<f64>,
    pub rig_from_mid360: Isometry3<f64>,
    pub rig_from_radar: Isometry3<f64>,
}

/// A ~200° × 122° (224° diagonal) fisheye, 1280 × 720, in Kalibr's omni +
/// radtan model: ξ = 1.25, f = 725 px (≈ 322 px/rad at the centre, so a
/// 0.35 m drone is ~14 px at 8 m and ~1.4 px at 80 m).
pub(crate) fn true_camera() -> Result<MeiCamera, SimError> {
    Ok(MeiCamera::new(
        1.25,
        [725.3, 724.1, 641.7, 358.9],
        [-0.05, 0.01, 3.0e-4, -2.0e-4],
        [1280, 720],
    )?)
}

/// The compact rig's fisheye: 1024 × 768, ~200° across, ξ = 0.95, f = 440
/// px (≈ 226 px/rad at the centre: a 0.35 m drone is ~10 px at 8 m).
fn compact_camera() -> Result<MeiCamera, SimError> {
    Ok(MeiCamera::new(
        0.95,
        [441.8, 440.6, 515.3, 380.2],
        [-0.08, 0.02, -2.0e-4, 1.5e-4],
        [1024, 768],
    )?)
}

/// The fine rig's fisheye: 1920 × 1200, ξ = 1.1, f = 1000 px (≈ 476 px/rad
/// at the centre: a 0.35 m drone is ~21 px at 8 m).
fn fine_camera() -> Result<MeiCamera, SimError> {
    Ok(MeiCamera::new(
        1.1,
        [1001.2, 999.5, 962.4, 598.7],
        [-0.06, 0.012, 1.0e-4, 2.0e-4],
        [1920, 1200],
    )?)
}

/// Rotation taking camera axes (x right, y down, z forward) to rig axes for
/// a camera looking along rig +x, pitched up by `tilt_deg`.
fn camera_rotation(tilt_deg: f64) -> UnitQuaternion<f64> {
    camera_rotation_turned(tilt_deg, 0.0)
}

/// As [`camera_rotation`], then turned `left_deg` to the left (about rig +z).
fn camera_rotation_turned(tilt_deg: f64, left_deg: f64) -> UnitQuaternion<f64> {
    let level = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    let pitch_up = Rotation3::from_axis_angle(&Vector3::y_axis(), -tilt_deg.to_radians());
    let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), left_deg.to_radians());
    UnitQuaternion::from_rotation_matrix(&(turn * pitch_up * Rotation3::from_matrix_unchecked(level)))
}

fn pose(t: [f64; 3], r: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), r)
}

impl Mounts {
    /// The rig, with a seeded camera extrinsic error (the same draws for
    /// every layout).
    pub fn new(rng: &mut ChaCha8Rng, layout: RigLayout) -> Result<Self, SimError> {
        let rig_from_camera = match layout {
            RigLayout::Standard => pose([0.12, 0.0, 0.22], camera_rotation(35.0)),
            RigLayout::Compact => pose([0.05, 0.09, 0.14], camera_rotation_turned(20.0, 15.0)),
            RigLayout::Fine => pose([0.10, -0.05, 0.30], camera_rotation_turned(30.0, -5.0)),
        };
        // Uniform axis on the sphere, angle uniform in [1°, 2°].
        let axis = loop {
            let v = Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            let n: f64 = v.norm();
            if n > 1e-3 && n <= 1.0 {
                break v / n;
            }
        };
        let angle_deg: f64 = rng.gen_range(1.0..2.0);
        let error =
            UnitQuaternion::from_axis_angle(&Unit::new_unchecked(axis), angle_deg.to_radians());
        let rig_from_camera_reported = Isometry3::from_parts(
            rig_from_camera.translation,
            rig_from_camera.rotation * error,
        );
        let pitch =
            |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -f64::to_radians(deg));
        let yaw = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), f64::to_radians(deg));
        let (camera, rig_from_avia, rig_from_mid360, rig_from_radar) = match layout {
            RigLayout::Standard => (
                true_camera()?,
                pose([0.15, 0.0, 0.05], pitch(30.0)),
                pose([0.0, 0.0, 0.42], UnitQuaternion::identity()),
                pose([0.18, 0.0, -0.12], pitch(10.0)),
            ),
            RigLayout::Compact => (
                compact_camera()?,
                pose([0.22, -0.10, 0.02], yaw(-10.0) * pitch(20.0)),
                pose([-0.25, 0.0, 0.35], UnitQuaternion::identity()),
                pose([0.20, 0.05, -0.05], UnitQuaternion::identity()),
            ),
            RigLayout::Fine => (
                fine_camera()?,
                pose([0.16, 0.04, 0.08], pitch(25.0)),
                pose([0.0, 0.0, 0.48], UnitQuaternion::identity()),
                pose([0.15, -0.06, -0.10], pitch(5.0)),
            ),
        };
        Ok(Self {
            camera,
            rig_from_camera,
            rig_from_camera_reported,
            extrinsic_error_deg: angle_deg,
            extrinsic_error_axis: axis,
            rig_from_avia,
            rig_from_mid360,
            rig_from_radar,
        })
    }

    /// The rig.yaml description (reported, i.e. perturbed, camera pose).
    pub fn rig(&self) -> Rig {
        let sensor = |name: &str, topic: &str, iso: Isometry3<f64>| SensorMount {
            name: name.into(),
            topic: topic.into(),
            rig_from_sensor: iso,
        };
        Rig {
            camera: CameraMount {
                topic: CAMERA_TOPIC.into(),
                camchain: "camchain.yaml".into(),
                rig_from_camera: self.rig_from_camera_reported,
            },
            lidars: vec![
                sensor("avia", AVIA_TOPIC, self.rig_from_avia),
                sensor("mid360", MID360_TOPIC, self.rig_from_mid360),
            ],
            radars: vec![sensor("radar", RADAR_TOPIC, self.rig_from_radar)],
            ground_truth_topic: Some(LEICA_TOPIC.into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream_rng};

    #[test]
    fn camera_looks_forward_and_up_with_image_top_to_the_sky() {
        let m = Mounts::new(&mut stream_rng(1, Stream::Extrinsics), RigLayout::Standard).unwrap();
        let axis = m.rig_from_camera.rotation * Vector3::z();
        assert!(
            (axis - Vector3::new(35f64.to_radians().cos(), 0.0, 35f64.to_radians().sin())).norm()
                < 1e-12
        );
        let up_in_image = m.rig_from_camera.rotation * -Vector3::y();
        assert!(up_in_image.z > 0.8);
        let right = m.rig_from_camera.rotation * Vector3::x();
        assert!((right + Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn reported_extrinsic_is_off_by_one_to_two_degrees() {
        for seed in 0..20 {
            let m = Mounts::new(&mut stream_rng(seed, Stream::Extrinsics), RigLayout::Standard).unwrap();
            let delta = m.rig_from_camera.rotation.inverse() * m.rig_from_camera_reported.rotation;
            let deg = delta.angle().to_degrees();
            assert!(
                (1.0..=2.0).contains(&deg) && (deg - m.extrinsic_error_deg).abs() < 1e-9,
                "{deg}"
            );
            assert!((delta.axis().unwrap().into_inner() - m.extrinsic_error_axis).norm() < 1e-9);
            let rig = Rig::from_yaml(&m.rig().to_yaml()).unwrap();
            let parsed = rig.camera.rig_from_camera.rotation;
            assert!(parsed.angle_to(&m.rig_from_camera_reported.rotation) < 1e-9);
            assert_eq!(rig.lidars.len(), 2);
        }
    }

    #[test]
    fn the_fisheye_sees_about_two_hundred_degrees() {
        let cam = true_camera().unwrap();
        let left = cam.lift(&nalgebra::Vector2::new(0.0, cam.pv)).unwrap();
        let right = cam.lift(&nalgebra::Vector2::new(1279.999, cam.pv)).unwrap();
        let hfov = left.angle(&right).to_degrees();
        let off_axis = |px: &Unit<Vector3<f64>>| px.z.acos().to_degrees();
        assert!(
            (off_axis(&left) + off_axis(&right) - 200.0).abs() < 8.0,
            "{hfov}"
        );
        // every pixel lifts to a ray
        for (u, v) in [(0.0, 0.0), (1279.9, 719.9), (0.0, 719.9), (640.0, 0.0)] {
            assert!(cam.lift(&nalgebra::Vector2::new(u, v)).is_some());
        }
    }

    #[test]
    fn the_compact_rig_has_other_optics_and_poses_and_the_same_extrinsic_error() {
        for seed in 0..5 {
            let standard = Mounts::new(&mut stream_rng(seed, Stream::Extrinsics), RigLayout::Standard).unwrap();
            let compact = Mounts::new(&mut stream_rng(seed, Stream::Extrinsics), RigLayout::Compact).unwrap();
            assert_eq!(compact.extrinsic_error_deg, standard.extrinsic_error_deg);
            assert_eq!((compact.camera.width_px, compact.camera.height_px), (1024, 768));
            let axis = |m: &Mounts| m.rig_from_camera.rotation * Vector3::z();
            // 20° up and 15° left against the standard's 35° up, straight on.
            let (a, b) = (axis(&compact), axis(&standard));
            assert!((a.z.asin().to_degrees() - 20.0).abs() < 1e-9, "{a}");
            assert!((a.y.atan2(a.x).to_degrees() - 15.0).abs() < 1e-9, "{a}");
            assert!((b.z.asin().to_degrees() - 35.0).abs() < 1e-9);
            let rig = Rig::from_yaml(&compact.rig().to_yaml()).unwrap();
            assert!(rig.camera.rig_from_camera.rotation.angle_to(&compact.rig_from_camera_reported.rotation) < 1e-9);
        }
        let cam = compact_camera().unwrap();
        let off_axis = |u: f64, v: f64| cam.lift(&nalgebra::Vector2::new(u, v)).unwrap().z.acos().to_degrees();
        let across = off_axis(0.0, cam.pv) + off_axis(1023.999, cam.pv);
        assert!((across - 199.0).abs() < 4.0, "{across}");
        for (u, v) in [(0.0, 0.0), (1023.9, 767.9), (0.0, 767.9), (512.0, 0.0)] {
            assert!(cam.lift(&nalgebra::Vector2::new(u, v)).is_some(), "({u}, {v})");
        }
    }

    #[test]
    fn the_fine_rig_has_finer_pixels() {
        let m = Mounts::new(&mut stream_rng(3, Stream::Extrinsics), RigLayout::Fine).unwrap();
        assert_eq!((m.camera.width_px, m.camera.height_px), (1920, 1200));
        let cam = fine_camera().unwrap();
        let off_axis = |u: f64, v: f64| cam.lift(&nalgebra::Vector2::new(u, v)).unwrap().z.acos().to_degrees();
        let across = off_axis(0.0, cam.pv) + off_axis(1919.999, cam.pv);
        assert!((150.0..=220.0).contains(&across), "{across}");
        for (u, v) in [(0.0, 0.0), (1919.9, 1199.9), (0.0, 1199.9), (960.0, 0.0)] {
            assert!(cam.lift(&nalgebra::Vector2::new(u, v)).is_some(), "({u}, {v})");
        }
        let axis = m.rig_from_camera.rotation * Vector3::z();
        assert!((axis.z.asin().to_degrees() - 30.0).abs() < 1e-9 && (axis.y.atan2(axis.x).to_degrees() + 5.0).abs() < 1e-9, "{axis}");
    }
}
