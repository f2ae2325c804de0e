//! LiDAR scans: every shot of the firing pattern ([`crate::scan_pattern`])
//! is cast at its own instant against the scene and against the drone posed
//! at that instant, so a moving drone is smeared through a scan exactly as on
//! a real rosette or spinning sensor.
//!
//! Sensing model, per shot:
//! * first echo along the beam: tree crowns stop a pulse at an exponentially
//!   distributed depth (leaf extinction σ); the drone, being small, is
//!   sampled with sub-rays across the beam footprint (divergence 0.28° ×
//!   0.03° for the Avia), so a far drone that fills only part of the
//!   footprint returns proportionally less energy;
//! * detection: received power ∝ ρ · cos θ · (footprint fraction) / R², with
//!   the threshold set by the datasheet range at 10 % reflectivity (Avia
//!   190 m, Mid-360 40 m) and a soft (logistic) edge, plus 1 % random
//!   dropouts and a 1 m (Avia) / 0.1 m (Mid-360) blind zone;
//! * range noise σ = 2 cm along the beam; reflectivity reported Livox style
//!   (0–150 for 0–100 % diffuse, × cos θ, ±5 %);
//! * sunlight: by day, spurious short-range points, far more often when the
//!   beam looks near the sun.
//!
//! Only returns are published; shots into the sky produce nothing.

use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::clocks::SensorClock;
use crate::raycast::Ray;
use crate::scan_pattern::ScanPattern;
use crate::world::World;

/// Frame period of both LiDARs (10 Hz), sensor clock.
pub(crate) const LIDAR_PERIOD_NS: i64 = 100_000_000;
const RANGE_SIGMA_M: f64 = 0.02;
const DROPOUT: f64 = 0.01;
const DETECTION_SOFTNESS: f64 = 0.3;

/// One published return, in the sensor frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LidarPoint {
    pub point_in_sensor: [f32; 3],
    /// Livox reflectivity, 0–255.
    pub reflectivity: u8,
    /// Time after the scan stamp, sensor clock, ns.
    pub offset_ns: u32,
    pub line: u8,
    /// Ground-truth label: the echo came from the drone (truth only, not
    /// published).
    pub from_drone: bool,
}

/// One 100 ms frame.
#[derive(Clone, Debug)]
pub(crate) struct LidarScan {
    /// Scan start on the sensor clock (the header stamp).
    pub stamp_ns: i64,
    /// Scan start and end, reference seconds.
    pub start_s: f64,
    pub end_s: f64,
    pub points: Vec<LidarPoint>,
    pub shots: u32,
}

/// A LiDAR on the rig.
#[derive(Clone, Debug)]
pub(crate) struct Lidar {
    pub name: &'static str,
    pub pattern: ScanPattern,
    pub rig_from_sensor: Isometry3<f64>,
    pub clock: SensorClock,
    /// Sensor-clock time of shot 0 (power-on), ns.
    pattern_origin_ns: i64,
    /// Frame phase: stamps are `k · period + phase` on the sensor clock.
    pub phase_ns: i64,
    range_10pct_m: f64,
    min_range_m: f64,
    max_range_m: f64,
    rng: ChaCha8Rng,
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

impl Lidar {
    pub fn new(
        name: &'static str,
        pattern: ScanPattern,
        rig_from_sensor: Isometry3<f64>,
        clock: SensorClock,
        mut rng: ChaCha8Rng,
    ) -> Self {
        let (range_10pct_m, min_range_m, max_range_m) = match pattern {
            ScanPattern::Avia => (190.0, 1.0, 320.0),
            ScanPattern::Mid360 => (40.0, 0.1, 70.0),
        };
        Self {
            name,
            pattern,
            rig_from_sensor,
            clock,
            pattern_origin_ns: crate::clocks::LOG_START_NS
                - rng.gen_range(5_000_000_000..600_000_000_000),
            phase_ns: rng.gen_range(0..LIDAR_PERIOD_NS),
            range_10pct_m,
            min_range_m,
            max_range_m,
            rng,
        }
    }

