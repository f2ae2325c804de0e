//! A part-level 3-D model of each airframe (numbers from
//! [`crate::airframes`]): body, arms, motors, spinning rotor discs, gimbal
//! and landing gear in the body frame (x forward, y left, z up, origin at
//! the body centre, which is also the tracked ground-truth point), ray
//! intersection against it, and the navigation LEDs.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::DroneType;
use crate::airframes::{Gear, airframe};
use crate::raycast::{Ray, ray_box, ray_z_cylinder};

/// What a part of the airframe is, for shading and sensing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PartKind {
    /// Shell, arms, motors, gear: opaque.
    Body,
    /// The gimbal camera: opaque, near black.
    Gimbal,
    /// A spinning rotor disc: a LiDAR pulse hits a blade with probability
    /// `blade_fill`; the camera sees the disc as `blade_fill` coverage.
    Rotor,
}

#[derive(Clone, Copy, Debug)]
enum Shape {
    /// Half extents of a box in the part frame.
    Box(Vector3<f64>),
    /// A z-axis cylinder: radius and half height.
    Cylinder(f64, f64),
}

/// One rigid piece of the airframe, placed by `center` and a yaw about the
/// body z axis.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Part {
    kind: PartKind,
    shape: Shape,
    center: Vector3<f64>,
    cos_yaw: f64,
    sin_yaw: f64,
}

/// A navigation LED.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Led {
    pub position_in_body: Vector3<f64>,
    /// Main emission direction (the intensity falls off as a cosine lobe).
    pub axis_in_body: Vector3<f64>,
    /// Radiant intensity per colour channel on the axis, in the camera's
    /// linear signal units at 1 m and the reference exposure.
    pub intensity_rgb: [f32; 3],
    /// `(period_s, on_fraction)` for a blinking LED.
    pub blink: Option<(f64, f64)>,
}

/// Published dimensions and limits of an airframe (the numbers in the truth
/// file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DroneDimensions {
    /// Motor-to-motor diagonal (the "size" quoted by the maker).
    pub diagonal_m: f64,
    pub prop_diameter_m: f64,
    /// Overall span including rotor discs.
    pub span_m: f64,
    /// Overall height including landing gear.
    pub height_m: f64,
    /// Horizontal speed cap used by the planner (the lower of the maker's
    /// limit and the 15 m/s of the flight envelope).
    pub max_speed_mps: f64,
    pub max_ascent_mps: f64,
    pub max_descent_mps: f64,
    /// Acceleration cap (tilt limited).
    pub max_accel_mps2: f64,
}

/// An airframe: dimensions, parts, materials, LEDs.
#[derive(Clone, Debug)]
pub(crate) struct DroneModel {
    pub dims: DroneDimensions,
    pub parts: Vec<Part>,
    pub leds: Vec<Led>,
    /// Linear-RGB albedo of the body and of the blurred rotor discs.
    pub body_albedo: [f32; 3],
    pub rotor_albedo: [f32; 3],
    /// Fraction of a rotor disc covered by blades.
    pub blade_fill: f64,
    /// Diffuse reflectivity at 905 nm (LiDAR).
    pub nir_reflectivity: f64,
    /// Mean radar cross-section at 77 GHz, m².
    pub rcs_m2: f64,
    /// Radius of a sphere about the body origin that contains every part.
    pub bounding_radius_m: f64,
    /// Points on the silhouette extremes (rotor rims, body and gear
    /// corners) for projected-size truth.
    pub outline_points: Vec<Vector3<f64>>,
}

/// Nearest surfaces of the airframe along a ray, in the ray's distance.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DroneTrace {
    /// The nearest opaque part: distance, outward normal (body frame), kind.
    pub opaque: Option<(f64, Vector3<f64>, PartKind)>,
    /// Rotor discs crossed before it (distance, normal), nearest first.
    pub rotors: [(f64, Vector3<f64>); 4],
    pub rotor_count: usize,
}

impl Part {
    fn new(kind: PartKind, shape: Shape, center: Vector3<f64>, yaw: f64) -> Self {
        Self {
            kind,
            shape,
            center,
            cos_yaw: yaw.cos(),
            sin_yaw: yaw.sin(),
        }
    }

