//! The world every sensor observes: the static scene, the drone (model and
//! flight), and the lighting (sun direction, cloud cover, day or night).
//! Queries take a reference time, so each LiDAR shot, radar chirp and camera
//! sub-exposure sees the drone where it is at that instant.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::drone::{DroneModel, DroneTrace};
use crate::raycast::Ray;
use crate::scene::Scene;
use crate::trajectory::{DroneState, Flight};

/// Lighting conditions.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lighting {
    pub night: bool,
    /// Unit vector towards the sun (world frame).
    pub sun_dir: Vector3<f64>,
    /// Fraction of the sky covered by cloud, 0–1.
    pub cloud_cover: f64,
}

impl Lighting {
    /// A seeded sun 15–60° above the horizon at any azimuth.
    pub fn random(rng: &mut ChaCha8Rng, night: bool) -> Self {
        let el = rng.gen_range(15f64..60.0).to_radians();
        let az = rng.gen_range(-180f64..180.0).to_radians();
        Self {
            night,
            sun_dir: Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()),
            cloud_cover: rng.gen_range(0.05..0.45),
        }
    }
}

/// The simulated world.
#[derive(Clone, Debug)]
pub(crate) struct World {
    pub scene: Scene,
    pub flight: Flight,
    pub drone: DroneModel,
    pub lighting: Lighting,
}

impl World {
    pub fn drone_state(&self, t_s: f64) -> DroneState {
        self.flight.state(t_s)
    }

    /// The drone's surfaces along a world ray, the drone posed at `state`;
    /// normals are returned in the world frame.
    pub fn drone_trace(&self, ray: &Ray, state: &DroneState) -> DroneTrace {
        let rel = state.position_m - ray.origin;
        let along = rel.dot(&ray.dir);
        let r = self.drone.bounding_radius_m;
        if along < -r || (rel - ray.dir * along).norm_squared() > r * r {
            return DroneTrace::default();
        }
        let body_from_world = state.world_from_body.inverse();
        let local = Ray::new(
            body_from_world * (ray.origin - state.position_m),
            body_from_world * ray.dir,
        );
        let mut trace = self.drone.trace(&local);
        if let Some((t, n, kind)) = trace.opaque {
            trace.opaque = Some((t, state.world_from_body * n, kind));
        }
        for rotor in trace.rotors.iter_mut().take(trace.rotor_count) {
            rotor.1 = state.world_from_body * rotor.1;
        }
        trace
    }

    /// Whether a world ray passes within `radius_m` of `center` (cheap
    /// culling against the sphere the drone sweeps during a scan).
    pub fn may_hit_drone(&self, ray: &Ray, center: &Vector3<f64>, radius_m: f64) -> bool {
        let rel = center - ray.origin;
        let along = rel.dot(&ray.dir);
        along > -radius_m && (rel - ray.dir * along).norm_squared() <= radius_m * radius_m
    }
}

/// Worlds built by hand for tests.
#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use crate::DroneType;

    /// Day, clear sky, sun 40° up behind the rig (no glare in the camera).
    pub fn day() -> Lighting {
        let el = 40f64.to_radians();
        Lighting {
            night: false,
            sun_dir: Vector3::new(-el.cos(), 0.0, el.sin()),
            cloud_cover: 0.0,
        }
    }

    pub fn world(scene: Scene, flight: Flight, drone: DroneType, lighting: Lighting) -> World {
        World {
            scene,
            flight,
            drone: DroneModel::new(drone),
            lighting,
        }
    }
}
