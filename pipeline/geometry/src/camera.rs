//! The unified (Mei) camera model with radial-tangential distortion.
//!
//! For a point `p = (x, y, z)` in the camera frame:
//!
//! ```text
//! d  = z + ξ‖p‖                     (valid when d > 0)
//! m  = (x/d, y/d)                    normalised image plane
//! r² = mx² + my²
//! md = m (1 + k1 r² + k2 r⁴) + (2 p1 mx my + p2 (r² + 2mx²),  p1 (r² + 2my²) + 2 p2 mx my)
//! u  = fu mdx + pu,   v = fv mdy + pv
//! ```
//!
//! This is Kalibr's `omni` + `radtan` and OpenCV's `cv::omnidir` (with zero
//! skew). A point is projectable when `d > 0` and the radial distortion is
//! still monotone at its radius (beyond that the lens model folds back and a
//! pixel no longer has one ray); it is *visible* when it also lands inside the
//! image.

use nalgebra::{Matrix2x3, Vector2, Vector3};

use crate::GeometryError;
use crate::jet::Jet2;
use crate::state::{ImageState, MotionState};

/// Intrinsics of a unified-model fisheye camera (Kalibr `omni` + `radtan`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeiCamera {
    /// Mirror parameter ξ.
    pub xi: f64,
    /// Focal lengths in pixels.
    pub fu: f64,
    pub fv: f64,
    /// Principal point in pixels.
    pub pu: f64,
    pub pv: f64,
    /// Radial (k1, k2) and tangential (p1, p2) distortion.
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    /// Image size in pixels.
    pub width_px: u32,
    pub height_px: u32,
}

