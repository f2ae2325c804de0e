//! A run's flight geometry without rendering or sensing: where the drone is
//! relative to the camera at given reference times, from the same seeded
//! geometry [`crate::simulate()`] builds (mounts, scene, flight), so the
//! positions are the truth file's. Cheap (microseconds per flight), for
//! choosing seeds by their geometry, e.g. training flights that pass near
//! the rig, before spending the seconds a rendered log takes.

use nalgebra::Vector3;

use crate::setup::geometry;
use crate::{SimConfig, SimError};

/// The drone at one reference time, as the truth file would give it
/// (without the rendered quantities: size, coverage, occlusion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightPoint {
    /// Reference (camera-clock) time since the log start, s.
    pub t_s: f64,
    /// Body centre in the rig frame, m.
    pub position_m: [f64; 3],
    /// Distance from the camera centre, m.
    pub range_m: f64,
    /// The body centre projects inside the image.
    pub in_image: bool,
}

/// The drone's geometry at each of `times_s` (reference time since the log
/// start) for the run `config` describes.
pub fn flight_preview(config: &SimConfig, times_s: &[f64]) -> Result<Vec<FlightPoint>, SimError> {
    config.validate()?;
    let (mounts, _, _, flight) = geometry(config)?;
    let origin: Vector3<f64> = mounts.rig_from_camera.translation.vector;
    Ok(times_s
        .iter()
        .map(|&t_s| {
            let p = flight.state(t_s).position_m;
            let in_camera = mounts
                .rig_from_camera
                .inverse_transform_vector(&(p - origin));
            let in_image = mounts
                .camera
                .project_unbounded(&in_camera)
                .is_some_and(|px| mounts.camera.in_image(&px));
            FlightPoint {
                t_s,
                position_m: p.into(),
                range_m: (p - origin).norm(),
                in_image,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DroneType, LOG_START_NS, simulate};

    #[test]
    fn the_preview_is_the_truth_files_geometry() {
        let config = SimConfig::cli(11, 0.4, DroneType::Phantom4, false, false);
        let out = simulate(&config, std::io::Cursor::new(Vec::new())).unwrap();
        let times: Vec<f64> = out
            .truth
            .frames
            .iter()
            .map(|f| (f.timestamp_ns - LOG_START_NS) as f64 * 1e-9)
            .collect();
        assert!(times.len() >= 10);
        let preview = flight_preview(&config, &times).unwrap();
        for (p, f) in preview.iter().zip(&out.truth.frames) {
            for k in 0..3 {
                assert!(
                    (p.position_m[k] - f.position_m[k]).abs() < 1e-6,
                    "{p:?} vs {f:?}"
                );
            }
            assert!((p.range_m - f.range_m).abs() < 1e-6);
            assert_eq!(p.in_image, f.in_image);
        }
    }

    #[test]
    fn another_seed_flies_elsewhere() {
        let times = [5.0];
        let a = flight_preview(
            &SimConfig::cli(1, 10.0, DroneType::Mavic2, false, false),
            &times,
        )
        .unwrap();
        let b = flight_preview(
            &SimConfig::cli(2, 10.0, DroneType::Mavic2, false, false),
            &times,
        )
        .unwrap();
        assert_ne!(a[0].position_m, b[0].position_m);
    }
}