    fn local_of(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * v.x + self.sin_yaw * v.y,
            -self.sin_yaw * v.x + self.cos_yaw * v.y,
            v.z,
        )
    }

    fn body_of(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            self.cos_yaw * v.x - self.sin_yaw * v.y,
            self.sin_yaw * v.x + self.cos_yaw * v.y,
            v.z,
        )
    }

    /// Distance and outward normal (body frame) of the first hit.
    fn intersect(&self, ray: &Ray) -> Option<(f64, Vector3<f64>)> {
        let o = self.local_of(&(ray.origin - self.center));
        let d = self.local_of(&ray.dir);
        let (t, n) = match self.shape {
            Shape::Box(h) => {
                let (t0, _, n) = ray_box(&o, &d, &-h, &h)?;
                (t0, n)
            }
            Shape::Cylinder(r, hh) => ray_z_cylinder(&Ray::new(o, d), 0.0, 0.0, r, -hh, hh)?,
        };
        (t >= 0.0).then(|| (t, self.body_of(&n)))
    }

    fn extent(&self) -> f64 {
        let e = match self.shape {
            Shape::Box(h) => h.norm(),
            Shape::Cylinder(r, hh) => r.hypot(hh),
        };
        self.center.norm() + e
    }
}

impl DroneModel {
    /// Builds the model of an airframe.
    pub fn new(drone: DroneType) -> Self {
        let a = airframe(drone);
        let [length, width, height] = a.body;
        let motor = a.diagonal / (2.0 * std::f64::consts::SQRT_2);
        let arm_z = if matches!(a.gear, Gear::None) {
            0.0
        } else {
            height * 0.2
        };
        let rotor_z = arm_z + 0.03 * (a.diagonal / 0.35).sqrt();
        let arm_t = 0.018 * (a.diagonal / 0.35).sqrt();
        let mut parts = vec![Part::new(
            PartKind::Body,
            Shape::Box(Vector3::new(length, width, height) / 2.0),
            Vector3::zeros(),
            0.0,
        )];
        let mut outline = Vec::new();
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let m = Vector3::new(sx * motor, sy * motor, arm_z);
            let yaw = f64::atan2(sy, sx);
            let arm_len = motor * std::f64::consts::SQRT_2;
            parts.push(Part::new(
                PartKind::Body,
                Shape::Box(Vector3::new(arm_len / 2.0, arm_t / 2.0, arm_t / 2.0)),
                m / 2.0,
                yaw,
            ));
            let motor_r = 0.016 * (a.diagonal / 0.35).sqrt();
            parts.push(Part::new(
                PartKind::Body,
                Shape::Cylinder(motor_r, (rotor_z - arm_z) / 2.0 + 0.004),
                Vector3::new(m.x, m.y, (rotor_z + arm_z) / 2.0),
                0.0,
            ));
            let rotor_center = Vector3::new(m.x, m.y, rotor_z + 0.004);
            parts.push(Part::new(
                PartKind::Rotor,
                Shape::Cylinder(a.prop_d / 2.0, 0.004),
                rotor_center,
                0.0,
            ));
            for k in 0..16 {
                let phi = f64::from(k) * std::f64::consts::TAU / 16.0;
                outline.push(
                    rotor_center + Vector3::new(phi.cos(), phi.sin(), 0.0) * (a.prop_d / 2.0),
                );
            }
        }
        let gimbal = 0.035 * (a.diagonal / 0.35).sqrt();
        parts.push(Part::new(
            PartKind::Gimbal,
            Shape::Box(Vector3::repeat(gimbal / 2.0)),
            Vector3::new(length / 2.0 - gimbal, 0.0, -height / 2.0 - gimbal / 2.0),
            0.0,
        ));
        let mut bottom = -height / 2.0 - gimbal;
        match a.gear {
            Gear::None => {}
            Gear::Skids(depth) | Gear::Legs(depth) => {
                let (skid_len, spread) = if let Gear::Skids(_) = a.gear {
                    (length * 0.9, width * 0.55)
                } else {
                    (length * 1.1, width * 0.75)
                };
                for sy in [1.0, -1.0] {
                    parts.push(Part::new(
                        PartKind::Body,
                        Shape::Box(Vector3::new(skid_len / 2.0, 0.006, 0.006)),
                        Vector3::new(0.0, sy * spread, -depth),
                        0.0,
                    ));
                    for sx in [1.0, -1.0] {
                        let leg_h = depth - height / 2.0;
                        parts.push(Part::new(
                            PartKind::Body,
                            Shape::Box(Vector3::new(0.005, 0.005, leg_h / 2.0)),
                            Vector3::new(
                                sx * skid_len * 0.3,
                                sy * spread,
                                -height / 2.0 - leg_h / 2.0,
                            ),
                            0.0,
                        ));
                    }
                }
                bottom = bottom.min(-depth - 0.006);
            }
        }
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            outline.push(Vector3::new(sx * length / 2.0, sy * width / 2.0, bottom));
            outline.push(Vector3::new(
                sx * length / 2.0,
                sy * width / 2.0,
                height / 2.0,
            ));
        }
        let bounding_radius_m = parts.iter().map(Part::extent).fold(0.0, f64::max);
        let span_m = a.diagonal + a.prop_d;
        let height_m = rotor_z + 0.008 - bottom;
        let led = |x: f64, y: f64, axis: Vector3<f64>, rgb: [f32; 3], blink| Led {
            position_in_body: Vector3::new(x, y, arm_z - arm_t),
            axis_in_body: axis.normalize(),
            intensity_rgb: rgb,
            blink,
        };
        // Front arm LEDs steady red; the rear status LED blinks green.
        let red = [18.0, 0.75, 0.45];
        let leds = vec![
            led(motor, motor, Vector3::new(1.0, 0.3, -0.5), red, None),
            led(motor, -motor, Vector3::new(1.0, -0.3, -0.5), red, None),
            led(
                -length / 2.0,
                0.0,
                Vector3::new(-1.0, 0.0, -0.3),
                [1.2, 15.0, 1.8],
                Some((1.0, 0.5)),
            ),
        ];
        Self {
            dims: DroneDimensions {
                diagonal_m: a.diagonal,
                prop_diameter_m: a.prop_d,
                span_m,
                height_m,
                max_speed_mps: a.limits[0],
                max_ascent_mps: a.limits[1],
                max_descent_mps: a.limits[2],
                max_accel_mps2: a.limits[3],
            },
            parts,
            leds,
            body_albedo: a.body_albedo,
            rotor_albedo: [0.05, 0.05, 0.05],
            blade_fill: 0.12,
            nir_reflectivity: a.nir,
            rcs_m2: a.rcs,
            bounding_radius_m,
            outline_points: outline,
        }
    }

    /// All surfaces along a ray given in the body frame.
    pub fn trace(&self, ray_in_body: &Ray) -> DroneTrace {
        let mut out = DroneTrace::default();
        for part in self.parts.iter().filter(|p| p.kind != PartKind::Rotor) {
            if let Some((t, n)) = part.intersect(ray_in_body)
                && out.opaque.is_none_or(|(b, _, _)| t < b)
            {
                out.opaque = Some((t, n, part.kind));
            }
        }
        let limit = out.opaque.map_or(f64::INFINITY, |(t, _, _)| t);
        for part in self.parts.iter().filter(|p| p.kind == PartKind::Rotor) {
            if let Some((t, n)) = part.intersect(ray_in_body)
                && t < limit
                && out.rotor_count < out.rotors.len()
            {
                out.rotors[out.rotor_count] = (t, n);
                out.rotor_count += 1;
            }
        }
        out.rotors[..out.rotor_count].sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// Cross-section of the opaque parts seen along `dir` (body frame), m²,
    /// by casting a fine grid of parallel rays.
    #[cfg(test)]
    pub fn opaque_cross_section_m2(&self, dir_in_body: &Vector3<f64>, grid_m: f64) -> f64 {
        let d = dir_in_body.normalize();
        let u = d
            .cross(&if d.z.abs() < 0.9 {
                Vector3::z()
            } else {
                Vector3::x()
            })
            .normalize();
        let v = d.cross(&u);
        let r = self.bounding_radius_m;
        let n = (2.0 * r / grid_m).ceil() as i32;
        let mut hits = 0usize;
        for i in 0..n {
            for j in 0..n {
                let off = nalgebra::Vector2::new(
                    -r + (f64::from(i) + 0.5) * grid_m,
                    -r + (f64::from(j) + 0.5) * grid_m,
                );
                let origin = u * off.x + v * off.y - d * (2.0 * r);
                if self.trace(&Ray::new(origin, d)).opaque.is_some() {
                    hits += 1;
                }
            }
        }
        hits as f64 * grid_m * grid_m
    }
}

#[cfg(test)]
mod tests;
