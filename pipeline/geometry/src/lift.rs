//! Lifting a pixel back to its unit ray: the inverse of π.
//!
//! Undistortion solves `distort(m) = md` by Newton's method with the
//! analytic 2×2 Jacobian, started from a radial-only bisection inside the
//! monotone part of the distortion. The usual fixed-point iteration
//! (`m ← (md − tangential(m)) / radial(m)`) diverges at the edge of a 210°
//! field; this converges wherever π is invertible.

use nalgebra::{Unit, Vector2, Vector3};

use crate::MeiCamera;

impl MeiCamera {
    /// Largest normalised radius at which the radial distortion is still
    /// monotone (`1 + 3 k1 r² + 5 k2 r⁴ > 0`), or `f64::INFINITY`.
    pub fn monotone_radius(&self) -> f64 {
        // Solve 5 k2 s² + 3 k1 s + 1 = 0 for the smallest positive s = r².
        let (a, b, c) = (5.0 * self.k2, 3.0 * self.k1, 1.0);
        let mut roots = Vec::with_capacity(2);
        if a.abs() < 1e-300 {
            if b < 0.0 {
                roots.push(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let s = disc.sqrt();
                roots.extend([(-b - s) / (2.0 * a), (-b + s) / (2.0 * a)]);
            }
        }
        roots.into_iter().filter(|s| *s > 0.0).fold(f64::INFINITY, f64::min).sqrt()
    }

    /// Undistorts a point of the distorted normalised plane, `md ↦ m`.
    pub fn undistort(&self, md: &Vector2<f64>) -> Option<Vector2<f64>> {
        let target = md.norm();
        if !target.is_finite() {
            return None;
        }
        // Radial-only initial guess by bisection on r ↦ r (1 + k1 r² + k2 r⁴).
        let r_max = self.monotone_radius().min(1e6);
        let radial_r = |r: f64| r * (1.0 + self.k1 * r * r + self.k2 * r.powi(4));
        let mut m = *md;
        if target > 0.0 {
            // Tangential terms can carry a pixel slightly beyond the
            // radial-only maximum: start Newton at the fold then.
            let (mut lo, mut hi) = (0.0, r_max);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if radial_r(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-15 * hi.max(1e-300) {
                    break;
                }
            }
            m = md * (0.5 * (lo + hi) / target);
        }
        // Damped Newton on the full radial-tangential model, never leaving
        // the monotone disc.
        let scale = target.max(1.0);
        let residual_at = |m: &Vector2<f64>| {
            let (x, y) = self.distort(m.x, m.y);
            Vector2::new(x - md.x, y - md.y)
        };
        for _ in 0..100 {
            let residual = residual_at(&m);
            if residual.norm() <= 1e-15 * scale {
                break;
            }
            let j = self.distort_jacobian(m.x, m.y);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if det.abs() < 1e-300 || !det.is_finite() {
                return None;
            }
            let step = Vector2::new(
                (j[1][1] * residual.x - j[0][1] * residual.y) / det,
                (-j[1][0] * residual.x + j[0][0] * residual.y) / det,
            );
            let mut t = 1.0;
            loop {
                let candidate = m - step * t;
                if candidate.norm() < r_max && residual_at(&candidate).norm() < residual.norm() {
                    m = candidate;
                    break;
                }
                t *= 0.5;
                if t < 1e-12 {
                    return None;
                }
            }
        }
        let (x, y) = self.distort(m.x, m.y);
        let ok = ((x - md.x).powi(2) + (y - md.y).powi(2)).sqrt() <= 1e-12 * scale;
        (ok && m.norm() < r_max && self.distortion_is_invertible_at(m.x, m.y)).then_some(m)
    }

    /// The unit ray (camera frame) that projects to `pixel`, or `None` when no
    /// projectable ray does. Works for pixels outside the image too.
    pub fn lift(&self, pixel: &Vector2<f64>) -> Option<Unit<Vector3<f64>>> {
        let md = Vector2::new((pixel.x - self.pu) / self.fu, (pixel.y - self.pv) / self.fv);
        let m = self.undistort(&md)?;
        let r2 = m.norm_squared();
        let disc = 1.0 + (1.0 - self.xi * self.xi) * r2;
        if disc < 0.0 {
            return None;
        }
        let factor = (self.xi + disc.sqrt()) / (r2 + 1.0);
        let ray = Vector3::new(factor * m.x, factor * m.y, factor - self.xi);
        // The ray must sit on the valid sheet (z + ξ > 0 for a unit ray).
        (ray.z + self.xi > 0.0).then(|| Unit::new_normalize(ray))
    }
}
