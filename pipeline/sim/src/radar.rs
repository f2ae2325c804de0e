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
        Self { rig_from_sensor, clock, phase_ns, rng }
    }

    /// A measured point from a true sensor-frame position.
    fn measure(&mut self, p: &Vector3<f64>, snr: f64, from_drone: bool) -> Option<RadarPoint> {
        let n = Normal::new(0.0, 1.0).ok()?;
        let r = p.norm() + 0.08 * n.sample(&mut self.rng);
        let az = p.y.atan2(p.x) + 1.2f64.to_radians() * n.sample(&mut self.rng);
        let el = (p.z / p.norm()).asin() + 3.0f64.to_radians() * n.sample(&mut self.rng);
        let q = Vector3::new(r * el.cos() * az.cos(), r * el.cos() * az.sin(), r * el.sin());
        Some(RadarPoint { point_in_sensor: [q.x as f32, q.y as f32, q.z as f32], snr_db: (10.0 * snr.log10()) as f32, from_drone })
    }

    fn in_fov(p: &Vector3<f64>) -> Option<(f64, f64)> {
        let r = p.norm();
        let (az, el) = (p.y.atan2(p.x), (p.z / r).asin());
        (r > 0.5 && r < MAX_RANGE_M && az.abs() < HALF_AZ_RAD && el.abs() < HALF_EL_RAD).then_some((az, el))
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
                    let extra = Poisson::new(0.4 + 2.0 * world.drone.rcs_m2.sqrt()).map_or(0.0, |d| d.sample(&mut self.rng)) as usize;
                    for k in 0..1 + extra.min(3) {
                        // Scatterers: body centre first, then motors / rotor hubs.
                        let arm = world.drone.dims.diagonal_m / (2.0 * std::f64::consts::SQRT_2);
                        let offset = if k == 0 { Vector3::zeros() } else { Vector3::new(if k % 2 == 0 { arm } else { -arm }, if k < 3 { arm } else { -arm }, 0.0) };
                        let p = sensor_from_rig * nalgebra::Point3::from(state.position_m + state.world_from_body * offset);
                        points.extend(self.measure(&p.coords, snr * if k == 0 { 1.0 } else { 0.3 }, true));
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
            let (az, el) = (self.rng.gen_range(-HALF_AZ_RAD..HALF_AZ_RAD), self.rng.gen_range(-HALF_EL_RAD..HALF_EL_RAD));
            let d_sensor = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let ray = Ray::new(origin, self.rig_from_sensor.rotation * d_sensor);
            let Some(hit) = world.scene.trace(&ray, MAX_RANGE_M).opaque else { continue };
            let p_detect = match hit.surface {
                Surface::Wall(_) | Surface::Window(_) | Surface::Roof(_) => 0.3,
                Surface::Trunk(_) => 0.25,
                Surface::Foliage(_) => 0.05,
                Surface::Ground => if hit.distance_m < 30.0 { 0.04 } else { 0.0 },
            };
            if self.rng.gen_bool(p_detect) {
                let snr = 10f64.powf(self.rng.gen_range(1.0..3.0));
                points.extend(self.measure(&(d_sensor * hit.distance_m), snr, false));
            }
        }
        let false_alarms = Poisson::new(1.5).map_or(0.0, |d| d.sample(&mut self.rng)) as usize;
        for _ in 0..false_alarms {
            let (az, el) = (self.rng.gen_range(-HALF_AZ_RAD..HALF_AZ_RAD), self.rng.gen_range(-HALF_EL_RAD..HALF_EL_RAD));
            let r = self.rng.gen_range(2.0..MAX_RANGE_M);
            let p = Vector3::new(r * el.cos() * az.cos(), r * el.cos() * az.sin(), r * el.sin());
            let snr = 10f64.powf(self.rng.gen_range(1.0..1.4));
            points.extend(self.measure(&p, snr, false));
        }
        RadarFrame { stamp_ns, time_s, points }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DroneType;
    use crate::rng::{Stream, stream_rng};
    use crate::scene::{BoxKind, BoxObject, Scene};
    use crate::trajectory::Flight;
    use crate::world::test_support::{day, world};
    use nalgebra::{Translation3, UnitQuaternion, Vector2};

    fn radar() -> Radar {
        let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -10f64.to_radians());
        Radar::new(Isometry3::from_parts(Translation3::new(0.18, 0.0, -0.12), pitch), SensorClock::REFERENCE, stream_rng(4, Stream::Radar))
    }

    /// Share of frames with a detection on the drone, and the mean position
    /// error of those detections, for a drone hovering at `p`.
    fn detect(scene: Scene, drone: DroneType, p: Vector3<f64>) -> (f64, f64) {
        let mut r = radar();
        let w = world(scene, Flight::straight(p, Vector3::zeros()), drone, day());
        let (mut hit, mut err, mut n) = (0usize, 0.0, 0usize);
        for k in 0..150 {
            let f = r.frame(&w, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS);
            let on: Vec<&RadarPoint> = f.points.iter().filter(|q| q.from_drone).collect();
            hit += usize::from(!on.is_empty());
            for q in on {
                let rig = r.rig_from_sensor * nalgebra::Point3::new(f64::from(q.point_in_sensor[0]), f64::from(q.point_in_sensor[1]), f64::from(q.point_in_sensor[2]));
                err += (rig.coords - p).norm();
                n += 1;
            }
        }
        (hit as f64 / 150.0, if n > 0 { err / n as f64 } else { f64::NAN })
    }

    #[test]
    fn detection_falls_with_range_and_rcs_and_stops_behind_walls() {
        let p = |r: f64| Vector3::new(r * 0.98, r * 0.1, r * 0.17);
        let (near, near_err) = detect(Scene::empty(), DroneType::Mavic2, p(20.0));
        let (far, _) = detect(Scene::empty(), DroneType::Mavic2, p(100.0));
        let (far_big, _) = detect(Scene::empty(), DroneType::M300, p(100.0));
        assert!(near > 0.9, "{near}");
        assert!(far < 0.25 && far_big > far + 0.3, "mavic {far}, m300 {far_big}");
        // Angular noise (1.2° az, 3° el) dominates the position error: about
        // a metre at 20 m.
        assert!(near_err > 0.2 && near_err < 2.0, "{near_err}");
        let wall = BoxObject {
            kind: BoxKind::Building,
            center: Vector2::new(12.0, 1.0),
            cos_yaw: 1.0,
            sin_yaw: 0.0,
            half: Vector2::new(1.0, 10.0),
            height_m: 20.0,
            albedo: [0.5; 3],
            nir_reflectivity: 0.3,
        };
        let (hidden, _) = detect(Scene::with_objects(vec![wall], vec![]), DroneType::M300, p(20.0));
        assert_eq!(hidden, 0.0);
    }

    #[test]
    fn clutter_comes_from_the_scene_and_a_few_false_alarms() {
        let mut r = radar();
        let sky = world(Scene::empty(), Flight::straight(Vector3::new(-50.0, 0.0, 20.0), Vector3::zeros()), DroneType::Mavic2, day());
        let n_open: usize = (0..100).map(|k| r.frame(&sky, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS).points.len()).sum();
        let mut rng = stream_rng(2, Stream::Scene);
        let city = world(Scene::generate(&mut rng, 2), Flight::straight(Vector3::new(-50.0, 0.0, 20.0), Vector3::zeros()), DroneType::Mavic2, day());
        let n_city: usize = (0..100).map(|k| r.frame(&city, crate::clocks::LOG_START_NS + k * RADAR_PERIOD_NS).points.len()).sum();
        // Open field: ground clutter near the radar and ~1.5 false alarms.
        assert!(n_open > 100 && n_open < 800, "{n_open}");
        assert!(n_city > n_open, "{n_city} vs {n_open}");
    }
}
