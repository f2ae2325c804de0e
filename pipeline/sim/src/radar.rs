//! A 77 GHz FMCW radar in the style of automotive/industrial single-chip
//! sensors: 15 Hz, ±60° azimuth × ±20° elevation, detections after CFAR as a
//! sparse PointCloud2 (x, y, z in the radar frame, intensity = SNR in dB).
//!
//! * The drone: SNR from the radar equation, `SNR = 20 · (σ/1 m²) ·
//!   (150 m / R)⁴ · G(az, el)` (a 1 m² target at 150 m gives 13 dB), with
//!   Swerling-I fluctuation, `P_d = P_fa^{1/(1+SNR)}` at P_fa = 1e-4. Lost
//!   behind buildings; leaves attenuate mmWave (a third of the optical
//!   extinction, two ways). A detection yields one to a few points on
//!   scatterers of the airframe, measured in range (σ 0.08 m), azimuth
//!   (σ 1.2°) and elevation (σ 3°), and sometimes a multipath ghost mirrored
//!   in the ground.
//! * Clutter: probing rays into the scene return static reflectors (walls,
//!   vehicles, trunks, a little ground and foliage), plus uniformly placed
//!   false alarms.

use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};

use crate::clocks::SensorClock;
use crate::raycast::Ray;
use crate::scene::Surface;
use crate::world::World;

/// Frame period, 15 Hz on the radar's clock.
pub(crate) const RADAR_PERIOD_NS: i64 = 66_666_667;
const HALF_AZ_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;
const HALF_EL_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;
const MAX_RANGE_M: f64 = 120.0;
const P_FA: f64 = 1e-4;

/// One detection, radar frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RadarPoint {
    pub point_in_sensor: [f32; 3],
    pub snr_db: f32,
    pub from_drone: bool,
}

/// One radar frame.
#[derive(Clone, Debug)]
pub(crate) struct RadarFrame {
    pub stamp_ns: i64,
    /// Reference time of the measurement (middle of the chirp burst).
    pub time_s: f64,
    pub points: Vec<RadarPoint>,
}

/// The radar on the rig.
#[derive(Clone, Debug)]
pub(crate) struct Radar {
    pub rig_from_sensor: Isometry3<f64>,
    pub clock: SensorClock,
    pub phase_ns: i64,
    rng: ChaCha8Rng,
}

fn gain(az: f64, el: f64) -> f64 {
    az.cos().powi(2) * (-(el / 0.3).powi(2)).exp()
}

impl Radar {
    pub fn new(rig_from_sensor: Isometry3<f64>, clock: SensorClock, mut rng: ChaCha8Rng) -> Self {
        let phase_ns = rng.gen_range(0..RADAR_PERIOD_NS);
        Self {
            rig_from_sensor,
            clock,
            phase_ns,
            rng,
        }
    }

    /// A measured point from a true sensor-frame position.
    fn measure(&mut self, p: &Vector3<f64>, snr: f64, from_drone: bool) -> Option<RadarPoint> {
        let n = Normal::new(0.0, 1.0).ok()?;
        let r = p.norm() + 0.08 * n.sample(&mut self.rng);
        let az = p.y.atan2(p.x) + 1.2f64.to_radians() * n.sample(&mut self.rng);
        let el = (p.z / p.norm()).asin() + 3.0f64.to_radians() * n.sample(&mut self.rng);
        let q = Vector3::new(
            r * el.cos() * az.cos(),
            r * el.cos() * az.sin(),
            r * el.sin(),
        );
        Some(RadarPoint {
            point_in_sensor: [q.x as f32, q.y as f32, q.z as f32],
            snr_db: (10.0 * snr.log10()) as f32,
            from_drone,
        })
    }

    fn in_fov(p: &Vector3<f64>) -> Option<(f64, f64)> {
        let r = p.norm();
        let (az, el) = (p.y.atan2(p.x), (p.z / r).asin());
        (r > 0.5 && r < MAX_RANGE_M && az.abs() < HALF_AZ_RAD && el.abs() < HALF_EL_RAD)
            .then_some((az, el))
    }

