//! The uncertainty of the camera's estimated rotation, carried as a
//! covariance rather than one σ: a drone seen in a narrow cone shows the
//! rotation across its line of sight well and the roll about it hardly at
//! all, and that roll moves the pixels near the drone by almost nothing.
//! One σ for every direction either claims the roll known (an overconfident
//! summary) or blurs every label by it (measured: seed 35, a 7° cone, error
//! 0.56° about the view and 0.10° across it).

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Vector3};

/// Covariance of the rotation error δω (camera frame, rad²), with
/// `camera_from_rig(true) ≈ exp(δω) · camera_from_rig(estimate)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotationUncertainty {
    pub covariance_rad2: Matrix3<f64>,
}

impl RotationUncertainty {
    /// No uncertainty (no correction estimated and none claimed).
    pub fn zero() -> Self {
        Self { covariance_rad2: Matrix3::zeros() }
    }

    /// The same σ about every axis, rad.
    pub fn isotropic(sigma_rad: f64) -> Self {
        Self { covariance_rad2: Matrix3::identity() * sigma_rad.max(0.0).powi(2) }
    }

    /// Largest σ over all axes, rad (the summary's one number).
    pub fn max_sigma_rad(&self) -> f64 {
        self.covariance_rad2.symmetric_eigenvalues().max().max(0.0).sqrt()
    }

    /// At least `sigma_rad` about every axis: eigenvalues below σ² are
    /// raised to it, the larger ones and the axes kept.
    pub fn floored(&self, sigma_rad: f64) -> Self {
        let floor = sigma_rad.max(0.0).powi(2);
        let eig = self.covariance_rad2.symmetric_eigen();
        let values = eig.eigenvalues.map(|v| v.max(floor));
        let covariance_rad2 = eig.eigenvectors * Matrix3::from_diagonal(&values) * eig.eigenvectors.transpose();
        Self { covariance_rad2: (covariance_rad2 + covariance_rad2.transpose()) / 2.0 }
    }

    /// Covariance of where a point at `point_in_camera` (m) really is,
    /// from the rotation alone (camera frame, m²): δω × p.
    pub fn point_covariance_m2(&self, point_in_camera: &Vector3<f64>) -> Matrix3<f64> {
        let k = point_in_camera.cross_matrix();
        k * self.covariance_rad2 * k.transpose()
    }

    /// Covariance of a point's pixel from the rotation alone (px²), with
    /// `j` the projection's Jacobian at `point_in_camera`.
    pub fn pixel_covariance_px2(&self, j: &Matrix2x3<f64>, point_in_camera: &Vector3<f64>) -> Matrix2<f64> {
        j * self.point_covariance_m2(point_in_camera) * j.transpose()
    }

    /// Largest σ across the ray through `point_in_camera`, per metre of
    /// range (rad): what the rotation adds across a viewing ray.
    pub fn across_ray_sigma_rad(&self, point_in_camera: &Vector3<f64>) -> f64 {
        let d = point_in_camera.normalize();
        self.point_covariance_m2(&d).symmetric_eigenvalues().max().max(0.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_roll_about_the_line_of_sight_does_not_move_that_point() {
        let roll = Vector3::new(0.0, 0.0, 1.0);
        let u = RotationUncertainty { covariance_rad2: roll * roll.transpose() * 0.01f64.powi(2) };
        let on_axis = Vector3::new(0.0, 0.0, 20.0);
        assert!(u.point_covariance_m2(&on_axis).norm() < 1e-12);
        assert!(u.across_ray_sigma_rad(&on_axis) < 1e-9);
        // 10 m off the axis at 20 m, a 0.01-rad roll moves it by 0.1 m.
        let off_axis = Vector3::new(10.0, 0.0, 20.0);
        let cov = u.point_covariance_m2(&off_axis);
        assert!((cov[(1, 1)].sqrt() - 0.1).abs() < 1e-12, "{cov}");
        assert!(cov[(0, 0)].abs() < 1e-12 && cov[(2, 2)].abs() < 1e-12);
        assert!((u.max_sigma_rad() - 0.01).abs() < 1e-12);
    }

    #[test]
    fn isotropic_moves_every_point_across_its_ray_alike() {
        let u = RotationUncertainty::isotropic(0.002);
        for p in [Vector3::new(0.0, 0.0, 10.0), Vector3::new(7.0, -3.0, 5.0)] {
            assert!((u.across_ray_sigma_rad(&p) - 0.002).abs() < 1e-12);
            // Along the ray nothing moves.
            let d = p.normalize();
            assert!((d.transpose() * u.point_covariance_m2(&p) * d)[(0, 0)].abs() < 1e-15);
        }
        let j = Matrix2x3::new(100.0, 0.0, 0.0, 0.0, 100.0, 0.0);
        let px = u.pixel_covariance_px2(&j, &Vector3::new(0.0, 0.0, 10.0));
        assert!((px[(0, 0)].sqrt() - 2.0).abs() < 1e-9 && (px[(1, 1)].sqrt() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_floor_raises_only_the_small_axes() {
        let roll = Vector3::new(0.0, 0.0, 1.0);
        let u = RotationUncertainty { covariance_rad2: roll * roll.transpose() * 0.01f64.powi(2) }.floored(0.001);
        let e = u.covariance_rad2;
        assert!((e[(2, 2)].sqrt() - 0.01).abs() < 1e-12);
        assert!((e[(0, 0)].sqrt() - 0.001).abs() < 1e-12 && (e[(1, 1)].sqrt() - 0.001).abs() < 1e-12);
        assert_eq!(RotationUncertainty::zero().floored(0.0), RotationUncertainty::zero());
    }
}