    /// Probability of detecting an echo of effective reflectivity
    /// `rho_cos` (ρ · cos θ · footprint fraction) at `range_m`.
    fn detection_probability(&self, rho_cos: f64, range_m: f64) -> f64 {
        if range_m < self.min_range_m || range_m > self.max_range_m || rho_cos <= 0.0 {
            return 0.0;
        }
        let ratio = rho_cos / 0.1 * (self.range_10pct_m / range_m).powi(2);
        (1.0 - DROPOUT) * sigmoid(ratio.ln() / DETECTION_SOFTNESS)
    }

    /// Simulates the frame stamped `stamp_ns` (sensor clock).
    pub fn scan(&mut self, world: &World, stamp_ns: i64) -> LidarScan {
        let rate = self.pattern.shot_rate_hz();
        let start_s = self.clock.reference_s(stamp_ns);
        let end_s = self.clock.reference_s(stamp_ns + LIDAR_PERIOD_NS);
        let since_origin_s = (stamp_ns - self.pattern_origin_ns) as f64 * 1e-9;
        let first = (since_origin_s * rate).ceil() as u64;
        let last = ((since_origin_s + LIDAR_PERIOD_NS as f64 * 1e-9) * rate).ceil() as u64;
        let scale = self.clock.reference_per_sensor_s();
        let origin = self.rig_from_sensor.translation.vector;
        let rotation = self.rig_from_sensor.rotation;
        // The sphere the drone sweeps during the frame, widened by the beam
        // footprint at that range.
        let mid = world.drone_state(0.5 * (start_s + end_s)).position_m;
        let swept = (0..=10)
            .map(|k| {
                (world
                    .drone_state(start_s + (end_s - start_s) * f64::from(k) / 10.0)
                    .position_m
                    - mid)
                    .norm()
            })
            .fold(0.0, f64::max);
        let [div_h, div_v] = self.pattern.divergence_rad();
        let footprint = 0.5 * div_h.max(div_v) * ((mid - origin).norm() + swept);
        let cull_radius = world.drone.bounding_radius_m + swept + footprint;
        let sun = world.lighting.sun_dir;
        let night = world.lighting.night;
        let mut points = Vec::with_capacity(((last - first) / 3) as usize);
        for index in first..last {
            let shot = self.pattern.shot(index);
            let offset_s = shot.time_s - since_origin_s;
            let t = start_s + offset_s * scale;
            let dir = rotation * shot.dir_in_sensor;
            let ray = Ray::new(origin, dir);
            let scene = world.scene.trace(&ray, self.max_range_m);
            // Stochastic first echo inside crowns, else the opaque surface.
            let mut surface = scene.opaque;
            for span in scene.crowns() {
                let sigma = world.scene.trees[span.tree as usize].extinction_per_m;
                let depth = -(1.0 - self.rng.r#gen::<f64>()).ln() / sigma;
                if span.t_in + depth < span.t_out {
                    surface = Some(world.scene.foliage_hit(&ray, span.tree, span.t_in + depth));
                    break;
                }
            }
            let surface_range = surface.map_or(f64::INFINITY, |h| h.distance_m);
            let mut echo: Option<(f64, f64, bool)> = None; // (range, ρ·cosθ, drone)
            if world.may_hit_drone(&ray, &mid, cull_radius)
                && let Some((range, rho_cos)) =
                    self.drone_echo(world, &ray, shot.dir_in_sensor, t, div_h, div_v)
                && range < surface_range
                && self
                    .rng
                    .gen_bool(self.detection_probability(rho_cos, range))
            {
                echo = Some((range, rho_cos, true));
            }
            if echo.is_none()
                && let Some(hit) = surface
            {
                let rho = world
                    .scene
                    .material(&hit, hit.distance_m * div_h)
                    .nir_reflectivity;
                let rho_cos = rho * hit.normal.dot(&-dir).max(0.0);
                if self
                    .rng
                    .gen_bool(self.detection_probability(rho_cos, hit.distance_m))
                {
                    echo = Some((hit.distance_m, rho_cos, false));
                }
            }
            if !night {
                let near_sun = (1.0 - dir.dot(&sun)).max(0.0);
                let p_sun = 2e-5 + 2e-3 * (-(2.0 * near_sun).sqrt() / 0.087).exp();
                if self.rng.gen_bool(p_sun) {
                    let range = self.rng.gen_range(1.0..25.0);
                    if echo.is_none_or(|(r, _, _)| range < r) {
                        echo = Some((range, self.rng.gen_range(0.0..0.05), false));
                    }
                }
            }
            let Some((range, rho_cos, from_drone)) = echo else {
                continue;
            };
            let noise: f64 = StandardNormal.sample(&mut self.rng);
            let measured = range + RANGE_SIGMA_M * noise;
            let p = shot.dir_in_sensor * measured;
            let refl_noise: f64 = StandardNormal.sample(&mut self.rng);
            let refl = (150.0 * rho_cos * (1.0 + 0.05 * refl_noise)).clamp(0.0, 150.0);
            points.push(LidarPoint {
                point_in_sensor: [p.x as f32, p.y as f32, p.z as f32],
                reflectivity: refl.round() as u8,
                offset_ns: (offset_s * 1e9).round().max(0.0) as u32,
                line: shot.line,
                from_drone,
            });
        }
        LidarScan {
            stamp_ns,
            start_s,
            end_s,
            points,
            shots: (last - first) as u32,
        }
    }

    /// The drone's echo for one shot: energy-weighted range and effective
    /// reflectivity (ρ · cos θ · fraction of the footprint on the drone),
    /// from a grid of sub-rays spanning the beam's divergence.
    fn drone_echo(
        &self,
        world: &World,
        ray: &Ray,
        dir_in_sensor: Vector3<f64>,
        t_s: f64,
        div_h: f64,
        div_v: f64,
    ) -> Option<(f64, f64)> {
        let state = world.drone_state(t_s);
        let (n_h, n_v) = if div_h > 4.0 * div_v { (7, 1) } else { (3, 3) };
        // Footprint axes: sensor horizontal (perpendicular to the beam in the
        // sensor's x-y plane) and the completing vertical.
        let h_axis = Vector3::new(-dir_in_sensor.y, dir_in_sensor.x, 0.0)
            .try_normalize(1e-9)
            .unwrap_or_else(Vector3::y);
        let v_axis = dir_in_sensor.cross(&h_axis);
        let rotation = self.rig_from_sensor.rotation;
        let (mut energy, mut weighted_range) = (0.0, 0.0);
        let rho = world.drone.nir_reflectivity;
        let fill = world.drone.blade_fill;
        for i in 0..n_h {
            for j in 0..n_v {
                let oh = div_h * ((f64::from(i) + 0.5) / f64::from(n_h) - 0.5);
                let ov = div_v * ((f64::from(j) + 0.5) / f64::from(n_v) - 0.5);
                let sub = (dir_in_sensor + h_axis * oh + v_axis * ov).normalize();
                let sub_ray = Ray::new(ray.origin, rotation * sub);
                let trace = world.drone_trace(&sub_ray, &state);
                let mut through = 1.0;
                for &(t, n) in &trace.rotors[..trace.rotor_count] {
                    let e = through * fill * rho * n.dot(&-sub_ray.dir).abs();
                    energy += e;
                    weighted_range += e * t;
                    through *= 1.0 - fill;
                }
                if let Some((t, n, _)) = trace.opaque {
                    let e = through * rho * n.dot(&-sub_ray.dir).max(0.0);
                    energy += e;
                    weighted_range += e * t;
                }
            }
        }
        let n = f64::from(n_h * n_v);
        (energy > 0.0).then(|| (weighted_range / energy, energy / n))
    }
}

#[cfg(test)]
mod tests;