    /// Simulates the frame stamped `stamp_ns` (radar clock).
    pub fn frame(&mut self, world: &World, stamp_ns: i64) -> RadarFrame {
        let time_s = self.clock.reference_s(stamp_ns) + 0.005;
        let sensor_from_rig = self.rig_from_sensor.inverse();
        let origin = self.rig_from_sensor.translation.vector;
        let mut points = Vec::new();
        let state = world.drone_state(time_s);
        let p_sensor = sensor_from_rig * nalgebra::Point3::from(state.position_m);
        if let Some((az, el)) = Self::in_fov(&p_sensor.coords) {
            let r = p_sensor.coords.norm();
            let to_drone = (state.position_m - origin) / r;
            let scene = world.scene.trace(&Ray::new(origin, to_drone), r);
            if scene.opaque.is_none() {
                let foliage = scene.transmittance_to(&world.scene, r).powf(2.0 / 3.0);
                let snr = 20.0 * world.drone.rcs_m2 * (150.0 / r).powi(4) * gain(az, el) * foliage;
                if self.rng.gen_bool(P_FA.powf(1.0 / (1.0 + snr))) {
                    let extra = Poisson::new(0.4 + 2.0 * world.drone.rcs_m2.sqrt())
                        .map_or(0.0, |d| d.sample(&mut self.rng))
                        as usize;
                    for k in 0..1 + extra.min(3) {
                        // Scatterers: body centre first, then motors / rotor hubs.
                        let arm = world.drone.dims.diagonal_m / (2.0 * std::f64::consts::SQRT_2);
                        let offset = if k == 0 {
                            Vector3::zeros()
                        } else {
                            Vector3::new(
                                if k % 2 == 0 { arm } else { -arm },
                                if k < 3 { arm } else { -arm },
                                0.0,
                            )
                        };
                        let p = sensor_from_rig
                            * nalgebra::Point3::from(
                                state.position_m + state.world_from_body * offset,
                            );
                        points.extend(self.measure(
                            &p.coords,
                            snr * if k == 0 { 1.0 } else { 0.3 },
                            true,
                        ));
                    }
                    if self.rng.gen_bool(0.12) {
                        let mut mirrored = state.position_m;
                        mirrored.z = 2.0 * world.scene.ground_z - mirrored.z;
                        let p = sensor_from_rig * nalgebra::Point3::from(mirrored);
                        if Self::in_fov(&p.coords).is_some() {
                            points.extend(self.measure(&p.coords, snr * 0.2, false));
                        }
                    }
                }
            }
        }
        // Static clutter from probing rays.
        for _ in 0..96 {
            let (az, el) = (
                self.rng.gen_range(-HALF_AZ_RAD..HALF_AZ_RAD),
                self.rng.gen_range(-HALF_EL_RAD..HALF_EL_RAD),
            );
            let d_sensor = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let ray = Ray::new(origin, self.rig_from_sensor.rotation * d_sensor);
            let Some(hit) = world.scene.trace(&ray, MAX_RANGE_M).opaque else {
                continue;
            };
            let p_detect = match hit.surface {
                Surface::Wall(_) | Surface::Window(_) | Surface::Roof(_) => 0.3,
                Surface::Trunk(_) => 0.25,
                Surface::Foliage(_) => 0.05,
                Surface::Ground => {
                    if hit.distance_m < 30.0 {
                        0.04
                    } else {
                        0.0
                    }
                }
            };
            if self.rng.gen_bool(p_detect) {
                let snr = 10f64.powf(self.rng.gen_range(1.0..3.0));
                points.extend(self.measure(&(d_sensor * hit.distance_m), snr, false));
            }
        }
        let false_alarms = Poisson::new(1.5).map_or(0.0, |d| d.sample(&mut self.rng)) as usize;
        for _ in 0..false_alarms {
            let (az, el) = (
                self.rng.gen_range(-HALF_AZ_RAD..HALF_AZ_RAD),
                self.rng.gen_range(-HALF_EL_RAD..HALF_EL_RAD),
            );
            let r = self.rng.gen_range(2.0..MAX_RANGE_M);
            let p = Vector3::new(
                r * el.cos() * az.cos(),
                r * el.cos() * az.sin(),
                r * el.sin(),
            );
            let snr = 10f64.powf(self.rng.gen_range(1.0..1.4));
            points.extend(self.measure(&p, snr, false));
        }
        RadarFrame {
            stamp_ns,
            time_s,
            points,
        }
    }
}

#[cfg(test)]
mod tests;
