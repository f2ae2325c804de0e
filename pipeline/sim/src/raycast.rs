//! Ray primitives shared by every sensor: rays, slab tests against boxes,
//! and intersections with spheres / ellipsoids and z-axis cylinders. All in
//! metres, directions unit length.

use nalgebra::Vector3;

/// A ray `origin + t · dir`, `t ≥ 0` in metres, `dir` of unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ray {
    pub origin: Vector3<f64>,
    pub dir: Vector3<f64>,
}

impl Ray {
    pub fn new(origin: Vector3<f64>, dir: Vector3<f64>) -> Self {
        Self { origin, dir }
    }

    #[inline]
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.origin + self.dir * t
    }
}

/// Entry and exit of a ray through an axis-aligned box, with the outward
/// normal of the entry face. `None` when missed or behind the origin.
#[inline]
pub(crate) fn ray_box(
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    min: &Vector3<f64>,
    max: &Vector3<f64>,
) -> Option<(f64, f64, Vector3<f64>)> {
    let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut axis = 0;
    for i in 0..3 {
        if dir[i].abs() < 1e-300 {
            if origin[i] < min[i] || origin[i] > max[i] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dir[i];
        let (mut t0, mut t1) = ((min[i] - origin[i]) * inv, (max[i] - origin[i]) * inv);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        if t0 > t_near {
            t_near = t0;
            axis = i;
        }
        t_far = t_far.min(t1);
        if t_near > t_far {
            return None;
        }
    }
    if t_far < 0.0 {
        return None;
    }
    let mut normal = Vector3::zeros();
    normal[axis] = -dir[axis].signum();
    Some((t_near, t_far, normal))
}

/// Entry and exit of a ray through an axis-aligned ellipsoid with the given
/// centre and radii.
#[inline]
pub(crate) fn ray_ellipsoid(
    ray: &Ray,
    center: &Vector3<f64>,
    radii: &Vector3<f64>,
) -> Option<(f64, f64)> {
    let o = (ray.origin - center).component_div(radii);
    let d = ray.dir.component_div(radii);
    let a = d.norm_squared();
    let b = o.dot(&d);
    let c = o.norm_squared() - 1.0;
    let disc = b * b - a * c;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let (t0, t1) = ((-b - s) / a, (-b + s) / a);
    (t1 > 0.0).then_some((t0.max(0.0), t1))
}

/// Outward unit normal of an axis-aligned ellipsoid at a surface point.
pub(crate) fn ellipsoid_normal(
    point: &Vector3<f64>,
    center: &Vector3<f64>,
    radii: &Vector3<f64>,
) -> Vector3<f64> {
    let q = (point - center).component_div(radii).component_div(radii);
    q.try_normalize(1e-300).unwrap_or_else(Vector3::z)
}

/// First hit of a ray on a closed cylinder whose axis is the z axis through
/// `(cx, cy)`, between heights `z0 < z1`: distance and outward normal.
#[inline]
pub(crate) fn ray_z_cylinder(
    ray: &Ray,
    cx: f64,
    cy: f64,
    radius: f64,
    z0: f64,
    z1: f64,
) -> Option<(f64, Vector3<f64>)> {
    let (ox, oy) = (ray.origin.x - cx, ray.origin.y - cy);
    let (dx, dy, dz) = (ray.dir.x, ray.dir.y, ray.dir.z);
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let mut keep = |t: f64, n: Vector3<f64>| {
        if t >= 0.0 && best.is_none_or(|(b, _)| t < b) {
            best = Some((t, n));
        }
    };
    let a = dx * dx + dy * dy;
    if a > 1e-18 {
        let b = ox * dx + oy * dy;
        let c = ox * ox + oy * oy - radius * radius;
        let disc = b * b - a * c;
        if disc > 0.0 {
            let t = (-b - disc.sqrt()) / a;
            let z = ray.origin.z + t * dz;
            if z >= z0 && z <= z1 {
                keep(
                    t,
                    Vector3::new((ox + t * dx) / radius, (oy + t * dy) / radius, 0.0),
                );
            }
        }
    }
    if dz.abs() > 1e-18 {
        for (zc, nz) in [(z0, -1.0), (z1, 1.0)] {
            let t = (zc - ray.origin.z) / dz;
            let (x, y) = (ox + t * dx, oy + t * dy);
            if x * x + y * y <= radius * radius {
                keep(t, Vector3::new(0.0, 0.0, nz));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_entry_distance_and_normal() {
        let ray = Ray::new(Vector3::new(-5.0, 0.2, 0.1), Vector3::x());
        let (t0, t1, n) = ray_box(
            &ray.origin,
            &ray.dir,
            &Vector3::repeat(-1.0),
            &Vector3::repeat(1.0),
        )
        .unwrap();
        assert!((t0 - 4.0).abs() < 1e-12 && (t1 - 6.0).abs() < 1e-12);
        assert_eq!(n, Vector3::new(-1.0, 0.0, 0.0));
        let miss = Ray::new(Vector3::new(-5.0, 2.0, 0.0), Vector3::x());
        assert!(
            ray_box(
                &miss.origin,
                &miss.dir,
                &Vector3::repeat(-1.0),
                &Vector3::repeat(1.0)
            )
            .is_none()
        );
    }

    #[test]
    fn ellipsoid_and_cylinder_hits() {
        let ray = Ray::new(Vector3::new(0.0, 0.0, -10.0), Vector3::z());
        let (t0, t1) =
            ray_ellipsoid(&ray, &Vector3::zeros(), &Vector3::new(1.0, 1.0, 2.0)).unwrap();
        assert!((t0 - 8.0).abs() < 1e-12 && (t1 - 12.0).abs() < 1e-12);
        let (t, n) = ray_z_cylinder(&ray, 0.0, 0.0, 0.5, -1.0, 1.0).unwrap();
        assert!((t - 9.0).abs() < 1e-12 && n.z == -1.0);
        let side = Ray::new(Vector3::new(-3.0, 0.0, 0.0), Vector3::x());
        let (t, n) = ray_z_cylinder(&side, 0.0, 0.0, 0.5, -1.0, 1.0).unwrap();
        assert!((t - 2.5).abs() < 1e-12 && (n.x + 1.0).abs() < 1e-12);
    }
}