impl MeiCamera {
    /// Builds and validates a camera: every value finite, focal lengths
    /// positive, ξ in [0, 5], the principal point inside the image and the
    /// distortion not folding back before the image centre's neighbourhood.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        xi: f64,
        [fu, fv, pu, pv]: [f64; 4],
        [k1, k2, p1, p2]: [f64; 4],
        [width_px, height_px]: [u32; 2],
    ) -> Result<Self, GeometryError> {
        let cam = Self { xi, fu, fv, pu, pv, k1, k2, p1, p2, width_px, height_px };
        cam.validate()?;
        Ok(cam)
    }

    fn validate(&self) -> Result<(), GeometryError> {
        let named = [
            ("intrinsics.xi", self.xi),
            ("intrinsics.fu", self.fu),
            ("intrinsics.fv", self.fv),
            ("intrinsics.pu", self.pu),
            ("intrinsics.pv", self.pv),
            ("distortion_coeffs.k1", self.k1),
            ("distortion_coeffs.k2", self.k2),
            ("distortion_coeffs.p1", self.p1),
            ("distortion_coeffs.p2", self.p2),
        ];
        for (name, value) in named {
            if !value.is_finite() {
                return Err(GeometryError::invalid(name, format!("expected a finite number, got {value}")));
            }
        }
        if !(0.0..=5.0).contains(&self.xi) {
            return Err(GeometryError::invalid("intrinsics.xi", format!("expected 0 ≤ ξ ≤ 5, got {}", self.xi)));
        }
        for (name, f) in [("intrinsics.fu", self.fu), ("intrinsics.fv", self.fv)] {
            if !(1.0..=1e6).contains(&f) {
                return Err(GeometryError::invalid(name, format!("expected a focal length of 1–1e6 px, got {f}")));
            }
        }
        if self.width_px == 0 || self.height_px == 0 || self.width_px > 16384 || self.height_px > 16384 {
            return Err(GeometryError::invalid(
                "resolution",
                format!("expected 1–16384 px per side, got {}×{}", self.width_px, self.height_px),
            ));
        }
        if !(0.0..=f64::from(self.width_px)).contains(&self.pu) {
            return Err(GeometryError::invalid(
                "intrinsics.pu",
                format!("principal point {} is outside the image width {}", self.pu, self.width_px),
            ));
        }
        if !(0.0..=f64::from(self.height_px)).contains(&self.pv) {
            return Err(GeometryError::invalid(
                "intrinsics.pv",
                format!("principal point {} is outside the image height {}", self.pv, self.height_px),
            ));
        }
        for (name, k) in [("distortion_coeffs.k1", self.k1), ("distortion_coeffs.k2", self.k2)] {
            if k.abs() > 10.0 {
                return Err(GeometryError::invalid(name, format!("expected |k| ≤ 10, got {k}")));
            }
        }
        for (name, p) in [("distortion_coeffs.p1", self.p1), ("distortion_coeffs.p2", self.p2)] {
            if p.abs() > 1.0 {
                return Err(GeometryError::invalid(name, format!("expected |p| ≤ 1, got {p}")));
            }
        }
        Ok(())
    }

    /// Image size as floats.
    pub fn size_px(&self) -> Vector2<f64> {
        Vector2::new(f64::from(self.width_px), f64::from(self.height_px))
    }

    /// True when the pixel lies inside the image `[0, w) × [0, h)`.
    pub fn in_image(&self, pixel: &Vector2<f64>) -> bool {
        pixel.x >= 0.0 && pixel.y >= 0.0 && pixel.x < f64::from(self.width_px) && pixel.y < f64::from(self.height_px)
    }

    /// True when `d = z + ξ‖p‖ > 0`, the point lies on the injective sheet of
    /// the unified model (`1 + ξ cos θ > 0`, which only binds for ξ > 1, as
    /// Kalibr's `isEuclideanVisible`), and the radial distortion is still
    /// monotone at its normalised radius — so its pixel has a unique ray.
    pub fn is_projectable(&self, p: &Vector3<f64>) -> bool {
        let rho = p.norm();
        if !rho.is_finite() || rho <= 0.0 {
            return false;
        }
        let d = p.z + self.xi * rho;
        if d <= 1e-12 * rho || rho + self.xi * p.z <= 1e-12 * rho {
            return false;
        }
        self.distortion_is_invertible_at(p.x / d, p.y / d)
    }

    /// The distortion is locally invertible at `m` and radially monotone up to
    /// it: `1 + 3 k1 r² + 5 k2 r⁴ > 0` and `det ∂md/∂m > 0`.
    pub(crate) fn distortion_is_invertible_at(&self, mx: f64, my: f64) -> bool {
        let r2 = mx * mx + my * my;
        let j = self.distort_jacobian(mx, my);
        1.0 + 3.0 * self.k1 * r2 + 5.0 * self.k2 * r2 * r2 > 0.0 && j[0][0] * j[1][1] - j[0][1] * j[1][0] > 0.0
    }

    /// The distortion of a normalised point, `m ↦ md`.
    pub(crate) fn distort(&self, mx: f64, my: f64) -> (f64, f64) {
        let r2 = mx * mx + my * my;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        let dx = 2.0 * self.p1 * mx * my + self.p2 * (r2 + 2.0 * mx * mx);
        let dy = self.p1 * (r2 + 2.0 * my * my) + 2.0 * self.p2 * mx * my;
        (mx * radial + dx, my * radial + dy)
    }

    /// ∂md/∂m as `[[∂x/∂mx, ∂x/∂my], [∂y/∂mx, ∂y/∂my]]`.
    pub(crate) fn distort_jacobian(&self, mx: f64, my: f64) -> [[f64; 2]; 2] {
        let r2 = mx * mx + my * my;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        let dradial = 2.0 * self.k1 + 4.0 * self.k2 * r2; // ∂radial/∂m = dradial · m
        [
            [
                radial + mx * dradial * mx + 2.0 * self.p1 * my + 6.0 * self.p2 * mx,
                mx * dradial * my + 2.0 * self.p1 * mx + 2.0 * self.p2 * my,
            ],
            [
                my * dradial * mx + 2.0 * self.p1 * mx + 2.0 * self.p2 * my,
                radial + my * dradial * my + 6.0 * self.p1 * my + 2.0 * self.p2 * mx,
            ],
        ]
    }

    /// π without the image-bounds test: `None` only when the point is not
    /// projectable (see [`Self::is_projectable`]).
    pub fn project_unbounded(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if !self.is_projectable(p) {
            return None;
        }
        let d = p.z + self.xi * p.norm();
        let (xd, yd) = self.distort(p.x / d, p.y / d);
        Some(Vector2::new(self.fu * xd + self.pu, self.fv * yd + self.pv))
    }

    /// π: the pixel of a camera-frame point, `None` when it is not
    /// projectable or falls outside the image.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        self.project_unbounded(p).filter(|px| self.in_image(px))
    }

    /// The analytic Jacobian J = ∂π/∂p (2×3, px/m) at a projectable point.
    pub fn jacobian(&self, p: &Vector3<f64>) -> Option<Matrix2x3<f64>> {
        if !self.is_projectable(p) {
            return None;
        }
        let rho = p.norm();
        let d = p.z + self.xi * rho;
        let (mx, my) = (p.x / d, p.y / d);
        // ∂d/∂p
        let dd = Vector3::new(self.xi * p.x / rho, self.xi * p.y / rho, 1.0 + self.xi * p.z / rho);
        // ∂m/∂p (2×3): ∂(x/d) = e_x/d − x/d² ∂d
        let dm = Matrix2x3::new(
            1.0 / d - p.x * dd.x / (d * d),
            -p.x * dd.y / (d * d),
            -p.x * dd.z / (d * d),
            -p.y * dd.x / (d * d),
            1.0 / d - p.y * dd.y / (d * d),
            -p.y * dd.z / (d * d),
        );
        let j = self.distort_jacobian(mx, my);
        let dmd = nalgebra::Matrix2::new(j[0][0], j[0][1], j[1][0], j[1][1]);
        let f = nalgebra::Matrix2::new(self.fu, 0.0, 0.0, self.fv);
        Some(f * dmd * dm)
    }

    /// π and J together.
    pub fn project_with_jacobian(&self, p: &Vector3<f64>) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        Some((self.project_unbounded(p)?, self.jacobian(p)?))
    }

    /// π evaluated on Taylor jets: each coordinate of `p` is a jet in time.
    fn project_jet(&self, [x, y, z]: [Jet2; 3]) -> [Jet2; 2] {
        let rho = (x * x + y * y + z * z).sqrt();
        let d = z + rho * self.xi;
        let (mx, my) = (x / d, y / d);
        let r2 = mx * mx + my * my;
        let radial = r2 * self.k1 + r2 * r2 * self.k2 + 1.0;
        let dx = mx * my * (2.0 * self.p1) + (r2 + mx * mx * 2.0) * self.p2;
        let dy = (r2 + my * my * 2.0) * self.p1 + mx * my * (2.0 * self.p2);
        [(mx * radial + dx) * self.fu + self.pu, (my * radial + dy) * self.fv + self.pv]
    }

    /// The image-space motion state X2 = [π(p), J·V, J·α + J̇·V] of a 3-D
    /// state given in the camera frame, computed exactly (Taylor jets along
    /// `p(t) = p + V t + α t²/2`). `None` when the point is not projectable;
    /// the pixel may lie outside the image.
    pub fn image_state(&self, x3: &MotionState) -> Option<ImageState> {
        if !self.is_projectable(&x3.position_m) {
            return None;
        }
        let jet = |i: usize| Jet2::new(x3.position_m[i], x3.velocity_mps[i], x3.acceleration_mps2[i]);
        let [u, v] = self.project_jet([jet(0), jet(1), jet(2)]);
        Some(ImageState {
            pixel: Vector2::new(u.v, v.v),
            pixel_velocity: Vector2::new(u.d1, v.d1),
            pixel_acceleration: Vector2::new(u.d2, v.d2),
        })
    }

    /// J̇·V: the time derivative of the Jacobian along velocity V applied to V
    /// (the second directional derivative of π along V), px/s².
    pub fn jacobian_dot_times_velocity(&self, p: &Vector3<f64>, velocity: &Vector3<f64>) -> Option<Vector2<f64>> {
        let x3 = MotionState { position_m: *p, velocity_mps: *velocity, acceleration_mps2: Vector3::zeros() };
        self.image_state(&x3).map(|s| s.pixel_acceleration)
    }
}
